"""The bus log of a run: every CAN interface of the scenario recorded in candump's log format (`candump -L`:
`(1700000000.123456) vcan0 181#0100...`), one file per interface beside the record, OUT/can/IFACE.log. The
logger is can_log (actuator_gw/can_log.cpp, the build's bin directory): it listens on the interface as one more
socket, in the namespace or guest host where the interface is, so the log holds the frames as they were on the
bus (every sender's, error frames too), with the kernel's receive timestamps (CLOCK_REALTIME; a user-mode guest
takes it from this host). It reads them in batches (recvmmsg) and writes once per batch: candump, which makes
one or two system calls per frame, cost a real-time run in the user-mode guest half its SYNC periods
(docs/rig-guest.md, "Soak with the bus"). candump (can-utils) is the fallback where can_log is not built, or on
request (HIL_BUS_LOGGER=candump, to compare). The logger's messages go to logs/LOGGER-IFACE.log, can_log's
counts (frames, frames the kernel dropped for a full receive buffer) to logs/can_log-IFACE.json and run.json.
actuator_gw/hil_cylinders.dbc decodes the frames (docs/can-protocol.md, "The bus log and the DBC file");
tests/deploy/bus_log_test.py checks a run's log against actuators/state in the record.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from .guest_agent import GuestJob
from .hosts import in_netns

# The logger runs at the lowest priority (nice 19): the rig's processes come first. What it cannot take at
# once waits in its socket's receive buffer (set with SO_RCVBUFFORCE, as root), large enough for a real-time
# run's whole traffic (about 5700 frames/s of about 1 kB each in the kernel), and is drained after the run
# (BusLog.stop waits until the file stops growing; can_log also reads what its socket holds on SIGTERM). A frame
# the kernel still drops is counted (can_log's "dropped").
RCVBUF_BYTES = 64 << 20
NICE = 19
DRAIN_QUIET_S = 0.5   # the log is complete when it has not grown for this long after the processes stopped
DRAIN_MAX_S = 60.0
ROOT = Path(__file__).resolve().parents[3]


def default_bin_dir() -> Path:
    return Path(os.environ.get("HIL_BIN_DIR", ROOT / "build" / "bin"))


def candump_argv(iface: str) -> list[str]:
    """candump in log format on IFACE: every data frame (filter 0:0) and every error frame (#FFFFFFFF); -D: it
    keeps listening when the interface goes down (the fault can_down) and comes up again."""
    return ["nice", "-n", str(NICE), "candump", "-L", "-D", "-r", str(RCVBUF_BYTES), f"{iface},0:0,#FFFFFFFF"]


def can_log_argv(exe: Path, iface: str, stats: Path) -> list[str]:
    """can_log on IFACE: the same frames as candump_argv's (every data and error frame), the same format and
    receive buffer; it keeps listening when the interface goes down, and writes its counts to `stats`."""
    return ["nice", "-n", str(NICE), str(exe), iface, "--rcvbuf", str(RCVBUF_BYTES), "--stats", str(stats)]


def choose_logger(bin_dir: Path | None = None) -> tuple[str, Path | None]:
    """("can_log", its path) when it is built and not overridden by HIL_BUS_LOGGER=candump, else ("candump", None)."""
    exe = (bin_dir or default_bin_dir()) / "can_log"
    if os.environ.get("HIL_BUS_LOGGER", "can_log") != "candump" and os.access(exe, os.X_OK):
        return "can_log", exe
    return "candump", None


def bus_log_path(out: Path, iface: str) -> Path:
    return out / "can" / f"{iface}.log"


class BusLog:
    """The logger (can_log, else candump: choose_logger) on one interface: on this host (in the namespace `netns`,
    None: the launcher's own), or inside the guest host `guest` (through its agent; the file lands on the shared
    root file system)."""

    def __init__(self, iface: str, out: Path, log_dir: Path, netns: str | None = None, guest=None,
                 bin_dir: Path | None = None):
        self.iface, self.netns, self.guest = iface, netns, guest
        self.tool, self.exe = choose_logger(bin_dir)
        self.path = bus_log_path(out, iface)
        self.log_path = log_dir / f"{self.tool}-{iface}.log"
        self.stats_path = log_dir / f"can_log-{iface}.json"
        self.proc: subprocess.Popen | None = None
        self.job: GuestJob | None = None

    def argv(self) -> list[str]:
        if self.tool == "can_log":
            return can_log_argv(self.exe, self.iface, self.stats_path.resolve())
        return candump_argv(self.iface)

    def stats(self) -> dict:
        """can_log's counts at its end ({} for candump, or when it wrote none)."""
        try:
            return json.loads(self.stats_path.read_text())
        except (OSError, ValueError):
            return {}

    def start(self, timeout_s: float = 10.0):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.write_bytes(b"")
        self.stats_path.unlink(missing_ok=True)
        argv = self.argv()
        if self.guest is not None:
            self.job = GuestJob(self.guest.ctrl, f"{self.tool}-{self.iface}", argv, self.guest.env, os.getcwd(),
                                self.log_path, stdout=self.path)
            deadline = time.monotonic() + timeout_s
            while self.job.pid() is None:  # started by the agent (it polls every 0.1 s)
                if self.job.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"bus log of {self.iface}: {self.tool} did not start in guest host "
                                       f"'{self.guest.name}' (see {self.log_path})")
                time.sleep(0.02)
        else:
            if self.tool == "candump" and shutil.which("candump") is None:
                raise RuntimeError("bus log: candump not found (package can-utils; deploy/hil setup installs it)")
            with open(self.path, "ab") as out, open(self.log_path, "ab") as err:
                self.proc = subprocess.Popen(in_netns(self.netns) + argv, stdout=out, stderr=err,
                                             stdin=subprocess.DEVNULL, start_new_session=True)
        self._wait_listening(timeout_s)

    def _wait_listening(self, timeout_s: float):
        """Until the logger has its socket (its first frames are the boot-ups of the cylinders started next)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.poll() is not None:
                raise RuntimeError(f"bus log of {self.iface}: {self.tool} exited with {self.poll()} "
                                   f"(see {self.log_path})")
            if self.proc is None:  # in a guest: its /proc is not ours; the agent started it, give it a moment
                time.sleep(0.3)
                return
            try:
                if any(os.readlink(f"/proc/{self.proc.pid}/fd/{fd}").startswith("socket:")
                       for fd in os.listdir(f"/proc/{self.proc.pid}/fd")):
                    time.sleep(0.05)  # socket() is before bind(); bind follows at once
                    return
            except OSError:
                pass
            time.sleep(0.01)
        raise RuntimeError(f"bus log of {self.iface}: {self.tool} has no socket after {timeout_s:g} s")

    def poll(self) -> int | None:
        if self.job is not None:
            return self.job.poll()
        return None if self.proc is None else self.proc.poll()

    def drain(self):
        """Waits until the log has not grown for DRAIN_QUIET_S (the logger has written what its socket held)."""
        size, quiet_since, t0 = -1, time.monotonic(), time.monotonic()
        while self.poll() is None and time.monotonic() - t0 < DRAIN_MAX_S:
            try:
                now_size = self.path.stat().st_size
            except OSError:
                return
            if now_size != size:
                size, quiet_since = now_size, time.monotonic()
            elif time.monotonic() - quiet_since >= DRAIN_QUIET_S:
                return
            time.sleep(0.05)

    def stop(self, grace_s: float = 3.0) -> int | None:
        """SIGTERM (the logger writes what it holds and exits 0), SIGKILL after grace_s. Returns its exit status."""
        if self.job is not None:
            if self.job.poll() is None:
                self.job.signal(signal.SIGTERM)
                if self.job.wait(grace_s + 1.0) is None:
                    self.job.signal(signal.SIGKILL)
                    self.job.wait(5)
            return self.job.poll()
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(grace_s)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
            except ProcessLookupError:
                pass
        return self.proc.wait()


def start_bus_logs(can_interfaces: list[str], netns: dict[str, str], guests: dict, out: Path,
                   log_dir: Path, bin_dir: Path | None = None) -> dict[str, BusLog]:
    """One BusLog per interface (none with HIL_BUS_LOG=0), started where the interface is: in a guest host that has it in its
    can_interfaces, else in the namespace setup_hosts moved it to (netns["can:IFACE"]), else in the
    launcher's own namespace. On an error the ones already started are stopped again."""
    logs: dict[str, BusLog] = {}
    if os.environ.get("HIL_BUS_LOG", "1") == "0":  # off on request (docs/launcher.md, "The bus log")
        return logs
    for old in (out / "can").glob("*.log"):  # an earlier run's into the same OUT
        old.unlink()
    try:
        for iface in can_interfaces:
            guest = next((g for g in guests.values() if iface in g.can_interfaces), None)
            logs[iface] = BusLog(iface, out, log_dir, None if guest else netns.get("can:" + iface), guest, bin_dir)
            logs[iface].start()
    except BaseException:
        stop_bus_logs(logs)
        raise
    return logs


def stop_bus_logs(logs: dict[str, BusLog]) -> dict[str, dict]:
    """Stops every bus log; run.json's summary: the file (relative to OUT), its frames (lines), the logger and its
    exit status; can_log's own count of frames, of frames the kernel dropped (a full receive buffer: the log
    misses them; said on stderr too) and its CPU seconds."""
    summary = {}
    for b in logs.values():
        b.drain()
    for iface, b in logs.items():
        rc = b.stop()
        try:
            with open(b.path, "rb") as f:
                frames = sum(1 for _ in f)
        except OSError:
            frames = 0
        summary[iface] = {"file": f"can/{b.path.name}", "frames": frames, "logger": b.tool, "exit": rc}
        st = b.stats()
        if st:
            summary[iface].update(logged=st.get("frames"), dropped=st.get("dropped"), cpu_s=st.get("cpu_s"))
            if st.get("dropped"):
                print(f"hil-launch: bus log of {iface}: the kernel dropped {st['dropped']} frames "
                      f"(can_log's receive buffer was full); the log misses them", file=sys.stderr)
    return summary
