"""Fault injection of a run (the schedule itself is run.py's): process faults (kill, sigstop, restart), the
launcher's own faults on the CAN interfaces and the network (can_down, can_error_frames, can_flood,
command_loss; their parameters are checked by scenario.check_launcher_fault), and FaultCommands on
system/fault for the processes (fault kinds of the registry). A fault with a duration registers the action
that ends it (FaultContext.later), run when due or at the end of the run.
"""
from __future__ import annotations

import math
import random
import shlex
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from .hosts import host_device, in_netns
from .scenario import CAN_ERR_FLAG, LAUNCHER_PERFORMER, PROCESS_FAULTS, FaultSpec, Scenario, _target_mismatch
from .scenario import scheduled
from .supervise import Recorder


class FaultContext:
    """What the launcher's own faults need: the scenario, the namespaces, and the actions that end a fault
    after its duration (link up again, flood stopped, loss removed), run when due or at the end of the run."""

    def __init__(self, sc: Scenario, netns: dict, log_dir: Path, t_start: float):
        self.sc, self.netns, self.log_dir, self.t_start = sc, netns, log_dir, t_start
        self.undo: list[tuple[float, str, object]] = []  # (monotonic deadline, what, action)
        self.guest_prefix: dict[str, list[str]] = {}  # CAN interface -> prefix that runs a command in its guest

    def in_can_ns(self, iface: str) -> list[str]:
        """Command prefix that runs where CAN interface iface is: its namespace or its guest ([] on this host)."""
        if iface in self.guest_prefix:
            return self.guest_prefix[iface]
        ns = self.netns.get("can:" + iface)
        return in_netns(ns)

    def later(self, duration_s: float, what: str, action):
        self.undo.append((time.monotonic() + duration_s if duration_s > 0 else math.inf, what, action))

    def poll(self, events: list, wall: float, sim_t: float):
        now = time.monotonic()
        for item in [u for u in self.undo if u[0] <= now]:
            self.undo.remove(item)
            self._run(item, events, wall, sim_t)

    def undo_all(self, events: list, wall: float, sim_t: float):
        for item in list(self.undo):
            self.undo.remove(item)
            self._run(item, events, wall, sim_t)

    @staticmethod
    def _run(item, events, wall, sim_t):
        _, what, action = item
        try:
            extra = action()
            events.append({"wall_s": wall, "sim_s": sim_t, "what": what + (extra if isinstance(extra, str) else "")})
        except (RuntimeError, OSError) as e:
            events.append({"wall_s": wall, "sim_s": sim_t, "what": f"{what} FAILED: {e}"})
            print(f"hil-launch: {what} failed: {e}", file=sys.stderr)


# A CAN fault in a guest host ([host.*] kind = "uml") runs through its agent: a few hundred ms of wall time
# (the agent's poll, exec in the guest) during which a lockstep loop on this host goes on. Its simulation time
# is therefore read again once the action runs in the guest, so that "sim" detection bounds count from when
# the fault acted, not from when the launcher asked (wall bounds still count from the request: epoch_s).
GUEST_START_TIMEOUT_S = 10.0


def _start_in_can_ns(ctx: FaultContext, f: FaultSpec, recorder: Recorder, sim_t: float,
                     argv: Callable[[Path | None], list[str]], **popen) -> tuple[subprocess.Popen, float]:
    """Start argv(marker) where f's CAN interface is; returns the process and the simulation time from which
    it acts. In a guest host the job creates the marker file once its action has taken effect (the guest shares
    the host's file system but /tmp; an exec in the guest takes 100-300 ms), and the simulation time is read
    then; elsewhere argv gets None and the time is that of the request."""
    prefix, marker = ctx.in_can_ns(f.target), None
    if f.target in ctx.guest_prefix:
        marker = ctx.log_dir / f".fault-{f.name}.started"
        marker.unlink(missing_ok=True)
    p = subprocess.Popen(prefix + argv(marker), stdin=subprocess.DEVNULL, **popen)
    if marker is not None:
        deadline = time.monotonic() + GUEST_START_TIMEOUT_S
        while not marker.exists() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        marker.unlink(missing_ok=True)
        sim_t = max(sim_t, float(recorder.ask("status")["sim_time_s"]))
    return p, sim_t


