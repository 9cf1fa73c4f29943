#!/usr/bin/python3
"""guest_agent: the launcher's hand inside a user-mode-linux guest host ([host.NAME] kind = "uml").

The guest shares the host's root file system (hostfs), so the launcher and the agent talk through files in
one control directory CTRL (outside /tmp: the guest mounts a tmpfs of its own there). No network, no ports.

  guest_agent.py serve CTRL            inside the guest (started by deploy/vcan-run): runs jobs until CTRL/stop
  guest_agent.py exec CTRL -- ARGV...  on the host: runs ARGV in the guest, waits, passes its output and exit
                                       status on; SIGTERM / SIGINT are forwarded to the job

Files of CTRL (each written to a temporary name and renamed, so a reader never sees half a file):
  ready           the agent is up (JSON: pid, interfaces of the guest); written once
  alive           touched by the launcher at least every second; the agent stops every job and ends the guest
                  when it has not changed for ALIVE_TIMEOUT_S (a launcher killed with SIGKILL leaves no guest)
  jobs/ID.start   a job (JSON: argv, env, cwd, log, optional stdout): the agent starts it in a session of its
                  own (setsid), stdin /dev/null, stdout and stderr appended to `log` (stdout to `stdout` instead
                  when given: a bus log's candump); writes jobs/ID.pid (its pid in the guest)
  jobs/ID.signal.N  a signal number for job ID's process group; the agent delivers it and removes the file
  jobs/ID.exit    the job ended: its exit status, or -N for a signal N (as subprocess.Popen.returncode)
  stop            end: SIGTERM to every job, SIGKILL after 3 s, then the agent exits (and vcan-run powers the
                  guest off)
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

# The guest's system calls cost about 0.1 ms each, and its one CPU is the rig's: the agent looks at the
# control directory every POLL_S (a start or a signal waits up to that long) and at `alive` every ALIVE_POLL_S.
# (At 20 ms the agent took 12 % of the guest's CPU in a real-time run.)
POLL_S = 0.1
ALIVE_POLL_S = 2.0
ALIVE_TIMEOUT_S = 20.0
STOP_GRACE_S = 3.0


def write_atomic(path: Path, text: str):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class Agent:
    def __init__(self, ctrl: Path):
        self.ctrl, self.jobs_dir = ctrl, ctrl / "jobs"
        self.jobs_dir.mkdir(parents=True, exist_ok=True)
        self.running: dict[str, subprocess.Popen] = {}
        self.alive_mtime = None
        self.alive_changed = time.monotonic()
        self.alive_checked = 0.0

    def log(self, text: str):
        print(f"guest_agent: {text}", file=sys.stderr, flush=True)

    def start(self, start_file: Path):
        job = start_file.name[: -len(".start")]
        try:
            spec = json.loads(start_file.read_text())
            log = open(spec["log"], "ab")
            out = open(spec["stdout"], "ab") if spec.get("stdout") else log
        except (OSError, ValueError, KeyError) as e:
            self.log(f"job {job}: bad start file: {e}")
            write_atomic(self.jobs_dir / f"{job}.exit", "126")
            start_file.unlink(missing_ok=True)
            return
        start_file.unlink(missing_ok=True)
        try:
            p = subprocess.Popen(spec["argv"], env=spec.get("env"), cwd=spec.get("cwd"), stdin=subprocess.DEVNULL,
                                 stdout=out, stderr=log, start_new_session=True)
        except OSError as e:
            log.write(f"guest_agent: cannot start {spec['argv']}: {e}\n".encode())
            log.close()
            out.close()
            write_atomic(self.jobs_dir / f"{job}.exit", "127")
            return
        log.close()
        out.close()
        self.running[job] = p
        write_atomic(self.jobs_dir / f"{job}.pid", str(p.pid))

    def deliver(self, sig_file: Path):
        job = sig_file.name.split(".signal.")[0]
        try:
            sig = int(sig_file.read_text())
        except (OSError, ValueError):
            sig = None
        sig_file.unlink(missing_ok=True)
        p = self.running.get(job)
        if p is not None and sig is not None and p.poll() is None:
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                pass

    def reap(self):
        for job, p in list(self.running.items()):
            rc = p.poll()
            if rc is not None:
                del self.running[job]
                write_atomic(self.jobs_dir / f"{job}.exit", str(rc))

    def launcher_alive(self) -> bool:
        now = time.monotonic()
        if now - self.alive_checked < ALIVE_POLL_S:
            return True
        self.alive_checked = now
        try:
            m = (self.ctrl / "alive").stat().st_mtime_ns
        except FileNotFoundError:
            m = None
        if m != self.alive_mtime:
            self.alive_mtime, self.alive_changed = m, time.monotonic()
        return time.monotonic() - self.alive_changed < ALIVE_TIMEOUT_S

    def stop_all(self):
        for p in self.running.values():
            for sig in (signal.SIGCONT, signal.SIGTERM):
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + STOP_GRACE_S
        while self.running and time.monotonic() < deadline:
            self.reap()
            time.sleep(POLL_S)
        for p in self.running.values():
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(5)
        self.reap()

    def serve(self) -> int:
        interfaces = sorted(os.listdir("/sys/class/net"))
        write_atomic(self.ctrl / "ready", json.dumps({"pid": os.getpid(), "interfaces": interfaces}))
        self.log(f"ready (interfaces: {', '.join(interfaces)})")
        while True:
            if (self.ctrl / "stop").exists():
                self.log(f"stop: ending {len(self.running)} job(s)")
                break
            if not self.launcher_alive():
                self.log(f"the launcher has not touched {self.ctrl / 'alive'} for {ALIVE_TIMEOUT_S:g} s: "
                         f"ending {len(self.running)} job(s) and the guest")
                break
            for entry in sorted(os.listdir(self.jobs_dir)):
                if entry.endswith(".start"):
                    self.start(self.jobs_dir / entry)
                elif ".signal." in entry and not entry.endswith(".tmp"):
                    self.deliver(self.jobs_dir / entry)
            self.reap()
            time.sleep(POLL_S if self.running else 0.02)  # start-up: quick; then the rig's CPU comes first
        self.stop_all()
        self.log_network_counters()
        return 0

    def log_network_counters(self):
        """The guest's UDP and link counters at the end (receive buffer errors, drops): where a sample that
        reached the guest's link was lost (docs/rig-guest.md)."""
        try:
            snmp = Path("/proc/net/snmp").read_text().splitlines()
            udp = [ln for ln in snmp if ln.startswith("Udp:")]
            if len(udp) == 2:
                self.log("udp: " + ", ".join(f"{k} {v}" for k, v in zip(udp[0].split()[1:], udp[1].split()[1:])))
            for ln in Path("/proc/net/dev").read_text().splitlines()[2:]:
                name, _, rest = ln.partition(":")
                f = rest.split()
                self.log(f"link {name.strip()}: rx packets {f[1]} errs {f[2]} drop {f[3]}, tx packets {f[9]} "
                         f"errs {f[10]} drop {f[11]}")
            # The receive backlog (netif_rx: every vcan frame passes it, to every socket and the bus log): a
            # frame dropped there for a full backlog (netdev_max_backlog) is lost without any sender's error.
            cols = [ln.split() for ln in Path("/proc/net/softnet_stat").read_text().splitlines() if ln.strip()]
            self.log(f"backlog: processed {sum(int(c[0], 16) for c in cols)}, dropped {sum(int(c[1], 16) for c in cols)}, "
                     f"time squeezed {sum(int(c[2], 16) for c in cols)}")
        except (OSError, IndexError) as e:
            self.log(f"network counters: {e}")


