#!/usr/bin/python3
"""hil-launch SCENARIO.toml --out DIR: run one scenario of the testbench end to end.

Starts the recorder (hil-recorder, also the launcher's bridge into DDS), then the scenario's processes in
order (each on this host or in a network namespace), waits until the topics the scenario names have
writers, runs until the process with role "clock" exits (or the wall-clock timeout), injects the faults on
schedule, restarts processes by their policy, stops everything (SIGTERM, then SIGKILL), writes the record
(DIR/record.mat, MAT v5: Matlab load() and scipy.io.loadmat read it), evaluates the scenario's
assertions on the record and writes the report (DIR/report.md and DIR/report.html with plots).
Exit status: 0 when every assertion passed, 1 when one failed, 2 for a bad scenario or command line.
The last line printed is the report's path.

The scenario format is documented in README ("Scenarios"); deploy/scenarios/ holds the shipped ones.
"""
from __future__ import annotations

import argparse
import ipaddress
import json
import math
import os
import shlex
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import report as report_mod  # noqa: E402
from guest_host import GuestHost, GuestProcess, uml_available  # noqa: E402


class ScenarioError(Exception):
    """A bad scenario file: says which file, which key and what is wrong."""


PROCESS_FAULTS = {"kill", "sigstop", "restart"}
# Faults the launcher performs itself (on the CAN interfaces and the network of the run; inside the vcan-run
# guest when the scenario runs there). Any other kind is a FaultCommand on system/fault.
#   can_down          target: a CAN interface of can_interfaces; `ip link set down` for duration_s (> 0) wall s
#   can_error_frames  target: a CAN interface; parameters [error_class, count]: count (default 1) CAN error
#                     frames (CAN_ERR_FLAG | error_class; default 0x40 = CAN_ERR_BUSOFF) written to a raw CAN
#                     socket (as cansend IFACE 20000040#... does), spread over duration_s (default: at once). vcan passes them on to every reader that asked
#                     for error frames (CAN_RAW_ERR_FILTER), as a controller's own error frames would be.
#   can_flood         target: a CAN interface; parameters [gap_ms, seed] (default 1, 1): garbage frames (random
#                     11-bit ids, lengths and data from a seeded generator, written to a raw CAN socket; cangen
#                     -I r -L r -D r when the interface is in a [host.*] namespace) every gap_ms (0: as fast as
#                     the socket takes them) for duration_s (> 0) wall s
#   command_loss      target: a process with host = a [host.*] namespace; parameters [loss_percent] (default 10):
#                     that share of its outgoing UDP user-data packets (RTPS user traffic: odd destination
#                     ports; discovery uses the even ones) dropped at random, for duration_s wall s (0: to the
#                     end): nftables `numgen random` in the namespace, else (no ip family in nf_tables, as in
#                     the user-mode guest) netem behind a u32 filter on the namespace's veth
LAUNCHER_FAULTS = {"can_down", "can_error_frames", "can_flood", "command_loss"}


def scheduled(f) -> bool:
    """A FaultCommand for plant_sim, which begins a fault at the command's stamp (simulation time): the launcher
    sends it once discovery is done, stamped at_s, so that it begins at at_s exactly, however late the launcher
    sees the simulation reach at_s (a lockstep run is then the same in every run). Other processes apply a
    FaultCommand on arrival: theirs go out when the recorder has seen plant/truth reach at_s."""
    return (f.kind not in PROCESS_FAULTS and f.kind not in LAUNCHER_FAULTS
            and (f.target == "plant_sim" or f.target.startswith("plant_sim:")))


CAN_ERR_FLAG = 0x20000000
CAN_ERR_MASK = 0x1FFFFFFF
ASSERT_KINDS = {
    "final_energy_fraction_below", "withdrawn_at_least_J", "withdrawn_fraction_of_at_least", "forces_within_limits",
    "energy_balance_closes", "record_complete", "health_event_after_fault", "no_health_event", "process_exit",
    "energy_decreasing", "estimation_error_below_m", "device_state_within", "bus_load_percent",
    "tpdo_missing_at_most", "deadline_misses_within_floor", "health_events_at_most", "end_to_end_latency_below_ms",
}


@dataclass
class ProcessSpec:
    name: str
    exe: str
    args: list[str]
    host: str = "local"
    restart: str = "never"
    max_restarts: int = 0
    role: str = ""
    start_delay_s: float = 0.0


@dataclass
class FaultSpec:
    at_s: float
    kind: str
    target: str
    duration_s: float = 0.0
    parameters: list[float] = field(default_factory=list)
    name: str = ""


@dataclass
class Scenario:
    path: Path
    name: str
    description: str
    variables: dict
    processes: list[ProcessSpec]
    faults: list[FaultSpec]
    asserts: list[dict]
    wait_for_topics: list[str]
    timeout_s: float
    domain_id: int | None
    hosts: dict
    references: dict
    security: bool = False
    can_interfaces: list[str] = field(default_factory=list)
    best_effort_topics: list[str] = field(default_factory=list)


def _get(table: dict, key: str, kind, where: str, default=None, required=False):
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: expected a table, got {type(table).__name__} {table!r}")
    if key not in table:
        if required:
            raise ScenarioError(f"{where}: missing key '{key}'")
        return default
    value = table[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind):
        raise ScenarioError(f"{where}.{key}: expected {kind.__name__}, got {type(value).__name__} {value!r}")
    return value