def _run_in_can_ns(ctx: FaultContext, f: FaultSpec, recorder: Recorder, sim_t: float,
                   argv: Callable[[Path | None], list[str]]) -> float:
    """Run argv(marker) where f's CAN interface is and wait for it (a failure is a launch error); the simulation time
    from which it acts (_start_in_can_ns)."""
    p, sim_t = _start_in_can_ns(ctx, f, recorder, sim_t, argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
    out, _ = p.communicate()
    if p.returncode != 0:
        raise RuntimeError(f"'{shlex.join(p.args)}' failed (exit {p.returncode}): {out.strip()}")
    return sim_t


def _cmd(argv: list[str]):
    r = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"'{shlex.join(argv)}' failed (exit {r.returncode}): {r.stdout.strip()}")


def _stop_process(p: subprocess.Popen):
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(3)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


def _error_frame_socket(iface: str) -> socket.socket:
    s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    s.bind((iface,))
    return s


def _error_frame(can_id: int) -> bytes:
    # struct can_frame: can_id (with CAN_ERR_FLAG: an error frame, as `cansend IFACE 20000040#...` sends), dlc 8
    return struct.pack("=IB3x8s", can_id, 8, bytes(8))


def _send_error_frames(sock: socket.socket, can_id: int, count: int, spread_s: float):
    """Frames 2..count (the first went out at the injection), spread evenly over spread_s."""
    try:
        for _ in range(1, count):
            if spread_s > 0:
                time.sleep(spread_s / (count - 1))
            sock.send(_error_frame(can_id))
    except OSError as e:
        print(f"hil-launch: error frames: {e}", file=sys.stderr)
    finally:
        sock.close()


class Flood:
    """Garbage frames from a raw CAN socket in a thread (no process start-up: the first frame goes out at once):
    random 11-bit ids, DLC 0..8 and data from a seeded generator, one every gap_ms (below 0.05 ms: as fast as
    the socket takes them; ENOBUFS waits briefly), until stop() or duration_s."""

    def __init__(self, iface: str, gap_ms: float, seed: int, duration_s: float):
        self.rng = random.Random(seed)
        self.sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        self.sock.bind((iface,))
        self.gap_s, self.end = gap_ms / 1e3, time.monotonic() + duration_s
        self.sent = self.refused = 0
        self.running = True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while self.running and time.monotonic() < self.end:
            dlc = self.rng.randrange(9)
            frame = struct.pack("=IB3x8s", self.rng.randrange(0x800), dlc,
                                bytes(self.rng.randrange(256) for _ in range(dlc)).ljust(8, b"\0"))
            try:
                self.sock.send(frame)
                self.sent += 1
            except OSError:
                self.refused += 1
                time.sleep(0.001)
            if self.gap_s >= 5e-5:
                time.sleep(self.gap_s)

    def stop(self) -> str:
        self.running = False
        self.thread.join(5)
        self.sock.close()
        return f" ({self.sent} frames sent, {self.refused} refused by the socket)"


