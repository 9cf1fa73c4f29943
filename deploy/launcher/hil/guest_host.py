"""A scenario host that is a user-mode-linux guest ([host.NAME] kind = "uml"): the rig PC of a test stand.

The guest (deploy/vcan-run in guest mode) owns the host's CAN interfaces (vcan, created inside it) and is
linked to the launcher's network by a tap device on the launcher's bridge (inside the launcher's own network
namespace, so no address is set outside namespaces the launcher creates). Its processes are started,
signalled and watched through deploy/launcher/hil/guest_agent.py, which runs inside the guest and shares a
control directory with the launcher on the common root file system. The guest's console and the agent's
own log go to logs/guest-NAME.log; each process logs to logs/PROCESS.log as on any host.

Why: in the user-mode guest every system call traps into the host (about 0.1 ms), so the estimator and the
mpc cannot keep 100 Hz there; the CAN side alone can. docs/rig-guest.md has the picture and the figures.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from . import ROOT
from .guest_agent import GuestJob

AGENT = Path(__file__).resolve().parent / "guest_agent.py"
BOOT_TIMEOUT_S = 90.0


def uml_available() -> str | None:
    """Why a guest host cannot be booted here, or None when it can."""
    if not any(Path(b).is_file() and os.access(b, os.X_OK) for b in ("/usr/bin/linux", "/usr/bin/linux.uml")):
        arch = os.uname().machine
        if arch not in ("x86_64", "amd64"):
            return (f"user-mode-linux exists in Debian for amd64 only (this machine: {arch}): where the kernel "
                    f"has vcan, make the host a namespace (kind \"netns\", e.g. --set rig_kind=netns)")
        return "user-mode-linux is not installed (deploy/hil setup installs it)"
    if os.geteuid() != 0:
        return "a guest host needs root (network namespace, tap device)"
    return None


def _children(pid: int) -> list[int]:
    """The processes whose parent is pid (from /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                stat = f.read()
        except OSError:
            continue
        if int(stat[stat.rindex(")") + 2:].split()[1]) == pid:
            out.append(int(d))
    return out


def kill_session(pid: int):
    """SIGKILL to the process group of pid (the guest's vcan-run, started in a session of its own) and to the
    process groups its descendants made for themselves: vcan-run's `timeout` puts itself and the guest's kernel
    (user-mode linux) in a group of its own, which a kill of vcan-run's group alone missed, so a guest whose
    launcher gave up waiting ran on, orphaned (at SCHED_FIFO with [host.*] rt_priority)."""
    groups, todo = {pid}, [pid]
    while todo:  # descendants first (a killed parent's children are reparented and no longer found)
        p = todo.pop()
        for c in _children(p):
            todo.append(c)
            try:
                groups.add(os.getpgid(c))
            except OSError:
                pass
    for g in groups:
        try:
            os.killpg(g, signal.SIGKILL)
        except OSError:
            pass


# The [host.*] keys that set the guest's kernel up, and deploy/vcan-run's variable for each (docs/rig-guest.md,
# "Stalls in the guest"): rt_runtime_us its real-time throttling (-1: none); softirq_rt_priority its ksoftirqd,
# which delivers the frames once the kernel defers it, above the loops (at normal priority they keep it off the
# CPU and the receive backlog overflows); agent_rt_priority the agent and its jobs (a fault's generator, the
# bus log) above the guest's normal tasks. 0 for a priority (vcan-run leaves it alone) or unset: as the kernel has it.
GUEST_KERNEL_KEYS = {"rt_runtime_us": "VCAN_RUN_RT_RUNTIME_US", "softirq_rt_priority": "VCAN_RUN_SOFTIRQ_PRIORITY",
                     "agent_rt_priority": "VCAN_RUN_COMMAND_RT_PRIORITY"}


class GuestHost:
    """One booted guest: boot() waits until its agent is ready; shutdown() ends its jobs and powers it off."""

    def __init__(self, name: str, address: str, can_interfaces: list[str], lan_ns: str, tap: str, ctrl: Path,
                 log_dir: Path, env: dict, timeout_s: float, rt_priority: int = 0, kernel: dict | None = None):
        self.name, self.address, self.can_interfaces = name, address, can_interfaces
        self.rt_priority = rt_priority
        self.kernel = kernel or {}  # GUEST_KERNEL_KEYS of its [host.*] table
        self.lan_ns, self.tap, self.ctrl, self.log_dir, self.env = lan_ns, tap, ctrl, log_dir, env
        self.timeout_s = timeout_s
        self.log_path = log_dir / f"guest-{name}.log"
        self.proc: subprocess.Popen | None = None
        self._alive = threading.Event()
        self._toucher: threading.Thread | None = None

    def _touch_alive(self):
        while not self._alive.wait(1.0):
            try:
                (self.ctrl / "alive").touch()
            except OSError:
                pass

    def boot(self):
        if self.ctrl.exists():
            shutil.rmtree(self.ctrl)
        (self.ctrl / "jobs").mkdir(parents=True)
        (self.ctrl / "alive").touch()
        self._toucher = threading.Thread(target=self._touch_alive, daemon=True)
        self._toucher.start()
        env = dict(self.env, VCAN_RUN_MODE="uml", VCAN_RUN_TAP=self.tap, VCAN_RUN_ADDRESS=self.address,
                   VCAN_RUN_INTERFACES=" ".join(self.can_interfaces) or "vcan0",
                   VCAN_RUN_TIMEOUT_S=str(int(self.timeout_s + 300)))
        env.update({GUEST_KERNEL_KEYS[k]: str(v) for k, v in self.kernel.items() if v is not None})
        # rt_priority: the whole guest (its kernel and every process in it are host threads) under SCHED_FIFO,
        # as a rig PC has its CPU to itself; 0 leaves it under the normal scheduler.
        chrt = ["chrt", "-f", str(self.rt_priority)] if self.rt_priority > 0 else []
        argv = ["nsenter", f"--net=/run/netns/{self.lan_ns}"] + chrt + [str(ROOT / "deploy" / "vcan-run"), sys.executable,
                                                             str(AGENT), "serve", str(self.ctrl)]
        log = open(self.log_path, "ab")
        log.write(f"--- boot: {' '.join(argv)}\n".encode())
        log.flush()
        self.proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                                     start_new_session=True)
        log.close()
        t0 = time.monotonic()
        while not (self.ctrl / "ready").exists():
            if self.proc.poll() is not None:
                raise RuntimeError(f"guest host '{self.name}' ended during boot (exit {self.proc.returncode}; "
                                   f"see {self.log_path})")
            if time.monotonic() - t0 > BOOT_TIMEOUT_S:
                raise RuntimeError(f"guest host '{self.name}': no agent after {BOOT_TIMEOUT_S:.0f} s "
                                   f"(see {self.log_path})")
            time.sleep(0.05)
        return time.monotonic() - t0

    def exec_prefix(self) -> list[str]:
        """Command prefix that runs a command inside the guest and waits for it (launcher faults)."""
        return [sys.executable, str(AGENT), "exec", str(self.ctrl), "--"]

    def shutdown(self, grace_s: float = 20.0):
        self._alive.set()
        if self.proc is None:
            return
        try:
            (self.ctrl / "stop").touch()
        except OSError:
            pass
        try:
            self.proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            kill_session(self.proc.pid)
            self.proc.wait(10)
        shutil.rmtree(self.ctrl, ignore_errors=True)