def load_scenario(path: Path) -> Scenario:
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file")
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: TOML syntax error: {e}")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: not UTF-8 text: {e}")
    where = str(path)
    known_top = {"scenario", "variables", "process", "fault", "assert", "host", "reference"}
    for k in doc:
        if k not in known_top:
            raise ScenarioError(f"{where}: unknown table '{k}' (known: {', '.join(sorted(known_top))})")
    sc = _get(doc, "scenario", dict, where, required=True)
    w = f"{where}: [scenario]"
    name = _get(sc, "name", str, w, required=True)
    description = _get(sc, "description", str, w, "")
    timeout_s = _get(sc, "timeout_s", float, w, 600.0)
    if timeout_s <= 0:
        raise ScenarioError(f"{w}.timeout_s: must be > 0, got {timeout_s}")
    domain_id = _get(sc, "domain_id", int, w, None)
    wait_for = _get(sc, "wait_for_topics", list, w, [])
    variables = dict(_get(doc, "variables", dict, where, {}))
    variables.setdefault("root", str(ROOT))
    if not all(isinstance(t, str) for t in wait_for):
        raise ScenarioError(f"{w}.wait_for_topics: expected a list of topic names")
    if not all(isinstance(v, (str, int, float)) for v in variables.values()):
        raise ScenarioError(f"{where}: [variables]: values must be strings or numbers")
    hosts = _get(doc, "host", dict, where, {})
    for h, spec in hosts.items():
        if not isinstance(spec, dict) or "address" not in spec:
            raise ScenarioError(f"{where}: [host.{h}] needs 'address' (its veth address, e.g. 10.200.0.1/24)")
    processes = []
    for i, p in enumerate(_get(doc, "process", list, where, [], required=True)):
        wp = f"{where}: process[{i}]"
        spec = ProcessSpec(
            name=_get(p, "name", str, wp, required=True),
            exe=_get(p, "exe", str, wp, required=True),
            args=[str(a) for a in _get(p, "args", list, wp, [])],
            host=_get(p, "host", str, wp, "local"),
            restart=_get(p, "restart", str, wp, "never"),
            max_restarts=_get(p, "max_restarts", int, wp, 3),
            role=_get(p, "role", str, wp, ""),
            start_delay_s=_get(p, "start_delay_s", float, wp, 0.0),
        )
        if spec.restart not in ("never", "on-failure", "always"):
            raise ScenarioError(f"{wp}.restart: '{spec.restart}' is not one of never, on-failure, always")
        if spec.host != "local" and spec.host not in hosts:
            raise ScenarioError(f"{wp}.host: '{spec.host}' is not 'local' nor a [host.*] of the scenario")
        for k in p:
            if k not in ("name", "exe", "args", "host", "restart", "max_restarts", "role", "start_delay_s"):
                raise ScenarioError(f"{wp}: unknown key '{k}'")
        processes.append(spec)
    names = [p.name for p in processes]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{where}: process names must be unique, got {names}")
    if sum(1 for p in processes if p.role == "clock") != 1:
        raise ScenarioError(f"{where}: exactly one process needs role = \"clock\" (the one whose exit ends the run)")
    faults = []
    for i, f in enumerate(_get(doc, "fault", list, where, [])):
        wf = f"{where}: fault[{i}]"
        spec = FaultSpec(
            at_s=_get(f, "at_s", float, wf, required=True),
            kind=_get(f, "kind", str, wf, required=True),
            target=_get(f, "target", str, wf, required=True),
            duration_s=_get(f, "duration_s", float, wf, 0.0),
            parameters=[float(x) for x in _get(f, "parameters", list, wf, [])],
            name=_get(f, "name", str, wf, f"fault{i}"),
        )
        if spec.kind in PROCESS_FAULTS and spec.target not in names:
            raise ScenarioError(f"{wf}.target: '{spec.target}' is not a process of the scenario ({', '.join(names)})")
        if spec.at_s < 0:
            raise ScenarioError(f"{wf}.at_s: must be >= 0")
        if spec.duration_s < 0:
            raise ScenarioError(f"{wf}.duration_s: must be >= 0, got {spec.duration_s}")
        for k in f:
            if k not in ("at_s", "kind", "target", "duration_s", "parameters", "name"):
                raise ScenarioError(f"{wf}: unknown key '{k}' (known: at_s, kind, target, duration_s, parameters, name)")
        faults.append(spec)
    asserts = []
    for i, a in enumerate(_get(doc, "assert", list, where, [])):
        wa = f"{where}: assert[{i}]"
        kind = _get(a, "kind", str, wa, required=True)
        if kind not in ASSERT_KINDS:
            raise ScenarioError(f"{wa}.kind: unknown assertion '{kind}' (known: {', '.join(sorted(ASSERT_KINDS))})")
        if kind in ("health_event_after_fault", "device_state_within") and a.get("fault") not in [f.name for f in faults]:
            raise ScenarioError(f"{wa}.fault: '{a.get('fault')}' names no fault of the scenario")
        if not isinstance(a.get("goal", False), bool):
            raise ScenarioError(f"{wa}.goal: expected true or false (true: a target that is reported but does not "
                                f"fail the run), got {a['goal']!r}")
        asserts.append(dict(a))
    references = _get(doc, "reference", dict, where, {})
    security = _get(sc, "security", bool, w, False)
    best_effort = _get(sc, "dds_best_effort", list, w, [])
    if not all(isinstance(t, str) and t for t in best_effort):
        raise ScenarioError(f"{w}.dds_best_effort: expected a list of topic names, e.g. [\"mpc/command\"]")
    can_interfaces = _get(sc, "can_interfaces", list, w, [])
    if not all(isinstance(i, str) and i and "/" not in i for i in can_interfaces):
        raise ScenarioError(f"{w}.can_interfaces: expected a list of interface names, e.g. [\"vcan0\"]")
    for i, f in enumerate(faults):
        if f.kind in LAUNCHER_FAULTS:
            check_launcher_fault(f, f"{where}: fault[{i}] ({f.name})", can_interfaces, processes)
    _check_hosts(hosts, where, can_interfaces)
    return Scenario(path, name, description, variables, processes, faults, asserts, wait_for, timeout_s, domain_id,
                    hosts, references, security, can_interfaces, best_effort)