class GuestJob:
    """The host's side of one job: start, signal, exit status (the launcher's GuestProcess uses it too)."""

    _counter = 0

    def __init__(self, ctrl: Path, name: str, argv: list[str], env: dict, cwd: str, log: Path,
                 stdout: Path | None = None):
        GuestJob._counter += 1
        self.id = f"{name}-{os.getpid()}-{GuestJob._counter}"
        self.jobs_dir = ctrl / "jobs"
        self.signals = 0
        spec = {"argv": argv, "env": env, "cwd": cwd, "log": str(log)}
        if stdout is not None:
            spec["stdout"] = str(stdout)
        write_atomic(self.jobs_dir / f"{self.id}.start", json.dumps(spec))

    def poll(self) -> int | None:
        try:
            return int((self.jobs_dir / f"{self.id}.exit").read_text())
        except (FileNotFoundError, ValueError):
            return None

    def pid(self) -> int | None:
        try:
            return int((self.jobs_dir / f"{self.id}.pid").read_text())
        except (FileNotFoundError, ValueError):
            return None

    def signal(self, sig: int):
        if self.poll() is None:
            self.signals += 1
            write_atomic(self.jobs_dir / f"{self.id}.signal.{self.signals}", str(int(sig)))

    def wait(self, timeout_s: float) -> int | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            rc = self.poll()
            if rc is not None:
                return rc
            time.sleep(0.02)
        return self.poll()


def exec_main(ctrl: Path, argv: list[str]) -> int:
    if not (ctrl / "ready").exists():
        print(f"guest_agent exec: no agent serves {ctrl} (no {ctrl / 'ready'})", file=sys.stderr)
        return 125
    log = ctrl / f"exec-{os.getpid()}.log"
    log.write_bytes(b"")
    job = GuestJob(ctrl, "exec", argv, dict(os.environ), os.getcwd(), log)
    forwarded = []
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda sig, _f: (forwarded.append(sig), job.signal(sig)))
    rc = None
    while rc is None:
        rc = job.wait(0.5)
    sys.stdout.write(log.read_text(errors="replace"))
    log.unlink(missing_ok=True)
    return rc if rc >= 0 else 128 - rc


def main(argv: list[str]) -> int:
    if len(argv) >= 2 and argv[0] == "serve":
        return Agent(Path(argv[1])).serve()
    if len(argv) >= 4 and argv[0] == "exec" and argv[2] == "--":
        return exec_main(Path(argv[1]), argv[3:])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
