"""The scenario file (TOML) of hil-launch: schema, parsing, validation, variables (docs/scenario-format.md).

load_scenario(path, registry) reads one file into a Scenario or raises ScenarioError naming the file, the key
and what is wrong; with the registry (registry.py) it also checks the codes the assertions name or number and
every fault's kind and target. Nothing here starts a process or touches the network: the command line
(cli.py) turns every ScenarioError into exit status 2 before anything starts.
"""
from __future__ import annotations

import ipaddress
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from . import ROOT
from .registry import Registry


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
    resolved_variables: dict = field(default_factory=dict)  # the variables of the run (run.py), {out}, {bin} too
    registry: Registry | None = None  # what the scenario was checked against (the report reads codes there)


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


def load_scenario(path: Path, registry: Registry | None = None) -> Scenario:
    """The scenario of file `path`; with `registry` also its codes and fault kinds checked (check_registry)."""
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
    sc = Scenario(path, name, description, variables, processes, faults, asserts, wait_for, timeout_s, domain_id,
                  hosts, references, security, can_interfaces, best_effort)
    if registry is not None:
        check_registry(sc, registry)
        sc.registry = registry
    return sc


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
    except (ValueError, IndexError, AttributeError) as e:  # a lone brace, {0}, {a.b}
        raise ScenarioError(f"argument '{text}': not a text with {{variables}} ({e}; a literal brace is {{{{ or }}}})")


def apply_overrides(sc: Scenario, overrides: list[str]):
    """hil-launch --set VAR=VALUE: each replaces (or adds) a [variables] entry."""
    for s in overrides:
        if "=" not in s:
            raise ScenarioError(f"--set '{s}': expected VAR=VALUE")
        k, v = s.split("=", 1)
        sc.variables[k] = v



# Assertion keys that hold a code: a number or a name of the registry (code = "actuator_gw.link_down").
HEALTH_CODE_ASSERTS = ("health_event_after_fault", "health_events_at_most")
EXIT_CODE_ASSERTS = ("process_exit",)


def _exe_name(exe: str) -> str:
    return Path(exe).name


def check_registry(sc: Scenario, registry: Registry):
    """The scenario against the registry: every code an assertion names or numbers is a health code (exit code
    for process_exit) of the registry, names become their numbers in sc.asserts; every fault's kind is a fault
    kind of the registry, performed by this launcher exactly when the registry says so; a FaultCommand's target
    is of the kind's target type, and a process of the scenario runs its performer."""
    where = str(sc.path)
    for i, a in enumerate(sc.asserts):
        if "code" not in a or a["kind"] not in HEALTH_CODE_ASSERTS + EXIT_CODE_ASSERTS:
            continue
        wa = f"{where}: assert[{i}].code"
        ref = a["code"]
        if isinstance(ref, bool) or not isinstance(ref, (int, str)):
            raise ScenarioError(f"{wa}: expected a code number or a name of the registry, got {ref!r}")
        if a["kind"] in EXIT_CODE_ASSERTS:
            if isinstance(ref, int) and -64 <= ref <= -1:
                continue  # ended by signal -ref (as subprocess reports it)
            e = registry.exit(ref)
            if e is None:
                raise ScenarioError(f"{wa}: {ref!r} is not an exit code of the registry ({registry.path}; "
                                    f"known: {', '.join(f'{x.code} {x.name}' for x in registry.exit_codes)}; "
                                    f"-N: ended by signal N){registry.suggest(ref, 'exit')}")
            a["code"] = e.code
            continue
        h = registry.health(ref)
        if h is None:
            what = "health code name" if isinstance(ref, str) else "health code"
            raise ScenarioError(f"{wa}: {ref!r} is not a {what} of the registry ({registry.path})"
                                f"{registry.suggest(ref, 'health')}")
        a["code"] = h.code
    exes = {_exe_name(p.exe) for p in sc.processes}
    unresolved = any("{" in e for e in exes)  # an exe given by a variable: its program is known only at the run
    for i, f in enumerate(sc.faults):
        wf = f"{where}: fault[{i}] ({f.name})"
        fk = registry.fault_kind(f.kind)
        if fk is None:
            raise ScenarioError(f"{wf}.kind: unknown fault kind '{f.kind}' (the registry's, {registry.path}: "
                                f"{', '.join(k.kind for k in registry.fault_kinds)}){registry.suggest(f.kind, 'fault')}")
        ours = f.kind in PROCESS_FAULTS or f.kind in LAUNCHER_FAULTS
        if (fk.performer == LAUNCHER_PERFORMER) != ours:
            raise ScenarioError(f"{wf}.kind: '{f.kind}' is performed by {fk.performer} in the registry, but "
                                f"{'by' if ours else 'not by'} this launcher: the launcher and the registry disagree")
        if ours:
            continue  # the launcher's own: target and parameters checked by load_scenario / check_launcher_fault
        why = _target_mismatch(f.target, fk.target, sc)
        if why is None:
            raise ScenarioError(f"{wf}.kind: '{f.kind}' has a target type '{fk.target}' in the registry that this "
                                f"launcher does not know")
        if why:
            raise ScenarioError(f"{wf}.target: '{f.target}' is not a {fk.target} ({TARGET_TYPES[fk.target]}): {why}")
        performer = fk.performer
        if fk.target == "fault_target":  # "clear": performed by the process its target names
            performer = "plant_sim" if _target_mismatch(f.target, "plant_sim_sensor", sc) == "" else "cylinder_sim"
        if performer not in exes and not unresolved:
            raise ScenarioError(f"{wf}: '{f.kind}' is performed by {performer}, and no process of the scenario runs "
                                f"it (exe = \"{performer}\")")