def check_launcher_fault(f: FaultSpec, wf: str, can_interfaces: list[str], processes: list[ProcessSpec]):
    """The parameters of a fault the launcher performs itself: each wrong one named with what is expected."""
    def count(n_max):
        if len(f.parameters) > n_max:
            raise ScenarioError(f"{wf}.parameters: {f.kind} takes at most {n_max} parameter(s), got {f.parameters}")

    if f.kind in ("can_down", "can_error_frames", "can_flood"):
        if f.target not in can_interfaces:
            raise ScenarioError(f"{wf}.target: '{f.target}' is not one of the scenario's can_interfaces "
                                f"({', '.join(can_interfaces) or 'none: set [scenario] can_interfaces'})")
    if f.kind == "can_down":
        count(0)
        if f.duration_s <= 0:
            raise ScenarioError(f"{wf}.duration_s: can_down needs duration_s > 0 (wall seconds the link stays down)")
    elif f.kind == "can_error_frames":
        count(2)
        cls = f.parameters[0] if f.parameters else 0x40
        if cls != int(cls) or not 1 <= cls <= CAN_ERR_MASK:
            raise ScenarioError(f"{wf}.parameters[0]: error_class must be an integer in 1..0x1FFFFFFF (the "
                                f"CAN_ERR_* class bits of linux/can/error.h, e.g. 64 = CAN_ERR_BUSOFF), got {cls}")
        n = f.parameters[1] if len(f.parameters) > 1 else 1
        if n != int(n) or not 1 <= n <= 10000:
            raise ScenarioError(f"{wf}.parameters[1]: count must be an integer in 1..10000, got {n}")
    elif f.kind == "can_flood":
        count(2)
        if f.duration_s <= 0:
            raise ScenarioError(f"{wf}.duration_s: can_flood needs duration_s > 0 (wall seconds of flooding)")
        gap = f.parameters[0] if f.parameters else 1.0
        if not 0 <= gap <= 1000:
            raise ScenarioError(f"{wf}.parameters[0]: gap_ms must be in [0, 1000], got {gap}")
        if len(f.parameters) > 1 and f.parameters[1] != int(f.parameters[1]):
            raise ScenarioError(f"{wf}.parameters[1]: seed must be an integer, got {f.parameters[1]}")
    elif f.kind == "command_loss":
        count(1)
        p = next((p for p in processes if p.name == f.target), None)
        if p is None:
            raise ScenarioError(f"{wf}.target: '{f.target}' is not a process of the scenario "
                                f"({', '.join(q.name for q in processes)})")
        if p.host == "local":
            raise ScenarioError(f"{wf}.target: command_loss drops the packets of '{f.target}' in its own network "
                                f"namespace: give that process host = \"NAME\" and a [host.NAME] table")
        loss = f.parameters[0] if f.parameters else 10.0
        if not 0 < loss <= 100:
            raise ScenarioError(f"{wf}.parameters[0]: loss_percent must be in (0, 100], got {loss}")


def _check_hosts(hosts: dict, where: str, can_interfaces: list[str]):
    """[host.NAME] address: an IPv4 interface address; all in one network (the namespaces share a bridge).
    can_interfaces: CAN interfaces of [scenario] can_interfaces that move into this namespace (the rig's)."""
    nets = set()
    seen = set()
    moved: dict[str, str] = {}
    for h, spec in hosts.items():
        for k in spec:
            if k not in ("address", "can_interfaces", "kind", "rt_priority"):
                raise ScenarioError(f"{where}: [host.{h}]: unknown key '{k}' (known: address, can_interfaces, kind, "
                                    f"rt_priority)")
        prio = spec.get("rt_priority", 0)
        if not isinstance(prio, int) or isinstance(prio, bool) or not 0 <= prio <= 99:
            raise ScenarioError(f"{where}: [host.{h}].rt_priority: expected an integer in 0..99 (SCHED_FIFO of a "
                                f"guest host; 0: normal scheduling), got {prio!r}")
        kind = spec.get("kind", "netns")
        if not isinstance(kind, str) or (kind not in HOST_KINDS and not (kind.startswith("{") and kind.endswith("}"))):
            raise ScenarioError(f"{where}: [host.{h}].kind: {kind!r} is not one of {', '.join(HOST_KINDS)} "
                                f"(or a {{variable}} that names one)")
        ifaces = spec.get("can_interfaces", [])
        if not isinstance(ifaces, list) or not all(isinstance(i, str) for i in ifaces):
            raise ScenarioError(f"{where}: [host.{h}].can_interfaces: expected a list of interface names")
        for i in ifaces:
            if i not in can_interfaces:
                raise ScenarioError(f"{where}: [host.{h}].can_interfaces: '{i}' is not in [scenario] can_interfaces "
                                    f"({', '.join(can_interfaces) or 'none'})")
            if i in moved:
                raise ScenarioError(f"{where}: [host.{h}].can_interfaces: '{i}' already moves to [host.{moved[i]}]")
            moved[i] = h
        try:
            a = ipaddress.IPv4Interface(spec["address"])
        except (ipaddress.AddressValueError, ipaddress.NetmaskValueError, ValueError) as e:
            raise ScenarioError(f"{where}: [host.{h}].address: '{spec['address']}' is not an IPv4 address with "
                                f"prefix length, e.g. 10.200.0.1/24 ({e})")
        if a.network.prefixlen > 30 or a.ip in (a.network.network_address, a.network.broadcast_address):
            raise ScenarioError(f"{where}: [host.{h}].address: {a} is not a host address of a network with room "
                                f"for the launcher's bridge (prefix at most /30)")
        if a.ip in seen:
            raise ScenarioError(f"{where}: [host.{h}].address: {a.ip} is used by another [host.*]")
        seen.add(a.ip)
        nets.add(a.network)
    if len(nets) > 1:
        raise ScenarioError(f"{where}: [host.*] addresses must share one network (one bridge joins them), got "
                            f"{', '.join(str(n) for n in sorted(nets))}")