def _command_loss(ns: str, loss: float) -> tuple[str, object]:
    """Drop loss % of the namespace's outgoing RTPS user traffic (UDP to odd ports: user unicast 7400+250d+11+2p
    and user multicast 7400+250d+1; discovery/metatraffic ports are even). nftables where the kernel's nf_tables
    has the ip family, else netem (prio qdisc, u32 filter on the UDP destination port's lowest bit)."""
    table = "hil_loss"
    mod = 1000
    drop_below = int(round(loss * mod / 100))
    rule = (f"table ip {table} {{\n chain out {{\n  type filter hook output priority 0; policy accept;\n"
            f"  udp dport & 1 == 1 numgen random mod {mod} < {drop_below} counter drop\n }}\n}}\n")
    r = subprocess.run(in_netns(ns) + ["nft", "-f", "-"], input=rule, text=True,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    if r.returncode == 0:
        def undo_nft() -> str:
            listing = subprocess.run(in_netns(ns) + ["nft", "list", "table", "ip", table],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True).stdout
            _cmd(in_netns(ns) + ["nft", "delete", "table", "ip", table])
            words = listing.split()
            dropped = words[words.index("packets") + 1] if "packets" in words else "?"
            return f" ({dropped} packets dropped)"
        return f"nftables numgen random mod {mod} < {drop_below} on udp dport & 1 == 1", undo_nft
    dev = host_device(ns)
    tc = in_netns(ns) + ["tc"]
    _cmd(tc + ["qdisc", "add", "dev", dev, "root", "handle", "1:", "prio", "bands", "3", "priomap"] + ["1"] * 16)
    _cmd(tc + ["qdisc", "add", "dev", dev, "parent", "1:3", "handle", "30:", "netem", "loss", f"{loss:g}%"])
    _cmd(tc + ["filter", "add", "dev", dev, "parent", "1:", "protocol", "ip", "prio", "1", "u32", "match", "ip",
               "protocol", "17", "0xff", "match", "u16", "0x0001", "0x0001", "at", "22", "flowid", "1:3"])
    def undo_tc() -> str:
        stats = subprocess.run(tc + ["-s", "qdisc", "show", "dev", dev], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True).stdout
        _cmd(tc + ["qdisc", "del", "dev", dev, "root"])
        # "qdisc netem 30: ... Sent B bytes P pkt (dropped D, ...": what reached the netem band and was dropped
        netem = stats[stats.find("qdisc netem"):].split()
        try:
            sent, dropped = netem[netem.index("pkt") - 1], netem[netem.index("(dropped") + 1].rstrip(",")
            return f" (netem: {dropped} of {int(sent) + int(dropped)} user-data packets dropped)"
        except (ValueError, IndexError):
            return ""
    return f"netem loss {loss:g}% on {dev} for udp dport & 1 == 1 (nftables refused: {r.stdout.strip()[:60]})", undo_tc


def inject(f: FaultSpec, procs: dict, recorder: Recorder, events: list, wall: float, sim_t: float,
           ctx: FaultContext | None = None):
    what = f"fault {f.name}: {f.kind} {f.target}"
    # Host clock (CLOCK_REALTIME) of the injection, taken before the action (so a delay measured from it
    # includes the action's own start-up, e.g. the ip command, which is slow in the guest): actuator_gw and
    # cylinder_sim stamp their health events with it, so detection delays need no recorder reception time
    # (which includes the DDS delivery to the recorder).
    epoch_s = time.time()
    performed = True
    if f.kind in PROCESS_FAULTS and procs[f.target].poll() is not None:
        # a signal to a process that has exited does nothing: the fault is not acknowledged (fault_acknowledgements)
        performed = False
        what += f": not performed, {f.target} had already exited ({procs[f.target].poll()})"
    elif f.kind == "kill":
        procs[f.target].signal(signal.SIGKILL)
    elif f.kind == "sigstop":
        sp = procs[f.target]
        sp.signal(signal.SIGSTOP)
        sp.stopped_until = time.monotonic() + f.duration_s
        what += f" for {f.duration_s} s"
    elif f.kind == "restart":
        procs[f.target].signal(signal.SIGTERM)
    elif f.kind == "can_down":
        down = ["ip", "link", "set", f.target, "down"]

        def down_then_mark(marker: Path | None) -> list[str]:  # the marker once the link is down
            return down if marker is None else ["sh", "-c", f"{shlex.join(down)} && : > {shlex.quote(str(marker))}"]
        sim_t = _run_in_can_ns(ctx, f, recorder, sim_t, down_then_mark)
        ctx.later(f.duration_s, f"end of fault {f.name}: ip link set {f.target} up",
                  lambda: _cmd(ctx.in_can_ns(f.target) + ["ip", "link", "set", f.target, "up"]))
        what += f" for {f.duration_s} s"
    elif f.kind == "can_error_frames":
        cls = int(f.parameters[0]) if f.parameters else 0x40
        n = int(f.parameters[1]) if len(f.parameters) > 1 else 1
        can_id = CAN_ERR_FLAG | cls
        if ctx.in_can_ns(f.target):  # the interface is in a [host.*] namespace: cansend there, one shell for all
            send = f"cansend {shlex.quote(f.target)} {can_id:08X}#0000000000000000"
            gap = f"sleep {f.duration_s / (n - 1):.6f}; " if n > 1 and f.duration_s > 0 else ""

            def script(marker: Path | None) -> list[str]:  # the marker once the first frame is out
                mark = f" && : > {shlex.quote(str(marker))}" if marker is not None else ""
                return ["sh", "-c", send + mark + "".join(f"; {gap}{send}" for _ in range(1, n))]
            sim_t = _run_in_can_ns(ctx, f, recorder, sim_t, script)
            sock = None
        else:
            sock = _error_frame_socket(f.target)
            epoch_s = time.time()  # just before the first frame (the gateway may see it before send() returns)
            sock.send(_error_frame(can_id))
        if sock is None:
            pass  # sent above
        elif n > 1 and f.duration_s > 0:
            threading.Thread(target=_send_error_frames, args=(sock, can_id, n, f.duration_s), daemon=True).start()
        else:
            _send_error_frames(sock, can_id, n, 0.0)
        what += f": {n} error frame(s) 0x{can_id:08X}" + (f" over {f.duration_s} s" if f.duration_s > 0 else "")
    elif f.kind == "can_flood":
        gap = f.parameters[0] if f.parameters else 1.0
        seed = int(f.parameters[1]) if len(f.parameters) > 1 else 1
        if ctx.in_can_ns(f.target):  # in a [host.*] namespace or guest host: can_flood there
            # can_flood (actuator_gw/can_flood.cpp) sends a batch per sendmmsg(): gap 0 fills the bus's bit rate
            # (1 Mbit/s, about 10 500 random frames/s), a gap paces one frame per gap_ms. cangen writes one frame
            # per system call: in the user-mode guest a few thousand frames/s, and it takes the rig's CPU to do so.
            argv = [str(Path(ctx.sc.resolved_variables.get("bin", "build/bin")) / "can_flood"), f.target,
                    "--duration-s", f"{f.duration_s:g}", "--seed", str(seed)]
            if gap > 0:
                argv += ["--frames-per-s", f"{1e3 / gap:g}"]
            log_path = ctx.log_dir / f"fault-{f.name}.log"
            with open(log_path, "ab") as log:  # the marker once the first frames are out
                p, sim_t = _start_in_can_ns(ctx, f, recorder, sim_t,
                                            lambda marker: argv + (["--started-file", str(marker)] if marker else []),
                                            stdout=log, stderr=subprocess.STDOUT)

            def stop_flood(p=p, log_path=log_path):
                _stop_process(p)
                lines = log_path.read_text(errors="replace").strip().splitlines()
                return f": {lines[-1]}" if lines and lines[-1].startswith("can_flood") else ""
            ctx.later(f.duration_s, f"end of fault {f.name}: flood on {f.target} stopped", stop_flood)
            what += (f": can_flood {'at the bus rate (1 Mbit/s)' if gap == 0 else f'one frame every {gap:g} ms'}, "
                     f"random 11-bit ids, lengths and data (seed {seed}), for {f.duration_s} s")
        else:
            flood = Flood(f.target, gap, seed, f.duration_s)
            ctx.later(f.duration_s, f"end of fault {f.name}: flood on {f.target} stopped", flood.stop)
            what += (f": random 11-bit ids, lengths and data (seed {seed}) every {gap:g} ms for {f.duration_s} s, "
                     f"from a raw CAN socket")
    elif f.kind == "command_loss":
        loss = f.parameters[0] if f.parameters else 10.0
        ns = ctx.netns[procs[f.target].spec.host]
        how, undo = _command_loss(ns, loss)
        ctx.later(f.duration_s, f"end of fault {f.name}: packet loss of {f.target} removed", undo)
        what += f": {loss:g} % of its outgoing user data dropped ({how})" + (
            f" for {f.duration_s} s" if f.duration_s > 0 else "")
    elif scheduled(f):  # sent at the start, stamped at_s: it began at at_s (the event is logged when seen)
        sim_t = f.at_s
        what += f" (sent ahead, stamped t = {f.at_s:g} s)"
    else:  # a FaultCommand on system/fault, for the process named target
        params = " ".join(repr(p) for p in f.parameters)
        recorder.ask(f"fault {f.target} {f.kind} {f.duration_s!r} {params}".strip())
    events.append({"wall_s": wall, "sim_s": sim_t, "what": what, "fault": f.name, "kind": f.kind,
                   "target": f.target, "epoch_s": epoch_s, "scheduled": scheduled(f), "performed": performed})


# ---- Acknowledgements: did the performer of each fault act on it? (docs/launcher.md, "Acknowledgements") ----
# A fault that its performer never acknowledges fails the run (one line per fault in the report's assertions):
#   the launcher's own faults (kill, sigstop, restart, can_*, command_loss): performed by the launcher itself;
#     acknowledged by its own fault event (inject() logs it once the action succeeded; a failed action is a
#     launch error and logs none; a signal to a process that had already exited is logged as not performed);
#   FaultCommands for plant_sim and cylinder_sim: a health event of that source, after the command was sent,
#     that names the fault (below); a rejection (plant_sim.fault_rejected, cylinder_sim.fault_rejected) is
#     shown in the line;
#   burst (hil-rogue): hil-rogue publishes no health event; its log line "triggered by FaultCommand 'KIND' on
#     TARGET" is the acknowledgement.
# A plant_sim fault is sent ahead, stamped at_s (scheduled()): plant_sim acknowledges it when it arrives,
# before at_s ("fault scheduled ... from t = AT_S"), so any of its acknowledgements in the run counts.
ACK_HEALTH = {  # performer: (acknowledging health code names, rejecting ones); the events' source is the performer
    "plant_sim": (("plant_sim.fault_applied",), ("plant_sim.fault_rejected",)),
    "cylinder_sim": (("cylinder_sim.fault_injected", "cylinder_sim.fault_cleared"), ("cylinder_sim.fault_rejected",)),
}
ROGUE = "hil-rogue"
ACK_SLACK_S = 0.05  # an acknowledgement's wall time may read up to this before the launcher's (its clock offset)


def check_registry(registry):
    """RegistryError unless the registry holds every health code an acknowledgement is read from."""
    for names in ACK_HEALTH.values():
        for n in names[0] + names[1]:
            registry.health_code(n)


def performer(f: FaultSpec, sc: Scenario) -> str:
    """Who performs fault f: "launcher", or the program the registry names (plant_sim, cylinder_sim, hil-rogue;
    "clear" goes to the process its target names)."""
    fk = sc.registry.fault_kind(f.kind) if sc.registry is not None else None
    if fk is None:
        return "?"
    if fk.performer == LAUNCHER_PERFORMER:
        return LAUNCHER_PERFORMER
    if fk.target == "fault_target":
        return "plant_sim" if _target_mismatch(f.target, "plant_sim_sensor", sc) == "" else "cylinder_sim"
    return fk.performer


def _names_fault(e: dict, f: FaultSpec, who: str) -> bool:
    """Does health event e (from performer who) acknowledge fault f? plant_sim: "...: KIND on TARGET ...";
    cylinder_sim: "CYLINDER: fault KIND ..." for the cylinder the target names (any for "cylinder_sim")."""
    text = e["text"]
    if who == "plant_sim":
        at = text.find(f": {f.kind} on {f.target}")
        end = at + len(f": {f.kind} on {f.target}")
        return at >= 0 and (end == len(text) or text[end] == " ")
    cyl = f.target.split("/", 1)[1] if f.target.startswith("cylinder_sim/") else (
        "" if f.target == "cylinder_sim" else f.target)
    head, sep, rest = text.partition(": fault ")
    if not sep or (cyl and head != cyl):
        return False
    return rest == f.kind or rest.startswith(f.kind + " ")


def _rogue_log_acks(sc: Scenario, result: dict, f: FaultSpec) -> int:
    """How often a hil-rogue of the run logged that fault f's FaultCommand triggered it."""
    line = f"triggered by FaultCommand '{f.kind}' on {f.target}"
    n = 0
    for p in sc.processes:
        if Path(p.exe).name != ROGUE and "{" not in p.exe:
            continue
        log = (result.get("logs") or {}).get(p.name)
        try:
            n += Path(log).read_text(errors="replace").count(line) if log else 0
        except OSError:
            pass
    return n


def fault_acknowledgements(sc: Scenario, result: dict, health: list[dict]) -> list[dict]:
    """One check per [[fault]] of the scenario (the report's assertion rows, kind "fault_acknowledged"): passed
    when its performer acknowledged it (see above). result: run.json's dict (events, logs); health: the record's
    health events with wall_s on the launcher's clock (report.health_events)."""
    injected = {e["fault"]: e for e in result.get("events", []) if "fault" in e}
    registry = sc.registry
    codes = {}
    if registry is not None:
        for who, (ack, rej) in ACK_HEALTH.items():
            codes[who] = ({registry.health_code(n) for n in ack}, {registry.health_code(n) for n in rej})
    used: set[int] = set()
    rogue_seen: dict[tuple, int] = {}
    checks = []
    for f in sorted(getattr(sc, "faults", []), key=lambda f: f.at_s):
        who = performer(f, sc)
        name = f"fault {f.name} ({f.kind} {f.target}) acknowledged by {who}"
        fe = injected.get(f.name)
        ok, detail = False, ""
        if fe is None:
            detail = (f"never injected: the run ended at simulation t = {float(result.get('sim_s', 0.0)):.3f} s, "
                      f"before at_s = {f.at_s:g} s" if not result.get("launch_error") else
                      f"never injected ({result['launch_error']})")
        elif who == LAUNCHER_PERFORMER:
            ok = fe.get("performed", True)
            detail = (f"{'performed by the launcher' if ok else 'the launcher could not perform it'} at wall "
                      f"{fe['wall_s']:.3f} s: {fe['what']}")
            end_s = float(result.get("sim_s", math.inf))
            if ok and not fe.get("scheduled") and fe["sim_s"] >= end_s:
                # e.g. a bus fault in a guest host that acted only once the lockstep loop on this host was done
                ok = False
                detail = f"acted only after the loop had ended (simulation t = {end_s:.3f} s): {fe['what']}"
        elif who == ROGUE:
            key = (f.kind, f.target)
            rogue_seen[key] = rogue_seen.get(key, 0) + 1
            n = _rogue_log_acks(sc, result, f)
            ok = n >= rogue_seen[key]
            detail = (f"hil-rogue's log: triggered by FaultCommand '{f.kind}' on {f.target}" if ok else
                      f"no hil-rogue of the run logged \"triggered by FaultCommand '{f.kind}' on {f.target}\" "
                      f"(hil-rogue publishes no health event; its log is the acknowledgement)")
        elif who in codes:
            ack, rej = codes[who]
            early = fe.get("scheduled")  # sent ahead at the start: acknowledged before at_s
            cand = [(i, e) for i, e in enumerate(health) if i not in used and e["source"] == who
                    and e["code"] in ack and _names_fault(e, f, who)
                    and (early or e["wall_s"] >= fe["wall_s"] - ACK_SLACK_S)]
            if cand:
                i, e = min(cand, key=lambda c: c[1]["wall_s"])
                used.add(i)
                ok = True
                detail = (f"{who} #{e['code']} at wall {e['wall_s']:.3f} s"
                          + ("" if early else f", {1e3 * (e['wall_s'] - fe['wall_s']):.0f} ms after the injection")
                          + f": {e['text'][:80]}")
            else:
                rejected = [e for e in health if e["source"] == who and e["code"] in rej
                            and (early or e["wall_s"] >= fe["wall_s"] - ACK_SLACK_S)]
                detail = (f"{who} never acknowledged it (no health event {' or '.join(ACK_HEALTH[who][0])} naming "
                          f"{f.kind} on {f.target})"
                          + (f"; it rejected a fault command: {rejected[0]['text'][:80]}" if rejected else ""))
        else:
            detail = f"no acknowledgement known for performer '{who}'"
        checks.append({"kind": "fault_acknowledged", "name": name, "passed": ok, "detail": detail, "goal": False})
    return checks