class GuestProcess:
    """A scenario process inside a guest host, with the interface of supervise.Supervised."""

    def __init__(self, spec, argv: list[str], env: dict, log_dir: Path, host: GuestHost):
        self.spec, self.argv, self.env, self.host = spec, argv, env, host
        self.netns = None
        self.log_path = log_dir / f"{spec.name}.log"
        self.restarts = 0
        self.exit_codes: list[int] = []
        self.job: GuestJob | None = None
        self.stopped_until: float | None = None

    @property
    def proc(self):  # started or not (Supervised.proc is its Popen)
        return self.job

    def host_pid(self) -> int | None:
        return None  # its pid is the guest's, not this host's

    def start(self):
        with open(self.log_path, "ab") as log:
            log.write(f"\n--- start in guest host '{self.host.name}': {' '.join(self.argv)}\n".encode())
        self.job = GuestJob(self.host.ctrl, self.spec.name, self.argv, self.env, os.getcwd(), self.log_path)

    def poll(self) -> int | None:
        return None if self.job is None else self.job.poll()

    def signal(self, sig):
        if self.job is not None:
            self.job.signal(sig)

    def stop(self, grace_s=3.0):
        if self.job is None or self.job.poll() is not None:
            return
        self.signal(signal.SIGCONT)
        self.signal(signal.SIGTERM)
        if self.job.wait(grace_s + 1.0) is None:  # + the agent's polling and the guest's slow system calls
            self.signal(signal.SIGKILL)
            self.job.wait(5)