HOST_KINDS = ("netns", "uml")


def resolve_host_kinds(sc: Scenario, variables: dict):
    """[host.NAME].kind after the variables (kind = "{rig_kind}" lets --set rig_kind=netns run the same
    scenario with the rig as a namespace where the kernel has vcan): sets spec["kind"] to netns or uml."""
    for h, spec in sc.hosts.items():
        kind = expand(str(spec.get("kind", "netns")), variables)
        if kind not in HOST_KINDS:
            raise ScenarioError(f"{sc.path}: [host.{h}].kind: '{kind}' is not one of {', '.join(HOST_KINDS)}")
        spec["kind"] = kind
    for f in sc.faults:
        if f.kind == "command_loss":
            host = next(p.host for p in sc.processes if p.name == f.target)
            if sc.hosts[host]["kind"] == "uml":
                raise ScenarioError(f"{sc.path}: fault {f.name}: command_loss in a guest host ([host.{host}] kind = "
                                    f"\"uml\") is not supported; give {f.target} a host of kind \"netns\"")


def guest_interfaces(sc: Scenario) -> set[str]:
    """The CAN interfaces that live inside a guest host (they do not exist on this host)."""
    return {i for spec in sc.hosts.values() if spec.get("kind") == "uml" for i in spec.get("can_interfaces", [])}


def best_effort_profiles(source: Path, topics: list[str], target: Path) -> Path:
    """deploy/dds/profiles.xml with the writer and reader profiles of `topics` made BEST_EFFORT and VOLATILE
    ([scenario] dds_best_effort: a real-time loop, where a late sample is only late and the acknowledgements of
    reliable delivery cost the user-mode guest's one CPU), written to `target`; every process of the run uses it.
    ScenarioError when a topic has no profile there."""
    import xml.etree.ElementTree as ET
    ns = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
    ET.register_namespace("", ns)
    tree = ET.parse(source)
    found = {t: 0 for t in topics}
    for kind in ("data_writer", "data_reader"):
        for el in tree.getroot().iter(f"{{{ns}}}{kind}"):
            topic = el.get("profile_name")
            if topic not in found:
                continue
            found[topic] += 1
            qos = el.find(f"{{{ns}}}qos")
            for tag, value in (("reliability", "BEST_EFFORT"), ("durability", "VOLATILE")):
                node = qos.find(f"{{{ns}}}{tag}/{{{ns}}}kind")
                if node is None:
                    raise ScenarioError(f"{source}: profile {kind} '{topic}' has no <{tag}><kind>")
                node.text = value
    missing = [t for t, n in found.items() if n < 2]
    if missing:
        raise ScenarioError(f"[scenario] dds_best_effort: no data_writer and data_reader profile for "
                            f"{', '.join(missing)} in {source}")
    tree.write(target, xml_declaration=True, encoding="UTF-8")
    return target


def resolve_variables(variables: dict) -> dict:
    """Variables may refer to each other ({root}/deploy/...): expand until nothing changes."""
    out = {k: str(v) for k, v in variables.items()}
    for _ in range(8):
        changed = False
        for k, v in out.items():
            new = expand(v, out)
            changed |= new != v
            out[k] = new
        if not changed:
            return out
    raise ScenarioError("[variables]: references do not resolve (a cycle?)")


def expand(text: str, variables: dict) -> str:
    try:
        return text.format(**variables)
    except KeyError as e:
        raise ScenarioError(f"argument '{text}': unknown variable {e} (define it in [variables])")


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

    def __init__(self, bin_dir: Path, out: Path, env: dict, log_dir: Path, netns: str | None = None):
        self.log = open(log_dir / "recorder.log", "wb")
        prefix = in_netns(netns)
        self.proc = subprocess.Popen(prefix + [str(bin_dir / "hil-recorder"), "--out", str(out), "--progress-period-s", "0"],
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
        try:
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

    def sample(self, procs: dict, wall_s: float):
        now = time.monotonic()
        if now < self.next_sample:
            return
        self.next_sample = now + self.period_s
        for name, sp in procs.items():
            if sp.host_pid() is not None and sp.poll() is None:
                kb = rss_kB(sp.host_pid())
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


def in_netns(ns: str | None) -> list[str]:
    """Command prefix that runs a command in network namespace ns (none: []). nsenter enters only the network
    namespace; `ip netns exec` also makes a mount namespace (mount --make-rslave /), which fails where / is no
    mount point (a chroot, such as a clean-machine check)."""
    return ["nsenter", f"--net=/run/netns/{ns}"] if ns else []


def _ip(*args, netns: str | None = None):
    argv = in_netns(netns) + list(args)
    r = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"network set-up: '{shlex.join(argv)}' failed: {r.stdout.strip()}")


def bridge_address(sc: Scenario) -> str:
    """The launcher's end of the [host.*] network: the highest host address of their network not taken."""
    addrs = [ipaddress.IPv4Interface(h["address"]) for h in sc.hosts.values()]
    taken = {a.ip for a in addrs}
    net = addrs[0].network
    ip = next(a for a in reversed(list(net.hosts())) if a not in taken)
    return f"{ip}/{net.prefixlen}"


