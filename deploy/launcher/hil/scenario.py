"""The scenario file (TOML) of hil-launch: schema, parsing, validation, variables (docs/scenario-format.md).

load_scenario(path, registry) reads one file into a Scenario or raises ScenarioError naming the file, the key
and what is wrong; with the registry (registry.py) it also checks the codes the assertions name or number and
every fault's kind and target. Nothing here starts a process or touches the network: the command line
(cli.py) turns every ScenarioError into exit status 2 before anything starts.
"""
from __future__ import annotations

import copy
import difflib
import ipaddress
import math
import string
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
#                     11-bit ids, lengths and data from a seeded generator, written to a raw CAN socket) every
#                     gap_ms (0: as fast as the socket takes them) for duration_s (> 0) wall s; where the
#                     interface is in a [host.*] namespace or guest, can_flood there (one sendmmsg per batch;
#                     gap 0: the bus's full rate, 1 Mbit/s)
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
    dds_profiles: str = ""  # [scenario] dds_profiles: the user's Fast DDS profiles file (text with {variables})


CAN_ERR_FLAG = 0x20000000
CAN_ERR_MASK = 0x1FFFFFFF

# The topics of the testbench that the recorder records (idl/dds.hpp; docs/architecture.md, "Topics and the
# typed publish/subscribe layer"): what wait_for_topics, dds_best_effort and an assertion's topic may name.
# Those with per-sample seq numbers (record_complete) and with forces (forces_within_limits: the topic or its
# record struct name).
TOPICS = ("model/info", "plant/sensors", "plant/truth", "estimator/state", "mpc/command", "actuators/state",
          "mpc/diagnostics", "system/health", "system/fault")
SEQ_TOPICS = ("plant/sensors", "plant/truth", "estimator/state", "mpc/command", "actuators/state", "mpc/diagnostics")
FORCE_TOPICS = ("mpc/command", "actuators/state", "mpc_command", "actuators_state")
# The device states and status flags of actuators/state that device_state_within names (the report's
# DEVICE_STATES and STATUS_FLAGS, deploy/launcher/hil/report.py; launcher_schema_test checks they agree).
DEVICE_STATE_NAMES = ("NOT_READY", "ACTIVE", "HOLD", "FAULT_HOLD", "FAULT_DISABLED")
STATUS_FLAG_NAMES = ("node_lost", "no_feedback")
RESERVED_VARIABLES = ("out", "bin")  # given by the launcher for each run: a scenario cannot define them


# ---- The schema: one table of keys per part of the file ----------------------------------------------------
# Every key of a table is listed here with its type, whether it is required, its default and its range; the
# error for an unknown key lists the allowed ones from here, and docs/scenario-format.md describes the same.
# Types: "str", "float" (a number: int or float), "int", "bool", "list[str]", "list[float]", "args" (strings
# or numbers), "numvar" (a number, or a text with {variables} that resolves to one before the run starts),
# "code" (a number or a registry name), "str|int".

@dataclass(frozen=True)
class Key:
    type: str
    required: bool = False
    default: object = None
    check: object = None  # (value) -> None, or a text saying what is wrong (after the type is right)
    doc: str = ""


def _rng(lo=None, hi=None, lo_open=False, hi_open=False, integer=False):
    def check(v):
        if isinstance(v, str):
            return None  # a {variable}: checked once it is resolved (check_resolved)
        if not math.isfinite(v):
            return f"must be a finite number, got {v!r}"
        if integer and v != int(v):
            return f"must be a whole number, got {v!r}"
        if lo is not None and (v < lo or (lo_open and v == lo)):
            return f"must be {'>' if lo_open else '>='} {lo:g}, got {v!r}"
        if hi is not None and (v > hi or (hi_open and v == hi)):
            return f"must be {'<' if hi_open else '<='} {hi:g}, got {v!r}"
        return None
    return check


def _one_of(*choices):
    def check(v):
        return None if v in choices else f"{v!r} is not one of {', '.join(map(str, choices))}"
    return check


def _nonempty(v):
    return None if v.strip() else "must not be empty"


def _topics(allowed):
    def check(v):
        vs = v if isinstance(v, list) else [v]
        bad = [t for t in vs if t not in allowed]
        return f"{', '.join(map(repr, bad))}: not a topic here (one of {', '.join(allowed)})" if bad else None
    return check