LAUNCHER_PERFORMER = "launcher"
# The registry's fault target types that a FaultCommand's target can be (the launcher's own faults: checked by
# load_scenario): what each looks like.
TARGET_TYPES = {
    "plant_sim_sensor": "\"plant_sim\", \"plant_sim:*\", \"plant_sim:SENSOR\" or \"plant_sim:#INDEX\"",
    "cylinder": "\"cylinder_sim\", a cylinder's name \"A03\" or \"cylinder_sim/A03\"",
    "rogue_trigger": "the --on-fault NAME of a hil-rogue process of the scenario",
    "fault_target": "a plant_sim_sensor or a cylinder",
}


def _on_fault_names(sc: Scenario) -> list[str]:
    """The --on-fault NAME (or --on-fault=NAME) arguments of the scenario's hil-rogue processes."""
    names = []
    for p in sc.processes:
        if _exe_name(p.exe) != "hil-rogue" and "{" not in p.exe:
            continue
        for j, arg in enumerate(p.args):
            if arg == "--on-fault" and j + 1 < len(p.args):
                names.append(p.args[j + 1])
            elif arg.startswith("--on-fault="):
                names.append(arg.split("=", 1)[1])
    return names


def _target_mismatch(target: str, target_type: str, sc: Scenario) -> str | None:
    """Why `target` is not of the registry's `target_type` ("" when it is; None: a type unknown here)."""
    names = {p.name for p in sc.processes}
    if target_type == "plant_sim_sensor":
        if target == "plant_sim" or (target.startswith("plant_sim:") and len(target) > len("plant_sim:")):
            return ""
        return "plant_sim takes only targets that begin with \"plant_sim:\""
    if target_type == "cylinder":
        if target == "cylinder_sim" or (target.startswith("cylinder_sim/") and len(target) > len("cylinder_sim/")):
            return ""
        if not target or any(c in target for c in ":/* "):
            return "not a cylinder name"
        if target in names:
            return f"'{target}' is a process of the scenario, not a cylinder"
        return ""
    if target_type == "rogue_trigger":
        triggers = _on_fault_names(sc)
        if target in triggers or any("{" in t for t in triggers):
            return ""
        return (f"no hil-rogue process of the scenario has --on-fault {target} "
                f"({', '.join(triggers) or 'none has --on-fault'})")
    if target_type == "fault_target":
        a, b = _target_mismatch(target, "plant_sim_sensor", sc), _target_mismatch(target, "cylinder", sc)
        return "" if "" in (a, b) else f"{a}; nor a cylinder: {b}"
    return None