def setup_hosts(sc: Scenario, prefix: str) -> dict[str, str]:
    """The scenario's network, all inside network namespaces the launcher creates (no address is set outside
    them): the launcher's own namespace PREFIX-lan holds a bridge with an address in the [host.*] network, and
    this host's processes (local ones and the recorder) run there. Each [host.NAME] of kind "netns" becomes a
    namespace of its own joined to the bridge by a veth pair; each of kind "uml" gets a tap device on the
    bridge, which its user-mode guest takes as vec0 (guest_host.py). UDP between all of them, multicast
    discovery included. CAN interfaces of netns hosts move into their namespace; the scenario's other CAN
    interfaces on this host move into the launcher's. Returns the namespace of each host ("local": the
    launcher's; "tap:NAME": the tap of a guest host; "can:IFACE": where IFACE is); on an error what was made is
    removed again and RuntimeError says what failed."""
    netns: dict[str, str] = {}
    lan, br = f"{prefix}-lan", f"{prefix}br"
    try:
        _ip("ip", "netns", "add", lan)
        netns["local"] = lan
        _ip("ip", "link", "set", "lo", "up", netns=lan)
        _ip("ip", "link", "add", br, "type", "bridge", netns=lan)
        _ip("ip", "link", "set", br, "type", "bridge", "forward_delay", "0", "mcast_snooping", "0", netns=lan)
        _ip("ip", "addr", "add", bridge_address(sc), "dev", br, netns=lan)
        _ip("ip", "link", "set", br, "up", "multicast", "on", netns=lan)
        _ip("ip", "route", "add", "224.0.0.0/4", "dev", br, netns=lan)
        for i, (h, spec) in enumerate(sc.hosts.items()):
            if spec.get("kind", "netns") == "uml":
                tap = f"{prefix}t{i}"
                _ip("ip", "tuntap", "add", "dev", tap, "mode", "tap", netns=lan)
                _ip("ip", "link", "set", tap, "master", br, netns=lan)
                _ip("ip", "link", "set", tap, "up", netns=lan)
                netns["tap:" + h] = tap
                continue
            ns = f"{prefix}-{h}"
            a, b = f"{prefix}v{i}a", f"{prefix}v{i}b"
            _ip("ip", "netns", "add", ns)
            netns[h] = ns
            _ip("ip", "link", "add", a, "type", "veth", "peer", "name", b, netns=lan)
            _ip("ip", "link", "set", b, "netns", ns, netns=lan)
            _ip("ip", "link", "set", a, "master", br, netns=lan)
            _ip("ip", "link", "set", a, "up", netns=lan)
            _ip("ip", "addr", "add", spec["address"], "dev", b, netns=ns)
            _ip("ip", "link", "set", b, "up", "multicast", "on", netns=ns)
            _ip("ip", "link", "set", "lo", "up", netns=ns)
            _ip("ip", "route", "add", "224.0.0.0/4", "dev", b, netns=ns)
            for can in spec.get("can_interfaces", []):  # the rig's buses go with it
                _ip("ip", "link", "set", can, "netns", ns)
                netns.setdefault("can:" + can, ns)
                _ip("ip", "link", "set", can, "up", netns=ns)
        for can in sc.can_interfaces:  # the rest of this host's buses go with its processes
            if "can:" + can not in netns and can not in guest_interfaces(sc) and Path(f"/sys/class/net/{can}").exists():
                _ip("ip", "link", "set", can, "netns", lan)
                netns["can:" + can] = lan
                _ip("ip", "link", "set", can, "up", netns=lan)
    except (RuntimeError, OSError) as e:
        teardown_hosts(netns)
        raise RuntimeError(f"[host.*] namespaces: {e}")
    return netns


def host_device(netns: str) -> str:
    """The veth end inside a namespace made by setup_hosts (the namespace's only interface besides lo)."""
    r = subprocess.run(in_netns(netns) + ["ip", "-o", "link", "show"], stdout=subprocess.PIPE, text=True)
    for line in r.stdout.splitlines():
        name = line.split(":")[1].strip().split("@")[0]
        if name != "lo":
            return name
    raise RuntimeError(f"namespace {netns} has no veth")


def teardown_hosts(netns: dict[str, str]):
    for h, ns in netns.items():  # CAN interfaces back to this host's namespace first (a netns takes vcan with it)
        if h.startswith("can:"):
            can = h[4:]
            subprocess.run(in_netns(ns) + ["ip", "link", "set", can, "netns", str(os.getpid())],
                           check=False, stderr=subprocess.DEVNULL)
            subprocess.run(["ip", "link", "set", can, "up"], check=False, stderr=subprocess.DEVNULL)
    for h, ns in netns.items():  # deleting a namespace deletes what it holds: veth pairs, taps, the bridge
        if not h.startswith(("can:", "tap:")):
            subprocess.run(["ip", "netns", "delete", ns], check=False, stderr=subprocess.DEVNULL)


_TTY = sys.stderr.isatty()
_last_line = [0.0]


def progress(text: str):
    """On a terminal one line rewritten in place; in a log (CI) a new line every 5 s."""
    if _TTY:
        sys.stderr.write("\r" + text[:150].ljust(150))
        sys.stderr.flush()
    elif time.monotonic() - _last_line[0] >= 5.0:
        _last_line[0] = time.monotonic()
        sys.stderr.write(text + "\n")
        sys.stderr.flush()