def _ifnames(v):
    bad = [i for i in v if not i or "/" in i or len(i) > 15 or any(c.isspace() for c in i)]
    return f"{bad!r}: not interface names (e.g. \"vcan0\")" if bad else None


def _process_name(v):
    if not v or not all(c.isalnum() or c in "_.-" for c in v):
        return f"{v!r}: a process name is letters, digits, '_', '.' and '-' (its log is logs/NAME.log)"
    return None


GE0, GT0 = _rng(0), _rng(0, lo_open=True)
SEVERITY = _rng(0, 3, integer=True)
SCENARIO_KEYS = {
    "name": Key("str", required=True, check=_nonempty, doc="the scenario's name"),
    "description": Key("str", default=""),
    "timeout_s": Key("float", default=600.0, check=GT0, doc="wall-clock bound of the run"),
    "domain_id": Key("int", default=None, check=_rng(0, 232), doc="DDS domain (default: from the launcher's pid)"),
    "wait_for_topics": Key("list[str]", default=[], check=_topics(TOPICS)),
    "security": Key("bool", default=False),
    "can_interfaces": Key("list[str]", default=[], check=_ifnames),
    "dds_best_effort": Key("list[str]", default=[], check=_topics(TOPICS)),
    "dds_profiles": Key("str", default="", doc="a Fast DDS profiles file of the user's, instead of "
                                               "deploy/dds/profiles.xml ({variables}; relative to the scenario)"),
}
PROCESS_KEYS = {
    "name": Key("str", required=True, check=_process_name),
    "exe": Key("str", required=True, check=_nonempty),
    "args": Key("args", default=[]),
    "host": Key("str", default="local"),
    "restart": Key("str", default="never", check=_one_of("never", "on-failure", "always")),
    "max_restarts": Key("int", default=3, check=_rng(0, 1000)),
    "role": Key("str", default="", check=_one_of("", "clock")),
    "start_delay_s": Key("float", default=0.0, check=_rng(0, 600)),
}
FAULT_KEYS = {
    "name": Key("str", default=None, check=_nonempty),
    "at_s": Key("float", required=True, check=GE0),
    "kind": Key("str", required=True),
    "target": Key("str", required=True, check=_nonempty),
    "duration_s": Key("float", default=0.0, check=GE0),
    "parameters": Key("list[float]", default=[]),
}
HOST_KEYS = {
    "address": Key("str", required=True, doc="its veth address, e.g. 10.200.0.1/24"),
    "kind": Key("str", default="netns"),
    "can_interfaces": Key("list[str]", default=[], check=_ifnames),
    "rt_priority": Key("int", default=0),
    "rt_runtime_us": Key("int", default=None, doc="a uml guest's kernel.sched_rt_runtime_us: -1 no real-time "
                         "throttling, else 0..1000000 per 1 s (unset: the kernel's 950000)"),
    "softirq_rt_priority": Key("int", default=0, doc="a uml guest's ksoftirqd under SCHED_FIFO (0: normal)"),
    "agent_rt_priority": Key("int", default=0, doc="a uml guest's agent and its jobs under SCHED_FIFO (0: normal)"),
}
ASSERT_COMMON = {
    "kind": Key("str", required=True),
    "name": Key("str", default=None),
    "goal": Key("bool", default=False, doc="true: a target that is reported but does not fail the run"),
}
_CODE = Key("code")
_SOURCE = Key("str", check=_nonempty)
_TEXT = Key("str")
_WITHIN = Key("numvar", check=GE0)
_AFTER = Key("numvar", check=GE0)
ASSERT_KEYS = {
    "final_energy_fraction_below": {"value": Key("numvar", required=True, check=GT0)},
    "withdrawn_at_least_J": {"value": Key("numvar", required=True)},
    "withdrawn_fraction_of_at_least": {"reference": Key("str", required=True), "value": Key("numvar", required=True,
                                                                                               check=GT0)},
    "forces_within_limits": {"topic": Key("str", default="mpc/command", check=_topics(FORCE_TOPICS)),
                             "tolerance": Key("float", check=GE0)},
    "energy_balance_closes": {"tolerance_rel": Key("float", check=GE0)},
    "energy_decreasing": {},
    "record_complete": {"topic": Key("str", required=True, check=_topics(SEQ_TOPICS)),
                        "until_s": Key("numvar", check=GE0), "duplicates": Key("bool")},
    "health_event_after_fault": {"fault": Key("str", required=True), "code": _CODE, "source": _SOURCE,
                                 "text_contains": _TEXT, "within_s": _WITHIN,
                                 "clock": Key("str", default="sim", check=_one_of("sim", "wall"))},
    "no_health_event": {"min_severity": Key("int", check=SEVERITY), "source": _SOURCE},
    "health_events_at_most": {"min_severity": Key("int", check=SEVERITY), "source": _SOURCE, "code": _CODE,
                              "text_contains": _TEXT, "at_most": Key("numvar", check=_rng(0, integer=True))},
    "process_exit": {"process": Key("str", required=True), "code": _CODE},
    "estimation_error_below_m": {"value": Key("numvar", required=True, check=GT0), "after_s": Key("float", check=GE0)},
    "device_state_within": {"fault": Key("str", required=True), "actuator": Key("str|int"),
                            "state": Key("str", check=_one_of(*DEVICE_STATE_NAMES)),
                            "flag": Key("str", check=_one_of(*STATUS_FLAG_NAMES)), "within_s": _WITHIN,
                            "stays": Key("bool"), "at_end": Key("bool"), "until_s": Key("numvar", check=GE0)},
    "bus_load_percent": {"interface": Key("str"), "at_least": Key("numvar", check=_rng(0, 100)),
                         "at_most": Key("numvar", check=_rng(0, 100))},
    "tpdo_missing_at_most": {"fraction": Key("numvar", check=_rng(0, 1)), "count": Key("numvar", check=GE0),
                             "after_s": _AFTER, "until_s": Key("numvar", check=GE0)},
    "deadline_misses_within_floor": {"process": Key("str", required=True), "per_10000_ticks": Key("numvar",
                                                                                                  check=GE0)},
    "memory_growth_at_most": {"mib_per_min": Key("numvar", required=True, check=GE0), "process": Key("str")},
    "end_to_end_latency_below_ms": {"p99": Key("numvar", check=GT0), "max": Key("numvar", check=GT0)},
    "sync_periods_lost_at_most": {"period_s": Key("numvar", required=True, check=GT0), "fault": Key("str"),
                                  "interface": Key("str"), "at_most": Key("numvar", check=_rng(0, integer=True)),
                                  "start": Key("str", default="request", check=_one_of("request", "first_new_id")),
                                  "beyond_background": Key("bool"), "floor": Key("str"), "after_s": _AFTER,
                                  "until_s": Key("numvar", check=GE0)},
}
ASSERT_KINDS = set(ASSERT_KEYS)
# Assertion kinds that need at least one of these keys.
ASSERT_NEEDS_ONE_OF = {
    "tpdo_missing_at_most": ("fraction", "count"),
    "end_to_end_latency_below_ms": ("p99", "max"),
    "bus_load_percent": ("at_least", "at_most"),
}
# numvar keys that are simulation times of the run: at most its duration once the variables are resolved.
RUN_TIME_KEYS = ("until_s", "after_s")
TOP_KEYS = ("scenario", "variables", "process", "fault", "assert", "host", "reference")


