"""The bus log of a run: every CAN interface of the scenario recorded by candump (can-utils) in its log format
(`candump -L`: `(1700000000.123456) vcan0 181#0100...`), one file per interface beside the record,
OUT/can/IFACE.log. candump listens on the interface as one more socket, in the namespace or guest host where
the interface is, so the log holds the frames as they were on the bus (every sender's, error frames too), with
the kernel's receive timestamps (CLOCK_REALTIME; a user-mode guest takes it from this host). Its own messages
go to logs/candump-IFACE.log. actuator_gw/hil_cylinders.dbc decodes the frames (docs/can-protocol.md, "The bus
log and the DBC file"); tests/deploy/bus_log_test.py checks a run's log against actuators/state in the record.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

from .guest_agent import GuestJob
from .hosts import in_netns

# candump runs at the lowest priority (nice 19): in a user-mode guest each of its two system calls per frame
# costs about 0.1 ms, and the rig's processes come first. What it cannot take at once waits in its socket's
# receive buffer (set with SO_RCVBUFFORCE, as root), large enough for a real-time run's whole traffic (about
# 5700 frames/s of about 1 kB each in the kernel), and is drained after the run (BusLog.stop waits until the
# file stops growing).
RCVBUF_BYTES = 64 << 20
NICE = 19
DRAIN_QUIET_S = 0.5   # the log is complete when it has not grown for this long after the processes stopped
DRAIN_MAX_S = 60.0


def candump_argv(iface: str) -> list[str]:
    """candump in log format on IFACE: every data frame (filter 0:0) and every error frame (#FFFFFFFF); -D: it
    keeps listening when the interface goes down (the fault can_down) and comes up again."""
    return ["nice", "-n", str(NICE), "candump", "-L", "-D", "-r", str(RCVBUF_BYTES), f"{iface},0:0,#FFFFFFFF"]


def bus_log_path(out: Path, iface: str) -> Path:
    return out / "can" / f"{iface}.log"


class BusLog:
    """candump on one interface: on this host (in the namespace `netns`, None: the launcher's own), or inside
    the guest host `guest` (through its agent; the file lands on the shared root file system)."""

    def __init__(self, iface: str, out: Path, log_dir: Path, netns: str | None = None, guest=None):
        self.iface, self.netns, self.guest = iface, netns, guest
        self.path = bus_log_path(out, iface)
        self.log_path = log_dir / f"candump-{iface}.log"
        self.proc: subprocess.Popen | None = None
        self.job: GuestJob | None = None

    def start(self, timeout_s: float = 10.0):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.write_bytes(b"")
        argv = candump_argv(self.iface)
        if self.guest is not None:
            self.job = GuestJob(self.guest.ctrl, f"candump-{self.iface}", argv, self.guest.env, os.getcwd(),
                                self.log_path, stdout=self.path)
            deadline = time.monotonic() + timeout_s
            while self.job.pid() is None:  # started by the agent (it polls every 0.1 s)
                if self.job.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"bus log of {self.iface}: candump did not start in guest host "
                                       f"'{self.guest.name}' (see {self.log_path})")
                time.sleep(0.02)
        else:
            if shutil.which("candump") is None:
                raise RuntimeError("bus log: candump not found (package can-utils; deploy/hil setup installs it)")
            with open(self.path, "ab") as out, open(self.log_path, "ab") as err:
                self.proc = subprocess.Popen(in_netns(self.netns) + argv, stdout=out, stderr=err,
                                             stdin=subprocess.DEVNULL, start_new_session=True)
        self._wait_listening(timeout_s)

    def _wait_listening(self, timeout_s: float):
        """Until candump has its socket (its first frames are the boot-ups of the cylinders started next)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.poll() is not None:
                raise RuntimeError(f"bus log of {self.iface}: candump exited with {self.poll()} "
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
        raise RuntimeError(f"bus log of {self.iface}: candump has no socket after {timeout_s:g} s")

    def poll(self) -> int | None:
        if self.job is not None:
            return self.job.poll()
        return None if self.proc is None else self.proc.poll()

    def drain(self):
        """Waits until the log has not grown for DRAIN_QUIET_S (candump has written what its socket held)."""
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
        """SIGTERM (candump flushes its output and exits 0), SIGKILL after grace_s. Returns its exit status."""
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
                   log_dir: Path) -> dict[str, BusLog]:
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
            logs[iface] = BusLog(iface, out, log_dir, None if guest else netns.get("can:" + iface), guest)
            logs[iface].start()
    except BaseException:
        stop_bus_logs(logs)
        raise
    return logs


def stop_bus_logs(logs: dict[str, BusLog]) -> dict[str, dict]:
    """Stops every bus log; run.json's summary: the file (relative to OUT), its frames, candump's exit."""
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
        summary[iface] = {"file": f"can/{b.path.name}", "frames": frames, "candump_exit": rc}
    return summary
