"""Process supervision of a run: one scenario process on this host or in a namespace (Supervised; a guest
host's processes have the same interface: guest_host.GuestProcess), the recorder as the launcher's bridge
into DDS (Recorder), and the samplers of the run's memory and Fast DDS shared-memory files.
"""
from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import time
from pathlib import Path

from .hosts import in_netns
from .scenario import ProcessSpec


class Supervised:
    """One scenario process: started, logged to a file, restarted by its policy."""

    def __init__(self, spec: ProcessSpec, argv: list[str], env: dict, log_dir: Path, netns: str | None):
        self.spec, self.argv, self.env, self.netns = spec, argv, env, netns
        self.log_path = log_dir / f"{spec.name}.log"
        self.restarts = 0
        self.exit_codes: list[int] = []
        self.proc: subprocess.Popen | None = None
        self.stopped_until: float | None = None

    def start(self):
        argv = in_netns(self.netns) + self.argv
        log = open(self.log_path, "ab")
        log.write(f"\n--- start: {shlex.join(argv)}\n".encode())
        log.flush()
        self.proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     env=self.env, start_new_session=True)
        log.close()

    def poll(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def host_pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def signal(self, sig):
        if self.proc and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, grace_s=3.0):
        if not self.proc or self.proc.poll() is not None:
            return
        self.signal(signal.SIGCONT)
        self.signal(signal.SIGTERM)
        try:
            self.proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            self.proc.wait(5)


class Recorder:
    """hil-recorder as a child: JSON lines on its stdout answer the commands on its stdin."""

    def __init__(self, bin_dir: Path, out: Path, env: dict, log_dir: Path, netns: str | None = None,
                 args: list[str] | None = None):
        self.log = open(log_dir / "recorder.log", "wb")
        prefix = in_netns(netns)
        self.lost: dict[str, dict] = {}
        self.proc = subprocess.Popen(prefix + [str(bin_dir / "hil-recorder"), "--out", str(out), "--progress-period-s", "0"]
                                     + (args or []),
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log, env=env,
                                     text=True, bufsize=1, start_new_session=True)

    def ask(self, line: str) -> dict:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        if not answer:
            raise RuntimeError("hil-recorder ended unexpectedly (see logs/recorder.log)")
        return json.loads(answer)

    def stop(self) -> bool:
        """Ends the record; lost is then what DDS never delivered to it, per topic (the last status's "lost")."""
        try:
            self.lost = self.ask("status").get("lost", {})
            self.ask("stop")
            self.proc.wait(30)
            return self.proc.returncode == 0
        except Exception:
            self.proc.kill()
            return False
        finally:
            self.log.close()


def shm_segments() -> set[str]:
    try:
        return {p for p in os.listdir("/dev/shm") if "fastrtps" in p or "fastdds" in p}
    except FileNotFoundError:
        return set()


def shm_mapped_by(pids) -> set[str]:
    """Names of the /dev/shm files that the given processes have mapped or open (None pids are skipped)."""
    names: set[str] = set()
    for pid in pids:
        if pid is None:
            continue
        try:
            with open(f"/proc/{pid}/maps") as m:
                for line in m:
                    i = line.find("/dev/shm/")
                    if i >= 0:
                        names.add(line[i + 9:].strip().removesuffix(" (deleted)"))
            for fd in os.listdir(f"/proc/{pid}/fd"):
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
                if target.startswith("/dev/shm/"):
                    names.add(target[9:])
        except OSError:
            continue  # the process ended meanwhile, or is not ours to inspect
    return names


def rss_kB(pid) -> int | None:
    """Resident set size of a process in kB (VmRSS), None when it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return None


class MemorySampler:
    """VmRSS of every process of the run, once per second: the report's memory table (growth over a run)."""

    def __init__(self, period_s: float = 1.0):
        self.period_s = period_s
        self.next_sample = 0.0
        self.series: dict[str, list[list[float]]] = {}

    def sample(self, procs: dict, wall_s: float, others: dict[str, int] | None = None):
        """procs: the scenario's processes (Supervised; a guest host's have no host pid and are left out);
        others: more processes by name and pid (the recorder, which is not a scenario process)."""
        now = time.monotonic()
        if now < self.next_sample:
            return
        self.next_sample = now + self.period_s
        pids = {name: sp.host_pid() for name, sp in procs.items() if sp.host_pid() is not None and sp.poll() is None}
        pids.update(others or {})
        for name, pid in pids.items():
            kb = rss_kB(pid)
            if kb is not None:
                self.series.setdefault(name, []).append([round(wall_s, 3), kb])


class ShmTracker:
    """The Fast DDS shared-memory files this run's processes used, sampled while they run. At the end, the
    ones still in /dev/shm that no living process holds are this run's leftovers (a crashed participant's).
    Files of other participants on the machine (a concurrent test, another run) are never blamed."""

    def __init__(self):
        self.before = shm_segments()
        self.used: set[str] = set()
        self.next_sample = 0.0

    def sample(self, pids, force: bool = False):
        now = time.monotonic()
        if force or now >= self.next_sample:
            self.next_sample = now + 0.25
            self.used |= {n for n in shm_mapped_by(pids) if "fastrtps" in n or "fastdds" in n}

    def leftovers(self) -> list[str]:
        living = shm_mapped_by(int(p) for p in os.listdir("/proc") if p.isdigit())
        return sorted((self.used & shm_segments()) - self.before - living)


def clean_shm() -> str:
    """`fastdds shm clean` (package fastdds-tools): removes the Fast DDS shared-memory files (segments, ports)
    whose participant is gone, and only those (a living one holds a lock on its files), so it is safe beside
    other runs. The launcher calls it when its run left files behind (ShmTracker.leftovers). Returns the tool's
    summary, or why it could not run."""
    try:
        r = subprocess.run(["fastdds", "shm", "clean"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"fastdds shm clean: {e} (package fastdds-tools)"
    return " ".join(r.stdout.split()) if r.returncode == 0 else f"fastdds shm clean failed ({r.returncode}): {r.stdout.strip()}"