def _type_ok(kind: str, v) -> tuple[bool, object]:
    """(is v of schema type `kind`, v normalised: ints of a float key become floats)."""
    num = isinstance(v, (int, float)) and not isinstance(v, bool)
    if kind == "str":
        return isinstance(v, str), v
    if kind == "float":
        return num, float(v) if num else v
    if kind == "int":
        return isinstance(v, int) and not isinstance(v, bool), v
    if kind == "bool":
        return isinstance(v, bool), v
    if kind == "list[str]":
        return isinstance(v, list) and all(isinstance(x, str) for x in v), v
    if kind == "list[float]":
        ok = isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        return ok, [float(x) for x in v] if ok else v
    if kind == "args":
        ok = isinstance(v, list) and all(isinstance(x, (str, int, float)) and not isinstance(x, bool) for x in v)
        return ok, v
    if kind == "numvar":
        return num or isinstance(v, str), float(v) if num else v
    if kind == "code":
        return isinstance(v, (int, str)) and not isinstance(v, bool), v
    if kind == "str|int":
        return isinstance(v, (int, str)) and not isinstance(v, bool), v
    raise AssertionError(f"schema type {kind}")


# How a type error names the type: (the TOML type, what the key holds).
TYPE_TEXT = {"str": ("str", ""), "float": ("float", "a number"), "int": ("int", "an integer"),
             "bool": ("bool", "true or false"), "list[str]": ("list", "a list of strings"),
             "list[float]": ("list", "a list of numbers"), "args": ("list", "a list of strings or numbers"),
             "numvar": ("number", "or a text with {variables} that is one"),
             "code": ("code", "a code number or a name of the registry"), "str|int": ("str", "a name or an index")}