def run(sc: Scenario, out: Path, bin_dir: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    log_dir = out / "logs"
    log_dir.mkdir(exist_ok=True)
    # A run's logs are its own: an earlier run into the same DIR leaves none behind (its record and report are
    # overwritten too). Within the run a restarted process appends to its log.
    for old in log_dir.glob("*.log"):
        old.unlink()
    env = dict(os.environ)
    domain = sc.domain_id if sc.domain_id is not None else (os.getpid() % 200) + 20
    env["HIL_DOMAIN_ID"] = str(domain)
    env["HIL_DDS_PROFILES"] = str(ROOT / "deploy/dds/profiles.xml")
    if sc.best_effort_topics:
        try:
            env["HIL_DDS_PROFILES"] = str(best_effort_profiles(ROOT / "deploy/dds/profiles.xml", sc.best_effort_topics,
                                                               out / "dds-profiles.xml"))
        except ScenarioError as e:
            print(f"hil-launch: {e}", file=sys.stderr)
            return 2
    # UDP only: no shared-memory segment can outlive a killed process, and namespaces need UDP anyway.
    env["HIL_DDS_PARTICIPANT_PROFILE"] = "hil_participant_udp"
    if sc.security:
        # DDS Security: a fresh PKI per run (deploy/security/make-pki), every participant authenticated,
        # each process allowed to publish only its own topics (README, "DDS Security").
        pki = out / "pki"
        subprocess.run([str(ROOT / "deploy/security/make-pki"), str(pki)], check=True, stdout=subprocess.DEVNULL)
        env["HIL_DDS_SECURITY_DIR"] = str(pki)
    else:
        env.pop("HIL_DDS_SECURITY_DIR", None)
    variables = resolve_variables(dict(sc.variables, out=str(out), bin=str(bin_dir)))
    sc.resolved_variables = variables
    shm = ShmTracker()
    memory = MemorySampler()
    try:
        netns = setup_hosts(sc, f"hil{os.getpid() % 10000}") if sc.hosts else {}
    except RuntimeError as e:
        print(f"hil-launch: {e}", file=sys.stderr)
        return 1
    t_start = time.monotonic()
    epoch_offset_s = time.time() - (time.monotonic() - t_start)  # host clock at launcher wall 0
    events: list[dict] = []  # launcher timeline: faults, restarts, exits (wall and sim time)
    faults = FaultContext(sc, netns, log_dir, t_start)
    recorder_offset_s = 0.0

    record = out / "record.mat"
    recorder = Recorder(bin_dir, record, env, log_dir, netns.get("local"))
    guests: dict[str, GuestHost] = {}
    procs: dict[str, Supervised | GuestProcess] = {}
    sim_t = 0.0
    energy = 0.0
    interrupted = False
    launch_error = ""
    try:
        # Guest hosts boot first (a few seconds); their agents then start their processes like any other.
        for i, (h, spec) in enumerate(sc.hosts.items()):
            if spec["kind"] != "uml":
                continue
            g = GuestHost(h, spec["address"], spec.get("can_interfaces", []), netns["local"], netns["tap:" + h],
                          out / f".guest-{h}", log_dir, env, sc.timeout_s, spec.get("rt_priority", 0))
            guests[h] = g
            boot_s = g.boot()
            for iface in g.can_interfaces:
                faults.guest_prefix[iface] = g.exec_prefix()
            events.append({"wall_s": time.monotonic() - t_start, "sim_s": 0.0,
                           "what": f"guest host {h} booted ({boot_s:.1f} s; {spec['address']}, "
                                   f"{', '.join(g.can_interfaces) or 'no CAN'})"})
        # The recorder stamps what it receives with its own wall clock (from its start): the offset to the
        # launcher's puts health events and faults on one time axis in the report.
        # Ask first, then read the launcher's clock: the answer waits for the recorder's start-up (its clock
        # starts after its DDS participant), and both clocks must be read at the same moment.
        recorder_wall_s = float(recorder.ask("status").get("wall_s", 0.0))
        recorder_offset_s = (time.monotonic() - t_start) - recorder_wall_s
        for spec in sc.processes:
            exe = spec.exe if "/" in spec.exe else str(bin_dir / spec.exe)
            argv = [expand(exe, variables)] + [expand(a, variables) for a in spec.args]
            if spec.host in guests:
                procs[spec.name] = GuestProcess(spec, argv, env, log_dir, guests[spec.host])
            else:
                procs[spec.name] = Supervised(spec, argv, env, log_dir, netns.get(spec.host, netns.get("local")))
        for sp in procs.values():
            if sp.spec.start_delay_s:
                time.sleep(sp.spec.start_delay_s)
            sp.start()
            events.append({"wall_s": time.monotonic() - t_start, "sim_s": 0.0, "what": f"start {sp.spec.name}"})
        # Discovery: every topic the scenario waits for has a writer the recorder sees.
        deadline = time.monotonic() + 60
        while sc.wait_for_topics:
            st = recorder.ask("status")
            missing = [t for t in sc.wait_for_topics if st["matched"].get(t, 0) < 1]
            if not missing:
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f"discovery: no writer of {', '.join(missing)} after 60 s (see {log_dir})")
            for sp in procs.values():
                if sp.poll() not in (None, 0) and sp.spec.restart == "never":
                    raise RuntimeError(f"{sp.spec.name} exited with {sp.poll()} during start-up "
                                       f"(see {sp.log_path})")
            time.sleep(0.05)
        events.append({"wall_s": time.monotonic() - t_start, "sim_s": 0.0, "what": "all discovered"})

        pending = sorted(sc.faults, key=lambda f: f.at_s)
        for f in pending:
            if scheduled(f):  # the system/fault writer is transient-local: a reader that matches later gets it
                params = " ".join(repr(p) for p in f.parameters)
                answer = recorder.ask(f"fault_at {f.at_s!r} {f.target} {f.kind} {f.duration_s!r} {params}".strip())
                if "error" in answer:
                    raise RuntimeError(f"fault {f.name}: the recorder refused it: {answer['error']}")
        clock = next(p for p in procs.values() if p.spec.role == "clock")
        last_progress = 0.0
        while True:
            st = recorder.ask("status")
            sim_t, energy = st["sim_time_s"], st["energy_J"]
            now = time.monotonic() - t_start
            while pending and sim_t >= pending[0].at_s:
                f = pending.pop(0)
                inject(f, procs, recorder, events, now, sim_t, faults)
            faults.poll(events, now, sim_t)
            for sp in procs.values():
                if sp.stopped_until is not None and time.monotonic() >= sp.stopped_until:
                    sp.signal(signal.SIGCONT)
                    sp.stopped_until = None
                    events.append({"wall_s": now, "sim_s": sim_t, "what": f"SIGCONT {sp.spec.name}"})
                rc = sp.poll()
                if rc is not None and sp is not clock and sp.proc is not None and sp.stopped_until is None:
                    restart = (sp.spec.restart == "always" or (sp.spec.restart == "on-failure" and rc != 0))
                    if restart and sp.restarts < sp.spec.max_restarts and clock.poll() is None:
                        sp.exit_codes.append(rc)
                        sp.restarts += 1
                        events.append({"wall_s": now, "sim_s": sim_t,
                                       "what": f"restart {sp.spec.name} (exit {rc}, restart {sp.restarts})"})
                        sp.start()
            shm.sample([sp.host_pid() for sp in procs.values() if sp.host_pid() is not None])
            memory.sample(procs, now)
            if clock.poll() is not None:
                events.append({"wall_s": now, "sim_s": sim_t, "what": f"{clock.spec.name} exited {clock.poll()}"})
                break
            if now > sc.timeout_s:
                events.append({"wall_s": now, "sim_s": sim_t, "what": f"timeout after {sc.timeout_s} s"})
                break
            if now - last_progress >= 0.5:
                last_progress = now
                rtf = sim_t / now if now > 0 else 0.0
                progress(f"[hil-launch] {sc.name}: sim t = {sim_t:7.3f} s | real-time factor {rtf:5.2f} | "
                         f"energy left {energy:10.1f} J | wall {now:6.1f} s")
            time.sleep(0.02)
    except KeyboardInterrupt:
        interrupted = True
        events.append({"wall_s": time.monotonic() - t_start, "sim_s": sim_t, "what": "interrupted (Ctrl-C)"})
    except (RuntimeError, OSError, ValueError) as e:
        launch_error = str(e)
        print(f"hil-launch: {e}", file=sys.stderr)
        events.append({"wall_s": time.monotonic() - t_start, "sim_s": sim_t, "what": f"launch error: {e}"})
    finally:
        if _TTY:
            sys.stderr.write("\n")
        faults.undo_all(events, time.monotonic() - t_start, sim_t)
        time.sleep(0.3)  # let the last samples reach the recorder
        shm.sample([sp.host_pid() for sp in procs.values() if sp.host_pid() is not None], force=True)
        for sp in reversed(list(procs.values())):
            sp.stop()
            rc = sp.poll()
            sp.exit_codes.append(rc)
        recorded = recorder.stop()
        for g in guests.values():
            g.shutdown()
        teardown_hosts(netns)
    leftover = shm.leftovers()
    wall = time.monotonic() - t_start
    result = {
        "scenario": sc.name, "wall_s": wall, "sim_s": sim_t, "events": events, "recorded": recorded,
        "exit_codes": {n: sp.exit_codes for n, sp in procs.items()},
        "restarts": {n: sp.restarts for n, sp in procs.items()},
        "leftover_shm": leftover, "interrupted": interrupted, "domain_id": domain, "launch_error": launch_error,
        "logs": {n: str(sp.log_path) for n, sp in procs.items()},
        "memory_kB": memory.series, "recorder_wall_offset_s": recorder_offset_s,
        "epoch_offset_s": epoch_offset_s,
    }
    (out / "run.json").write_text(json.dumps(result, indent=2))
    ok, report_path = report_mod.write_report(sc, out, record if recorded else None, result)
    checks = json.loads((out / "assertions.json").read_text())
    for c in checks:
        if not c["passed"]:
            print(f"hil-launch: {'goal not met' if c.get('goal') else 'FAIL'} {c['name']}: {c['detail']}",
                  file=sys.stderr)
    strict = [c for c in checks if not c.get("goal")]
    goals = [c for c in checks if c.get("goal")]
    print(f"hil-launch: {sc.name}: {'PASS' if ok else 'FAIL'} "
          f"({sum(c['passed'] for c in strict)}/{len(strict)} assertions"
          + (f", goals met {sum(c['passed'] for c in goals)}/{len(goals)}" if goals else "") + ")", file=sys.stderr)
    print(report_path)
    return 0 if ok and not interrupted else 1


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
        import random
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
    if f.kind == "kill":
        procs[f.target].signal(signal.SIGKILL)
    elif f.kind == "sigstop":
        sp = procs[f.target]
        sp.signal(signal.SIGSTOP)
        sp.stopped_until = time.monotonic() + f.duration_s
        what += f" for {f.duration_s} s"
    elif f.kind == "restart":
        procs[f.target].signal(signal.SIGTERM)
    elif f.kind == "can_down":
        _cmd(ctx.in_can_ns(f.target) + ["ip", "link", "set", f.target, "down"])
        ctx.later(f.duration_s, f"end of fault {f.name}: ip link set {f.target} up",
                  lambda: _cmd(ctx.in_can_ns(f.target) + ["ip", "link", "set", f.target, "up"]))
        what += f" for {f.duration_s} s"
    elif f.kind == "can_error_frames":
        cls = int(f.parameters[0]) if f.parameters else 0x40
        n = int(f.parameters[1]) if len(f.parameters) > 1 else 1
        can_id = CAN_ERR_FLAG | cls
        if ctx.in_can_ns(f.target):  # the interface is in a [host.*] namespace: cansend there
            for _ in range(n):
                _cmd(ctx.in_can_ns(f.target) + ["cansend", f.target, f"{can_id:08X}#0000000000000000"])
            n = 1
            sock = None
        else:
            sock = _error_frame_socket(f.target)
            epoch_s = time.time()  # just before the first frame (the gateway may see it before send() returns)
            sock.send(_error_frame(can_id))
        if sock is None:
            pass
        elif n > 1 and f.duration_s > 0:
            threading.Thread(target=_send_error_frames, args=(sock, can_id, n, f.duration_s), daemon=True).start()
        else:
            _send_error_frames(sock, can_id, n, 0.0)
        what += f": {n} error frame(s) 0x{can_id:08X}" + (f" over {f.duration_s} s" if f.duration_s > 0 else "")
    elif f.kind == "can_flood":
        gap = f.parameters[0] if f.parameters else 1.0
        seed = int(f.parameters[1]) if len(f.parameters) > 1 else 1
        if ctx.in_can_ns(f.target):  # in a [host.*] namespace: cangen there
            log = open(ctx.log_dir / f"fault-{f.name}.log", "ab")
            p = subprocess.Popen(ctx.in_can_ns(f.target) + ["cangen", f.target, "-g", f"{gap:g}", "-I", "r", "-L", "r",
                                                            "-D", "r", "-i"],
                                 stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            log.close()
            ctx.later(f.duration_s, f"end of fault {f.name}: flood on {f.target} stopped", lambda: _stop_process(p))
            what += f": cangen -g {gap:g} -I r -L r -D r for {f.duration_s} s"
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
                   "target": f.target, "epoch_s": epoch_s, "scheduled": scheduled(f)})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="hil-launch", description=__doc__.splitlines()[0])
    ap.add_argument("scenario", type=Path, help="scenario file (TOML)")
    ap.add_argument("--out", type=Path, required=True, help="output directory (record, logs, report)")
    ap.add_argument("--bin", type=Path, default=Path(os.environ.get("HIL_BIN_DIR", ROOT / "build/bin")),
                    help="directory of the executables (default build/bin)")
    ap.add_argument("--set", action="append", default=[], metavar="VAR=VALUE",
                    help="override a [variables] entry of the scenario")
    args = ap.parse_args(argv)
    try:
        sc = load_scenario(args.scenario)
        for s in args.set:
            if "=" not in s:
                raise ScenarioError(f"--set '{s}': expected VAR=VALUE")
            k, v = s.split("=", 1)
            sc.variables[k] = v
        for p in sc.processes:
            exe = p.exe if "/" in p.exe else str(args.bin / p.exe)
            exe = expand(exe, resolve_variables(dict(sc.variables, out=str(args.out), bin=str(args.bin))))
            if not os.access(exe, os.X_OK):
                raise ScenarioError(f"{sc.path}: process '{p.name}': executable '{exe}' not found (built?)")
        resolve_host_kinds(sc, resolve_variables(dict(sc.variables, out=str(args.out), bin=str(args.bin))))
        in_guest = guest_interfaces(sc)
        if in_guest:
            why = uml_available()
            if why:
                raise ScenarioError(f"{sc.path}: [host.*] kind = \"uml\": {why}")
            if os.environ.get("HIL_LAUNCH_IN_VCAN_RUN") == "1":
                raise ScenarioError(f"{sc.path}: a guest host ([host.*] kind = \"uml\") cannot boot inside "
                                    f"deploy/vcan-run's guest; run hil-launch on the host")
            if str(args.out.resolve()).startswith("/tmp/"):
                raise ScenarioError(f"--out {args.out}: a guest host writes its logs there, and the guest's /tmp "
                                    f"is its own: choose an output directory outside /tmp")
        missing = [i for i in sc.can_interfaces if i not in in_guest and not Path(f"/sys/class/net/{i}").exists()]
        if missing and in_guest:
            raise ScenarioError(f"{sc.path}: CAN interface(s) {', '.join(missing)} neither on this host nor in a "
                                f"guest host's can_interfaces")
        if missing:
            if os.environ.get("HIL_LAUNCH_IN_VCAN_RUN") == "1":
                raise ScenarioError(f"{sc.path}: CAN interface(s) {', '.join(missing)} missing inside deploy/vcan-run")
            if str(args.out.resolve()).startswith("/tmp/"):
                raise ScenarioError(f"--out {args.out}: this scenario runs inside deploy/vcan-run (no "
                                    f"{', '.join(missing)} here), whose /tmp is the guest's own: choose an "
                                    f"output directory outside /tmp")
    except ScenarioError as e:
        print(f"hil-launch: {e}", file=sys.stderr)
        return 2
    if missing:
        # No vcan here: run this very launcher inside deploy/vcan-run (native vcan or a user-mode-linux guest
        # that sees this filesystem), with absolute paths, and pass its exit status on.
        print(f"hil-launch: {', '.join(missing)} not on this host: running {sc.name} inside deploy/vcan-run",
              file=sys.stderr)
        inner = [sys.executable, str(Path(__file__).resolve()), str(args.scenario.resolve()),
                 "--out", str(args.out.resolve()), "--bin", str(args.bin.resolve())]
        for s in args.set:
            inner += ["--set", s]
        env = dict(os.environ, HIL_LAUNCH_IN_VCAN_RUN="1", VCAN_RUN_INTERFACES=" ".join(sc.can_interfaces))
        return subprocess.call([str(ROOT / "deploy" / "vcan-run")] + inner, env=env)
    return run(sc, args.out.resolve(), args.bin.resolve())


if __name__ == "__main__":
    sys.exit(main())