def _suggest(key: str, allowed) -> str:
    close = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def check_table(table, keys: dict, where: str) -> dict:
    """The table checked against its schema `keys`: unknown keys (the allowed ones listed), missing required
    ones, types and ranges; returns its values with the defaults filled in. `where` names file and table."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: expected a table, got {type(table).__name__} {table!r}")
    for k in table:
        if k not in keys:
            raise ScenarioError(f"{where} unknown key '{k}'{_suggest(k, keys)}; allowed: {', '.join(keys)}")
    out = {}
    for k, spec in keys.items():
        if k not in table:
            if spec.required:
                raise ScenarioError(f"{where} missing key '{k}'" + (f" ({spec.doc})" if spec.doc else ""))
            out[k] = copy.copy(spec.default)
            continue
        ok, v = _type_ok(spec.type, table[k])
        if not ok:
            short, long = TYPE_TEXT[spec.type]
            raise ScenarioError(f"{where}.{k}: expected {short}, got {type(table[k]).__name__} {table[k]!r}"
                                + (f" ({long})" if long else ""))
        if spec.check is not None:
            why = spec.check(v)
            if why:
                raise ScenarioError(f"{where}.{k}: {why}")
        out[k] = v
    return out


def load_scenario(path: Path, registry: Registry | None = None) -> Scenario:
    """The scenario of file `path`, checked against the schema above (every key of every table), its
    references (processes, hosts, faults, references, CAN interfaces) and, once its own variables are resolved,
    its times (check_resolved); with `registry` also its codes and fault kinds (check_registry)."""
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file")
    except IsADirectoryError:
        raise ScenarioError(f"{path}: a directory, not a scenario file")
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: TOML syntax error: {e}")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: not UTF-8 text: {e}")
    where = str(path)
    for k in doc:
        if k not in TOP_KEYS:
            raise ScenarioError(f"{where}: unknown table '{k}'{_suggest(k, TOP_KEYS)}; allowed: {', '.join(TOP_KEYS)}")
    if "scenario" not in doc:
        raise ScenarioError(f"{where}: missing table [scenario]")
    sc = check_table(doc["scenario"], SCENARIO_KEYS, f"{where}: [scenario]")
    variables = doc.get("variables", {})
    if not isinstance(variables, dict):
        raise ScenarioError(f"{where}: [variables]: expected a table of NAME = value")
    for k, v in variables.items():
        if not k.isidentifier():
            raise ScenarioError(f"{where}: [variables] '{k}': a variable name is letters, digits and '_' "
                                f"(it is written {{{k}}})")
        if k in RESERVED_VARIABLES:
            raise ScenarioError(f"{where}: [variables] '{k}': reserved, the launcher gives {{{k}}} for each run")
        if isinstance(v, bool) or not isinstance(v, (str, int, float)):
            raise ScenarioError(f"{where}: [variables].{k}: values must be strings or numbers, got {v!r}")
    variables = dict(variables)
    variables.setdefault("root", str(ROOT))
    references = doc.get("reference", {})
    if not isinstance(references, dict):
        raise ScenarioError(f"{where}: [reference]: expected a table of NAME = joules")
    for k, v in references.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ScenarioError(f"{where}: [reference].{k}: expected a number of joules > 0, got {v!r}")
    hosts = doc.get("host", {})
    if not isinstance(hosts, dict):
        raise ScenarioError(f"{where}: [host]: expected tables [host.NAME]")
    for h, spec in hosts.items():  # checked; kept as given (kind is resolved with the variables later)
        check_table(spec, HOST_KEYS, f"{where}: [host.{h}]")
    hosts = {h: dict(spec) for h, spec in hosts.items()}

    plist = doc.get("process")
    if plist is None:
        raise ScenarioError(f"{where}: missing [[process]] (at least one, one of them role = \"clock\")")
    if not isinstance(plist, list) or not plist:
        raise ScenarioError(f"{where}: process: expected [[process]] tables, got {plist!r}")
    processes = []
    for i, p in enumerate(plist):
        v = check_table(p, PROCESS_KEYS, f"{where}: process[{i}]")
        spec = ProcessSpec(v["name"], v["exe"], [str(a) for a in v["args"]], v["host"], v["restart"],
                           v["max_restarts"], v["role"], v["start_delay_s"])
        if spec.host != "local" and spec.host not in hosts:
            raise ScenarioError(f"{where}: process[{i}].host: '{spec.host}' is not 'local' nor a [host.*] of the "
                                f"scenario ({', '.join(hosts) or 'none'})")
        processes.append(spec)
    names = [p.name for p in processes]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{where}: process names must be unique, got {names}")
    if sum(1 for p in processes if p.role == "clock") != 1:
        raise ScenarioError(f"{where}: exactly one process needs role = \"clock\" (the one whose exit ends the run)")

    flist = doc.get("fault", [])
    if not isinstance(flist, list):
        raise ScenarioError(f"{where}: fault: expected [[fault]] tables, got {flist!r}")
    faults = []
    for i, f in enumerate(flist):
        v = check_table(f, FAULT_KEYS, f"{where}: fault[{i}]")
        spec = FaultSpec(v["at_s"], v["kind"], v["target"], v["duration_s"], v["parameters"],
                         v["name"] if v["name"] is not None else f"fault{i}")
        if spec.kind in PROCESS_FAULTS and spec.target not in names:
            raise ScenarioError(f"{where}: fault[{i}].target: '{spec.target}' is not a process of the scenario "
                                f"({', '.join(names)})")
        faults.append(spec)
    fnames = [f.name for f in faults]
    if len(set(fnames)) != len(fnames):
        raise ScenarioError(f"{where}: fault names must be unique (assertions name them), got {fnames}")

    alist = doc.get("assert", [])
    if not isinstance(alist, list):
        raise ScenarioError(f"{where}: assert: expected [[assert]] tables, got {alist!r}")
    asserts = []
    for i, a in enumerate(alist):
        wa = f"{where}: assert[{i}]"
        if not isinstance(a, dict):
            raise ScenarioError(f"{wa}: expected a table, got {a!r}")
        kind = a.get("kind")
        if not isinstance(kind, str):
            raise ScenarioError(f"{wa}: missing key 'kind' (a string: one of {', '.join(sorted(ASSERT_KINDS))})")
        if kind not in ASSERT_KINDS:
            raise ScenarioError(f"{wa}.kind: unknown assertion '{kind}'{_suggest(kind, ASSERT_KINDS)} (known: "
                                f"{', '.join(sorted(ASSERT_KINDS))})")
        # Checked, but kept as written: the report applies each key's default itself (report.py evaluate).
        check_table(a, dict(ASSERT_COMMON, **ASSERT_KEYS[kind]), wa)
        need = ASSERT_NEEDS_ONE_OF.get(kind)
        if need and not any(k in a for k in need):
            raise ScenarioError(f"{wa}: {kind} needs {' or '.join(need)}")
        _check_assert_references(kind, a, wa, names, fnames, references, sc["can_interfaces"], processes)
        asserts.append(dict(a))

    for i, f in enumerate(faults):
        if f.kind in LAUNCHER_FAULTS:
            check_launcher_fault(f, f"{where}: fault[{i}] ({f.name})", sc["can_interfaces"], processes)
    _check_hosts(hosts, where, sc["can_interfaces"])
    out = Scenario(path, sc["name"], sc["description"], variables, processes, faults, asserts,
                   sc["wait_for_topics"], sc["timeout_s"], sc["domain_id"], hosts, references, sc["security"],
                   sc["can_interfaces"], sc["dds_best_effort"], dds_profiles=sc["dds_profiles"])
    if registry is not None:
        check_registry(out, registry)
        out.registry = registry
    check_resolved(out, resolve_variables(dict(variables, out="OUT", bin="BIN"), where))
    return out


def _check_assert_references(kind: str, a: dict, wa: str, processes: list[str], faults: list[str],
                             references: dict, can_interfaces: list[str], specs: list[ProcessSpec]):
    """What an assertion names exists: its fault, process, [reference] entry, CAN interface."""
    if "fault" in a and a["fault"] not in faults:
        raise ScenarioError(f"{wa}.fault: '{a['fault']}' names no fault of the scenario "
                            f"({', '.join(faults) or 'it has no [[fault]]'})")
    if "process" in a and a["process"] not in processes:
        raise ScenarioError(f"{wa}.process: '{a['process']}' is not a process of the scenario ({', '.join(processes)})")
    # A machine floor: a bench_timer process of the scenario (deadline_misses_within_floor's process,
    # sync_periods_lost_at_most's floor), checked here rather than after the run.
    floor_key = {"deadline_misses_within_floor": "process", "sync_periods_lost_at_most": "floor"}.get(kind)
    if floor_key and floor_key in a:
        exe = next((p.exe for p in specs if p.name == a[floor_key]), None)
        if exe is None:
            raise ScenarioError(f"{wa}.{floor_key}: '{a[floor_key]}' is not a process of the scenario "
                                f"({', '.join(processes)})")
        if Path(exe).name != "bench_timer" and "{" not in exe:
            raise ScenarioError(f"{wa}.{floor_key}: '{a[floor_key]}' runs {exe}, not bench_timer (the machine floor)")
    if kind == "sync_periods_lost_at_most" and "fault" in a and "after_s" in a:
        raise ScenarioError(f"{wa}: after_s and fault exclude each other (the window starts at the fault; until_s "
                            f"may end it)")
    if "reference" in a and a["reference"] not in references:
        raise ScenarioError(f"{wa}.reference: '{a['reference']}' is not an entry of [reference] "
                            f"({', '.join(references) or 'the scenario has none'})")
    if kind == "sync_periods_lost_at_most" and not can_interfaces:
        raise ScenarioError(f"{wa}: sync_periods_lost_at_most reads the bus log: the scenario has no can_interfaces")
    if "interface" in a and a["interface"] not in can_interfaces:
        raise ScenarioError(f"{wa}.interface: '{a['interface']}' is not one of the scenario's can_interfaces "
                            f"({', '.join(can_interfaces) or 'none'})")


def run_duration_s(sc: Scenario, variables: dict) -> float | None:
    """The run's simulated duration: the clock process's --duration-s (None when it has none)."""
    clock = next(p for p in sc.processes if p.role == "clock")
    args = [expand(a, variables, f"{sc.path}: process '{clock.name}' args") for a in clock.args]
    for j, arg in enumerate(args):
        value = args[j + 1] if arg == "--duration-s" and j + 1 < len(args) else (
            arg.split("=", 1)[1] if arg.startswith("--duration-s=") else None)
        if value is not None:
            try:
                d = float(value)
            except ValueError:
                raise ScenarioError(f"{sc.path}: process '{clock.name}': --duration-s {value!r} is not a number")
            if not math.isfinite(d) or d <= 0:
                raise ScenarioError(f"{sc.path}: process '{clock.name}': --duration-s must be > 0, got {value}")
            return d
    return None


def check_resolved(sc: Scenario, variables: dict) -> float | None:
    """The checks that need the variables (the file's, --set, {out}, {bin}), before anything starts: every
    exe and argument expands; every {variable} value of an assertion is a number in its range; faults begin
    within the run (at_s below the clock's --duration-s; a plant_sim fault, in simulation time, also ends
    within it; a fault's wall-clock duration_s within timeout_s), assertion times (until_s, after_s) too.
    Returns the run's duration (None: the clock has no --duration-s, the times are not checked)."""
    where = str(sc.path)
    for p in sc.processes:
        expand(p.exe, variables, f"{where}: process '{p.name}' exe")
        for a in p.args:
            expand(a, variables, f"{where}: process '{p.name}' args")
    if sc.dds_profiles:
        expand(sc.dds_profiles, variables, f"{where}: [scenario].dds_profiles")
    duration = run_duration_s(sc, variables)
    for i, a in enumerate(sc.asserts):
        keys = ASSERT_KEYS[a["kind"]]
        for k, v in a.items():
            spec = keys.get(k)
            if spec is None or spec.type != "numvar":
                continue
            wk = f"{where}: assert[{i}].{k}"
            value = v
            if isinstance(v, str):
                text = expand(v, variables, wk)
                try:
                    value = float(text)
                except ValueError:
                    raise ScenarioError(f"{wk}: {v!r} is {text!r}, not a number")
                why = spec.check(value) if spec.check else None
                if why:
                    raise ScenarioError(f"{wk}: {v!r} = {text}: {why}")
            if k in RUN_TIME_KEYS and duration is not None and value > duration + 1e-9:
                raise ScenarioError(f"{wk}: {value:g} s is beyond the run's end ({duration:g} s, the clock's "
                                    f"--duration-s)")
    _check_building_names(sc, variables)
    for i, f in enumerate(sc.faults):
        wf = f"{where}: fault[{i}] ({f.name})"
        if duration is not None and f.at_s >= duration:
            raise ScenarioError(f"{wf}.at_s: {f.at_s:g} s is not within the run (0 <= at_s < {duration:g} s, the "
                                f"clock's --duration-s): it would never be injected")
        if scheduled(f) and duration is not None and f.at_s + f.duration_s > duration + 1e-9:
            raise ScenarioError(f"{wf}.duration_s: the fault would end at {f.at_s + f.duration_s:g} s (simulation "
                                f"time), after the run's end ({duration:g} s)")
        if not scheduled(f) and f.duration_s > sc.timeout_s:
            raise ScenarioError(f"{wf}.duration_s: {f.duration_s:g} wall s is longer than the run may take "
                                f"([scenario] timeout_s = {sc.timeout_s:g})")
    return duration


def _building(path_text: str) -> dict | None:
    """The building file at path_text as TOML, or None where it cannot be read (its process says why itself)."""
    try:
        with open(path_text, "rb") as f:
            doc = tomllib.load(f)
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _names(doc: dict | None, table: str) -> list[str] | None:
    """The names of the building's [[actuator]] or [[sensor]] entries (None: the file does not list them)."""
    rows = doc.get(table) if doc else None
    if not isinstance(rows, list) or not all(isinstance(r, dict) and isinstance(r.get("name"), str) for r in rows):
        return None
    return [r["name"] for r in rows]


def _process_building(sc: Scenario, program: str, variables: dict) -> tuple[str, dict | None]:
    """(path, building) of the first process running `program`, from its --building (or --config) argument."""
    for p in sc.processes:
        if Path(expand(p.exe, variables)).name != program:
            continue
        args = [expand(a, variables) for a in p.args]
        for j, a in enumerate(args[:-1]):
            if a in ("--building", "--config"):
                return args[j + 1], _building(args[j + 1])
    return "", None


def _check_building_names(sc: Scenario, variables: dict):
    """A cylinder a fault names is an actuator of cylinder_sim's building, a sensor one of plant_sim's (where the
    building lists its sensors; without a list plant_sim makes its default set); device_state_within's actuator
    one of the building the report reads (the variable 'building')."""
    where = str(sc.path)
    cyl_path, cyl = _process_building(sc, "cylinder_sim", variables)
    plant_path, plant = _process_building(sc, "plant_sim", variables)
    cylinders, sensors = _names(cyl, "actuator"), _names(plant, "sensor")
    for i, f in enumerate(sc.faults):
        wf = f"{where}: fault[{i}] ({f.name}).target"
        if f.kind in PROCESS_FAULTS or f.kind in LAUNCHER_FAULTS:
            continue
        t = f.target
        if cylinders is not None and not t.startswith("plant_sim") and t != "cylinder_sim" and ":" not in t:
            name = t.split("/", 1)[1] if t.startswith("cylinder_sim/") else t
            if "/" not in name and sc.registry is not None and _is_cylinder_kind(f, sc) and name not in cylinders:
                raise ScenarioError(f"{wf}: '{name}' is not a cylinder of {cyl_path} ({', '.join(cylinders[:6])}"
                                    f"{', ...' if len(cylinders) > 6 else ''}){_suggest(name, cylinders)}")
        if sensors is not None and t.startswith("plant_sim:"):
            rest = t[len("plant_sim:"):]
            if rest.startswith("#"):
                ok = rest[1:].isdigit() and int(rest[1:]) < len(sensors)
                if not ok:
                    raise ScenarioError(f"{wf}: '{rest}' is not a sensor index of {plant_path} (#0..#{len(sensors) - 1})")
            elif rest != "*" and rest not in sensors:
                raise ScenarioError(f"{wf}: '{rest}' is not a sensor of {plant_path}{_suggest(rest, sensors)}")
    if "building" in variables:
        actuators = _names(_building(variables["building"]), "actuator")
        for i, a in enumerate(sc.asserts):
            which = a.get("actuator", "all") if a["kind"] == "device_state_within" else "all"
            if actuators is None or which == "all":
                continue
            if isinstance(which, int) and not 0 <= which < len(actuators):
                raise ScenarioError(f"{where}: assert[{i}].actuator: {which} is not an actuator index of "
                                    f"{variables['building']} (0..{len(actuators) - 1})")
            if isinstance(which, str) and which not in actuators:
                raise ScenarioError(f"{where}: assert[{i}].actuator: '{which}' is neither \"all\" nor an actuator of "
                                    f"{variables['building']}{_suggest(which, actuators)}")


def _is_cylinder_kind(f: FaultSpec, sc: Scenario) -> bool:
    fk = sc.registry.fault_kind(f.kind)
    return fk is not None and fk.target in ("cylinder", "fault_target")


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
        for key, what in (("rt_priority", "a guest host"), ("softirq_rt_priority", "the guest's ksoftirqd"),
                          ("agent_rt_priority", "the guest's agent and the jobs it starts")):
            p = spec.get(key, 0)
            if not isinstance(p, int) or isinstance(p, bool) or not 0 <= p <= 99:
                raise ScenarioError(f"{where}: [host.{h}].{key}: expected an integer in 0..99 (SCHED_FIFO of {what}; "
                                    f"0: normal scheduling), got {p!r}")
        rt_runtime = spec.get("rt_runtime_us")
        if rt_runtime is not None and (not isinstance(rt_runtime, int) or isinstance(rt_runtime, bool)
                                       or not (rt_runtime == -1 or 0 <= rt_runtime <= 1_000_000)):
            raise ScenarioError(f"{where}: [host.{h}].rt_runtime_us: expected -1 (no real-time throttling in the "
                                f"guest) or microseconds 0..1000000 per 1 s period, got {rt_runtime!r}")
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


def resolve_variables(variables: dict, where: str = "") -> dict:
    """Variables may refer to each other ({root}/deploy/...): expand until nothing changes."""
    out = {k: str(v) for k, v in variables.items()}
    for _ in range(8):
        changed = False
        for k, v in out.items():
            new = expand(v, out, f"{where + ': ' if where else ''}[variables].{k}")
            changed |= new != v
            out[k] = new
        if not changed:
            break
    else:
        raise ScenarioError(f"{where + ': ' if where else ''}[variables]: references do not resolve (a cycle?)")
    for k, v in out.items():  # a value that still names a variable refers to itself (a = "{b}", b = "{a}")
        try:
            fields = [f for _, f, _, _ in string.Formatter().parse(v) if f]
        except ValueError:
            fields = []
        if fields:
            raise ScenarioError(f"{where + ': ' if where else ''}[variables].{k}: references do not resolve (a cycle "
                                f"through {', '.join(fields)})")
    return out


def expand(text: str, variables: dict, where: str = "") -> str:
    """text with its {variables} replaced; ScenarioError (prefixed with `where`: file and key) otherwise."""
    w = f"{where}: " if where else ""
    try:
        return text.format(**variables)
    except KeyError as e:
        raise ScenarioError(f"{w}'{text}': unknown variable {e} (define it in [variables]; known: "
                            f"{', '.join(sorted(variables))})")
    except (ValueError, IndexError, AttributeError) as e:  # a lone brace, {0}, {a.b}
        raise ScenarioError(f"{w}'{text}': not a text with {{variables}} ({e}; a literal brace is {{{{ or }}}})")


def apply_overrides(sc: Scenario, overrides: list[str]):
    """hil-launch --set VAR=VALUE: each replaces a [variables] entry of the scenario (a name it does not define
    is refused: a misspelt --set would otherwise change nothing). check_resolved checks the result."""
    for s in overrides:
        if "=" not in s:
            raise ScenarioError(f"--set '{s}': expected VAR=VALUE")
        k, v = s.split("=", 1)
        if k not in sc.variables:
            raise ScenarioError(f"--set '{s}': {sc.path} has no variable '{k}'{_suggest(k, sc.variables)}; its "
                                f"variables: {', '.join(sorted(sc.variables))}")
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
    sources = sorted({h.source for h in registry.health_codes})
    for i, a in enumerate(sc.asserts):
        if "source" in a and a["source"] not in sources:
            raise ScenarioError(f"{where}: assert[{i}].source: '{a['source']}' raises no health code of the registry "
                                f"(sources: {', '.join(sources)}){_suggest(a['source'], sources)}")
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
        if len(f.parameters) > len(fk.params):
            raise ScenarioError(f"{wf}.parameters: '{f.kind}' takes at most {len(fk.params)} parameter(s)"
                                f"{' [' + ', '.join(fk.params) + ']' if fk.params else ''}, got {f.parameters}")
        for name, value in zip(fk.params, f.parameters):
            if name == "probability" and not 0 <= value <= 1:
                raise ScenarioError(f"{wf}.parameters: probability must be in [0, 1], got {value:g}")
            if not math.isfinite(value):
                raise ScenarioError(f"{wf}.parameters: {name} must be a finite number, got {value}")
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
