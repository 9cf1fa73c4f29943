"""The scenario report: energy table, plots, fault timeline, assertions (Markdown and HTML).

Input: the record written by hil-recorder (HDF5, one group per topic: plant_truth, plant_sensors,
estimator_state, mpc_command, actuators_state, mpc_diagnostics, system_health, system_fault, model_info)
and the launcher's run summary (run.json: logs, exit codes, events; the bench_timer summaries and plant_sim's final
summary are read from the logs); of a real-time CAN run also OUT/rpdo.csv (actuator_gw: when each command's first
RPDO batch went onto the bus; see end_to_end_latency). Output: DIR/report.md, DIR/report.html (self-contained:
the Markdown rendered by Python-Markdown, the plots inlined as SVG), DIR/plots/*.png|svg, DIR/assertions.json;
every path in them relative to DIR. write_report() returns (all assertions passed, path of report.md). The health codes it
interprets (the bus load, the acknowledgements of an injected fault) come from the registry the scenario was
checked against (sc.registry, registry.py) by name.
"""
from __future__ import annotations

import html
import json
import math
import os
import re
from pathlib import Path

import numpy as np

from .faults import fault_acknowledgements


def _load(record: Path | None) -> dict:
    """The record (hil-recorder's HDF5 file, docs/recorder.md) as {group: {column: values}}: numeric columns as
    arrays (a scalar column N x 1, a vector column N x width), text columns as lists of str, text-vector columns
    as N x width arrays of str; groups without rows left out. Opened in SWMR read mode, so that the record of a
    recorder that was killed reads too (up to its last flush)."""
    if record is None or not record.exists():
        return {}
    import h5py
    data = {}
    with h5py.File(str(record), "r", swmr=True) as f:
        for key, group in f.items():
            if not isinstance(group, h5py.Group):
                continue
            fields = {}
            for name, ds in group.items():
                v = ds[()]
                if v.dtype.kind == "S":  # fixed-length UTF-8 strings
                    text = np.char.decode(v, "utf-8") if v.size else np.zeros(v.shape, dtype=str)
                    fields[name] = [str(t) for t in text] if v.ndim == 1 else text
                else:
                    v = np.asarray(v, dtype=float)
                    fields[name] = v.reshape(-1, 1) if v.ndim == 1 else v
            if any(len(v) for v in fields.values()):
                data[key] = fields
    return data


def _col(tab: dict, name: str) -> np.ndarray:
    v = tab.get(name)
    if v is None:
        return np.zeros(0)
    return np.asarray(v).reshape(-1) if v.ndim == 2 and min(v.shape) <= 1 else np.asarray(v)


def energy_account(data: dict) -> dict:
    tr = data.get("plant_truth")
    if not tr or _col(tr, "t_s").size == 0:
        return {}
    H = _col(tr, "hamiltonian_J")
    sup = _col(tr, "supplied_J")
    dis = _col(tr, "dissipated_J")
    ext = _col(tr, "external_J")
    initial = float(H[0])
    return {
        "initial_J": initial, "remaining_J": float(H[-1]), "withdrawn_J": float(-sup[-1]),
        "dissipated_J": float(dis[-1]), "external_J": float(ext[-1]) if ext.size else 0.0,
        "balance_residual_J": float(initial + (ext[-1] if ext.size else 0.0) + sup[-1] - dis[-1] - H[-1]),
        "t_end_s": float(_col(tr, "t_s")[-1]), "rows": int(H.size),
    }


# Simulation times are multiples of the control period, and their differences carry rounding (stamps are
# nanoseconds: 150000000e-9 - 100000000e-9 is 0.05000000000000002): a delay equal to its bound passes, by this.
TIME_TOLERANCE_S = 1e-9
HOST_STAMP_MIN_S = 1e6  # a stamp beyond this is the host's CLOCK_REALTIME (actuator_gw, cylinder_sim), not sim time


def health_events(data: dict, wall_offset_s: float = 0.0, epoch_offset_s: float | None = None,
                  source_clock_offsets_s: dict | None = None) -> list[dict]:
    """Every HealthEvent of the record; wall_s on the launcher's clock: for events stamped with the host clock
    their stamp minus the launcher's epoch offset (run.json epoch_offset_s; exact), less the clock offset of
    the event's source where it runs on a host with a clock of its own (source_clock_offsets_s, s, by source:
    guest_clock_offsets; t_s of such an event is then its stamp on this host's clock), for the others the
    recorder's reception time plus the offset between the two clocks (run.json recorder_wall_offset_s)."""
    h = data.get("system_health")
    if not h:
        return []
    t = _col(h, "t_s")
    wall = _col(h, "wall_s")
    sev = _col(h, "severity")
    code = _col(h, "code")
    out = []
    source_offsets = source_clock_offsets_s or {}
    for i in range(t.size):
        w = float(wall[i]) + wall_offset_s
        stamp = float(t[i])
        if t[i] > HOST_STAMP_MIN_S:  # the source's CLOCK_REALTIME: put on this host's
            stamp -= source_offsets.get(h["source"][i], 0.0)
            if epoch_offset_s is not None:
                w = stamp - epoch_offset_s
        out.append({"t_s": stamp, "wall_s": w, "received_wall_s": float(wall[i]) + wall_offset_s,
                    "source": h["source"][i], "severity": int(sev[i]), "code": int(code[i]), "text": h["text"][i]})
    return out


def run_health_events(sc, data: dict, result: dict) -> list[dict]:
    """health_events of a run, every clock put on the launcher's: the recorder's, the host's epoch and the guest
    hosts' clocks (guest_clock_offsets)."""
    return health_events(data, float(result.get("recorder_wall_offset_s", 0.0)), result.get("epoch_offset_s"),
                         guest_clock_offsets(sc, result))


def guest_host_clock_offsets(sc, result: dict) -> dict:
    """By host name, the offset (s) of a guest host's CLOCK_REALTIME from this host's ([host.*] kind = "uml",
    whose clock is its own: docs/rig-guest.md, "The two hosts' clocks"): rig_clock_offset of the actuator_gw
    on that host. A guest host without a gateway, or without both figures, is left out (its stamps are taken
    as this host's)."""
    out = {}
    for h, spec in (getattr(sc, "hosts", None) or {}).items():
        if spec.get("kind") != "uml":
            continue
        gw = next((p.name for p in getattr(sc, "processes", []) if p.host == h and p.exe == "actuator_gw"), None)
        clock = rig_clock_offset(result, gw) if gw else {}
        if "offset_ns" in clock:
            out[h] = 1e-9 * clock["offset_ns"]
    return out


def guest_clock_offsets(sc, result: dict) -> dict:
    """guest_host_clock_offsets by process name (the processes of each guest host)."""
    if sc is None:
        return {}
    by_host = guest_host_clock_offsets(sc, result)
    return {p.name: by_host[p.host] for p in getattr(sc, "processes", []) if p.host in by_host}


def bus_log_clock_offset(sc, result: dict | None, iface: str) -> float:
    """The clock offset (s) of the host whose bus log OUT/can/IFACE.log is (the guest host that owns the
    interface; its can_log stamps frames with that host's clock), 0 for this host's."""
    if sc is None or result is None:
        return 0.0
    by_host = guest_host_clock_offsets(sc, result)
    return next((by_host[h] for h, spec in (getattr(sc, "hosts", None) or {}).items()
                 if h in by_host and iface in (spec.get("can_interfaces") or [])), 0.0)


class SimClock:
    """Simulation time as a function of (launcher) wall time: the newest plant/truth sample the recorder had
    received by then. Gives health events stamped with the host clock (actuator_gw, cylinder_sim) and the
    launcher's own faults a simulation time."""

    def __init__(self, data: dict, wall_offset_s: float = 0.0):
        tr = data.get("plant_truth") or {}
        w = _col(tr, "wall_s") + wall_offset_s if tr else np.zeros(0)
        self.offset = wall_offset_s
        t = _col(tr, "t_s") if tr else np.zeros(0)
        order = np.argsort(w, kind="stable")
        self.wall, self.t = w[order], np.maximum.accumulate(t[order]) if t.size else t

    def at(self, wall_s: float) -> float:
        if self.wall.size == 0:
            return float("nan")
        i = int(np.searchsorted(self.wall, wall_s, side="right")) - 1
        return float(self.t[i]) if i >= 0 else 0.0


def host_stamped(e: dict, sim_end_s: float) -> bool:
    """A health stamp that is not simulation time (actuator_gw, cylinder_sim: the host's CLOCK_REALTIME)."""
    return not (0.0 <= e["t_s"] <= sim_end_s + 1.0)


def after_fault(e: dict, fe: dict, sim_end_s: float) -> bool:
    """Was event e raised after fault fe? Host-stamped events are compared with the fault's host-clock
    injection time (exact); the others by reception time (the recorder's, on the launcher's clock)."""
    if host_stamped(e, sim_end_s) and "epoch_s" in fe:
        return e["t_s"] >= fe["epoch_s"]
    # Simulation-stamped: stamped at or after the fault's simulation time, or received after the fault (a
    # process's stamp may lag the plant's); a fault sent ahead and stamped (plant_sim's) began at sim_s exactly.
    if e["t_s"] >= fe["sim_s"] - TIME_TOLERANCE_S:
        return True
    return not fe.get("scheduled") and e["wall_s"] >= fe["wall_s"] - 0.05


def wall_delay(e: dict, fe: dict, sim_end_s: float) -> float:
    if host_stamped(e, sim_end_s) and "epoch_s" in fe:
        return e["t_s"] - fe["epoch_s"]
    return e["wall_s"] - fe["wall_s"]


def sim_time_of(e: dict, clock: SimClock, sim_end_s: float) -> float:
    """Simulation time of an event: its stamp, or for a host-stamped one (actuator_gw, cylinder_sim) the
    simulation time the recorder had seen when the event was raised (its own stamp on the launcher's clock,
    exact), not when the recorder received it: that added the event's DDS delivery, which in a loaded
    user-mode guest took up to 0.3 s of a lockstep loop running natively (can-error-frames' 810)."""
    return clock.at(e["wall_s"]) if host_stamped(e, sim_end_s) else e["t_s"]


DEVICE_STATES = {"NOT_READY": 0, "ACTIVE": 1, "HOLD": 2, "FAULT_HOLD": 3, "FAULT_DISABLED": 4}
STATE_NAMES = {v: k for k, v in DEVICE_STATES.items()}
STATUS_FLAGS = {"node_lost": 0x40, "no_feedback": 0x80}
NOT_CARRIED = 0x08  # idl/actuator_status.hpp kStatusNotCarried: a cylinder of another gateway's interface group
# Health codes the report interprets, by their names in the registry (registry.py): the acknowledgements of an
# injected fault, not its detection (fault injected, cleared, fault command rejected), and the bus load
# actuator_gw reports once per window ("bus_load <iface> <percent> % (...)").
ACK_CODE_NAMES = ("cylinder_sim.fault_injected", "cylinder_sim.fault_cleared", "cylinder_sim.fault_rejected")
BUS_LOAD_CODE_NAME = "actuator_gw.bus_load"


def check_registry(registry):
    """RegistryError unless the registry holds every health code the report interprets."""
    ack_codes(registry)
    bus_load_code(registry)


def ack_codes(registry) -> set[int]:
    return {registry.health_code(n) for n in ACK_CODE_NAMES}


def bus_load_code(registry) -> int:
    return registry.health_code(BUS_LOAD_CODE_NAME)


def actuator_names(sc) -> list[str]:
    """Actuator names in model order, from the building file of the scenario's variable 'building'."""
    try:
        import tomllib
        with open(sc.resolved_variables["building"], "rb") as f:
            return [a["name"] for a in tomllib.load(f).get("actuator", [])]
    except (KeyError, OSError, ValueError):
        return []


SENSOR_UNITS = {"stroke": "m", "stroke_rate": "m/s", "displacement": "m", "velocity": "m/s", "strain": "1"}


def sensor_names(sc) -> list[tuple[str, str]]:
    """(name, unit) of each sensor in model order (the order of SensorFrame values), from the building file
    (docs/building-format.md: the unit follows the kind)."""
    try:
        import tomllib
        with open(sc.resolved_variables["building"], "rb") as f:
            sensors = tomllib.load(f).get("sensor", [])
        rot = {"rx", "ry", "rz"}
        return [(s["name"], "rad" + SENSOR_UNITS[s["kind"]][1:] if s.get("component") in rot and
                 s.get("kind") in ("displacement", "velocity") else SENSOR_UNITS.get(s.get("kind"), "SI"))
                for s in sensors]
    except (KeyError, OSError, ValueError, TypeError, AttributeError):
        return []


def _text_list(value) -> list[str]:
    """A record's names (a list of str; an array of str/bytes, 1-D or one row per sample) as a list of str."""
    if value is None:
        return []
    if isinstance(value, (list, tuple)):
        return [v.decode() if isinstance(v, bytes) else str(v) for v in value]
    a = np.asarray(value)
    if a.ndim == 2:  # a text-vector column, one row per model/info sample: the last one
        a = a[-1] if a.shape[0] else a.reshape(-1)
    if a.dtype.kind in "SUO":
        return [v.decode() if isinstance(v, bytes) else str(v) for v in a.reshape(-1)]
    return []


def plot_labels(sc, data: dict) -> dict[str, list[str]]:
    """The names the plots put on their axes: {"actuators", "sensors", "sensor_units", "dofs"}, each in model
    order. From the
    record's model_info (the names plant_sim publishes on model/info) where it has them, else the building file
    of the scenario's variable 'building' (actuators, sensors, the sensors' units from their kind); DOF names
    only from the record (model_info/dof_names, which hil-recorder --building writes). A list that is not known
    is empty and the plots fall back to indices."""
    mi = data.get("model_info") or {}
    labels = {"actuators": _text_list(mi.get("actuator_names")), "sensors": _text_list(mi.get("sensor_names")),
              "dofs": _text_list(mi.get("dof_names"))}
    from_building = sensor_names(sc) if sc is not None else []
    if not labels["actuators"] and sc is not None:
        labels["actuators"] = actuator_names(sc)
    if not labels["sensors"]:
        labels["sensors"] = [n for n, _ in from_building]
    units = _text_list(mi.get("sensor_units"))  # the record's, when the recorder had the building file
    if len(units) != len(labels["sensors"]):
        by_name = dict(from_building)
        units = [by_name.get(n, "SI") for n in labels["sensors"]]
    labels["sensor_units"] = units
    return labels


def _label(names: list[str], i: int, fallback: str) -> str:
    return names[i] if 0 <= i < len(names) and names[i] else fallback


def build_version(bin_dir: Path) -> dict:
    """The project version and the commit the run's executables were built from: `plant_sim --version`
    ("plant_sim 0.1.0 (commit f9ab368c632a)", idl/version.hpp). {"version", "commit"}, "unknown" with an
    "error" when the executable does not answer."""
    import subprocess
    exe = Path(bin_dir) / "plant_sim"
    try:
        p = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=10)
        line = p.stdout.strip()
    except (OSError, subprocess.SubprocessError) as e:
        return {"version": "unknown", "commit": "unknown", "error": f"{exe.name} --version: {e}"}
    m = re.fullmatch(r"\S+ (\S+) \(commit (\S+)\)", line)
    if p.returncode != 0 or not m:
        return {"version": "unknown", "commit": "unknown",
                "error": f"{exe.name} --version: exit {p.returncode}, printed {line[:100]!r}"}
    return {"version": m.group(1), "commit": m.group(2)}


def describe_status(st: int) -> str:
    if st == NOT_CARRIED:
        return "not carried"
    d = STATE_NAMES.get(st & 0x07, f"state{st & 0x07}")
    flags = [n for n, m in STATUS_FLAGS.items() if st & m]
    return d + ("+" + "+".join(flags) if flags else "")


def status_changes(before: np.ndarray, after: np.ndarray, names: list[str]) -> str:
    out = []
    for i in np.nonzero(before != after)[0]:
        n = names[i] if i < len(names) else f"#{i}"
        out.append(f"{n} {describe_status(int(before[i]))}->{describe_status(int(after[i]))}")
    return ", ".join(out[:4]) + (f" (+{len(out) - 4} more)" if len(out) > 4 else "")


def _num(value, sc) -> float:
    """An assertion value: a number, or a string with {variables} of the scenario."""
    if isinstance(value, str):
        return float(value.format(**sc.resolved_variables))
    return float(value)


def evaluate(sc, data: dict, result: dict, acct: dict, out: Path | None = None) -> list[dict]:
    """Each [[assert]] of the scenario on the record: [{"kind", "name", "passed", "detail"}]. out: the run's
    directory (OUT/rpdo.csv of end_to_end_latency_below_ms; default: see run_dir)."""
    checks = []
    offset = float(result.get("recorder_wall_offset_s", 0.0))
    events = run_health_events(sc, data, result)
    clock = SimClock(data, offset)
    sim_end = float(result.get("sim_s", 0.0))
    fault_events = {e["fault"]: e for e in result["events"] if "fault" in e}
    for a in sc.asserts:
        kind = a["kind"]
        ok, detail = False, ""
        try:
            if kind == "final_energy_fraction_below":
                frac = acct["remaining_J"] / acct["initial_J"]
                ok = frac < _num(a["value"], sc)
                detail = f"H(T)/H(0) = {frac:.3e} (bound {_num(a['value'], sc)})"
            elif kind == "withdrawn_at_least_J":
                ok = acct["withdrawn_J"] >= _num(a["value"], sc)
                detail = f"withdrawn {acct['withdrawn_J']:.1f} J (bound {_num(a['value'], sc)} J)"
            elif kind == "withdrawn_fraction_of_at_least":
                ref = float(sc.references[a["reference"]])
                frac = acct["withdrawn_J"] / ref
                ok = frac >= _num(a["value"], sc)
                detail = f"withdrawn {acct['withdrawn_J']:.1f} J = {100 * frac:.1f} % of {a['reference']} ({ref:.1f} J); bound {100 * _num(a['value'], sc):.0f} %"
            elif kind == "energy_balance_closes":
                rel = abs(acct["balance_residual_J"]) / acct["initial_J"]
                ok = rel <= a.get("tolerance_rel", 1e-6)
                detail = f"|residual| / H(0) = {rel:.2e} (bound {a.get('tolerance_rel', 1e-6)})"
            elif kind == "energy_decreasing":
                H = _col(data["plant_truth"], "hamiltonian_J")
                ok = H.size > 1 and H[-1] < H[0]
                detail = f"H from {H[0]:.1f} J to {H[-1]:.3g} J"
            elif kind == "forces_within_limits":
                topic = a.get("topic", "mpc/command").replace("/", "_")  # topic name or record struct
                tab = data.get(topic, {})
                f = np.asarray(tab.get("force_N", np.zeros((0, 0))))
                fmax = np.asarray(data["model_info"]["force_max_N"]).reshape(-1) if "model_info" in data else None
                if f.size == 0:
                    detail = f"no samples on {topic}"
                elif fmax is None or fmax.size != f.shape[1]:
                    detail = "no model/info with one force limit per actuator was recorded"
                else:
                    lim = fmax
                    excess = np.nanmax(np.abs(f) - lim[None, :] * (1 + a.get("tolerance", 1e-9)))
                    ok = bool(excess <= 0) and not np.isnan(f).any()
                    detail = f"{f.shape[0]} samples, max |f| - limit = {excess:.3g} N, NaN: {bool(np.isnan(f).any())}"
            elif kind == "record_complete":
                # Every sample from seq 0 to the end (no gap, no duplicate unless `duplicates` allows them: a
                # restarted process may publish again the tick its killed predecessor had published) and the
                # record reaches until_s.
                key = a["topic"].replace("/", "_")
                tab = data.get(key, {})
                seq = _col(tab, "seq")
                t = _col(tab, "t_s")
                until = _num(a.get("until_s", 0.0), sc)
                distinct = np.unique(seq)
                dups = int(seq.size - distinct.size)
                contiguous = seq.size > 0 and np.array_equal(distinct, np.arange(distinct.size)) and (
                    dups == 0 or bool(a.get("duplicates", False)))
                reaches = t.size > 0 and t.max() >= until - TIME_TOLERANCE_S
                ok = bool(contiguous and reaches)
                missing = int(distinct[-1] + 1 - distinct.size) if distinct.size else 0
                detail = (f"{seq.size} samples on {a['topic']}, seq contiguous: {bool(contiguous)} ({missing} missing, "
                          f"{dups} duplicate{'s allowed' if a.get('duplicates') else 's'}), "
                          f"last t = {t.max() if t.size else float('nan'):.3f} s (until {until:.3f} s)")
                loss = result.get("dds_lost", {}).get(a["topic"])
                if loss:  # the recorder's reader says why (hil-recorder's status "lost")
                    detail += (f"; DDS never delivered {loss.get('lost', 0)} (lost: a writer's GAP) and rejected "
                               f"{loss.get('rejected', 0)} (the reader's limits) of them to the recorder")
            elif kind == "health_event_after_fault":
                fe = fault_events.get(a["fault"])
                if fe is None:
                    detail = f"fault {a['fault']} was never injected"
                else:
                    cand = [e for e in events if after_fault(e, fe, sim_end)
                            and (a.get("code") is None or e["code"] == a["code"])
                            and (a.get("source") is None or e["source"] == a["source"])
                            and (a.get("text_contains") is None or a["text_contains"] in e["text"])]
                    if cand:
                        by_sim = a.get("clock", "sim") == "sim"
                        first = min(cand, key=lambda e: sim_time_of(e, clock, sim_end) if by_sim
                                    else wall_delay(e, fe, sim_end))
                        delay_wall = wall_delay(first, fe, sim_end)
                        # Host-clock stamps (actuator_gw, cylinder_sim): the simulation time the plant had
                        # reached when the recorder received the event.
                        delay_sim = sim_time_of(first, clock, sim_end) - fe["sim_s"]
                        bound = _num(a.get("within_s", math.inf), sc)
                        measure = delay_sim if a.get("clock", "sim") == "sim" else delay_wall
                        ok = measure <= bound + TIME_TOLERANCE_S
                        detail = (f"{first['source']} code {first['code']} after {measure * 1e3:.1f} ms "
                                  f"({a.get('clock', 'sim')} time; bound {bound * 1e3:.0f} ms): {first['text'][:80]}")
                    else:
                        detail = (f"no health event (code {a.get('code')}, source {a.get('source')}"
                                  + (f", text containing '{a['text_contains']}'" if a.get("text_contains") else "")
                                  + ") after the fault")
            elif kind == "no_health_event":
                bad = [e for e in events if e["severity"] >= a.get("min_severity", 2)
                       and (a.get("source") is None or e["source"] == a["source"])]
                ok = not bad
                detail = f"{len(bad)} events of severity >= {a.get('min_severity', 2)}" + (
                    f"; first: {bad[0]['source']}: {bad[0]['text'][:80]}" if bad else "")
            elif kind == "health_events_at_most":
                # Like no_health_event (min_severity default 0 here), narrowed by code and text_contains.
                min_sev = int(a.get("min_severity", 0))
                code = a.get("code")
                sel = [e for e in events if e["severity"] >= min_sev
                       and (a.get("source") is None or e["source"] == a["source"])
                       and (code is None or e["code"] == int(code))
                       and (a.get("text_contains") is None or a["text_contains"] in e["text"])]
                bound = int(_num(a.get("at_most", 0), sc))
                ok = len(sel) <= bound
                what = ", ".join(x for x in (f"severity >= {min_sev}",
                                             f"source {a['source']}" if a.get("source") is not None else "",
                                             f"code {code}" if code is not None else "",
                                             f"text containing '{a['text_contains']}'" if a.get("text_contains") else "")
                                 if x)
                detail = f"{len(sel)} events ({what}; bound {bound})" + (
                    f"; first: {sel[0]['source']} #{sel[0]['code']}: {sel[0]['text'][:80]}" if sel else "")
            elif kind == "tpdo_missing_at_most":
                ok, detail = _tpdo_missing(a, sc, data)
            elif kind == "deadline_misses_within_floor":
                ok, detail = _deadline_misses_within_floor(a, sc, data, result)
            elif kind == "memory_growth_at_most":
                ok, detail = _memory_growth_at_most(a, sc, result)
            elif kind == "end_to_end_latency_below_ms":
                ok, detail = _end_to_end_latency_below(a, sc, data, result, run_dir(sc, result, out))
            elif kind == "sync_periods_lost_at_most":
                ok, detail = _sync_periods_lost(a, sc, fault_events, run_dir(sc, result, out), result)
            elif kind == "process_exit":
                codes = result["exit_codes"].get(a["process"], [])
                ok = bool(codes) and codes[-1] == a.get("code", 0)
                detail = f"{a['process']} exit codes {codes}"
            elif kind == "device_state_within":
                ok, detail = _device_state_within(a, sc, data, fault_events, offset)
            elif kind == "bus_load_percent":
                loads = {}
                load_code = bus_load_code(sc.registry)
                for e in events:
                    parts = e["text"].split()
                    if e["code"] == load_code and len(parts) >= 3 and parts[0] == "bus_load":
                        if a.get("interface") in (None, parts[1]):
                            loads.setdefault(parts[1], []).append(float(parts[2]))
                if not loads:
                    detail = f"no bus_load event ({load_code}) for {a.get('interface', 'any interface')}"
                else:
                    peak = max(max(v) for v in loads.values())
                    ok = ("at_least" in a or "at_most" in a) and peak >= _num(a.get("at_least", -1.0), sc) \
                        and peak <= _num(a.get("at_most", math.inf), sc)
                    detail = (f"peak bus load {peak:.2f} % (" + ", ".join(f"{k}: {len(v)} windows, max {max(v):.2f} %"
                                                                       for k, v in loads.items())
                              + f"); bounds at_least {a.get('at_least', '-')}, at_most {a.get('at_most', '-')}")
            elif kind == "estimation_error_below_m":
                err = estimation_error(data, float(a.get("after_s", 0.0)))
                ok = err is not None and err < _num(a["value"], sc)
                detail = (f"RMS displacement error after {float(a.get('after_s', 0.0)):.2f} s: {err:.3e} m "
                          f"(bound {_num(a['value'], sc)} m)") if err is not None else "no estimate"
        except (KeyError, IndexError, ZeroDivisionError) as e:
            ok, detail = False, f"cannot evaluate: missing {e}"
        # goal = true: a target the loop does not meet yet (an open issue's); evaluated and reported ("goal met" /
        # "goal not met"), but it does not fail the run.
        checks.append({"kind": kind, "name": a.get("name", kind), "passed": bool(ok), "detail": detail,
                       "goal": bool(a.get("goal", False))})
    return checks


ACTUATOR_COLUMNS = ("status", "force_N", "stroke_m")  # actuators/state's per-cylinder columns in the record


def merged_actuator_state(data: dict) -> dict:
    """The record's actuators/state as its consumers see it (docs/actuator_gw.md, "Several gateways"): the
    partial rows of several gateways (actuator_gw --interface: every cylinder of another gateway with status
    exactly NOT_CARRIED) merged per stamp into one row of the whole building, as plant_sim's merger does
    (idl/actuator_state_merge.hpp): each carried entry fills its cylinder, the first value stays (a cylinder
    carried again is a duplicate or a conflict), and a cylinder no part of the stamp carried stays NOT_CARRIED
    (a stopped gateway's). A merged row's seq and wall_s are its parts' highest (wall_s: when its last part
    arrived), its other columns its first part's; rows in the order of their first parts. A row that carries
    every cylinder (a gateway of the whole building) stays a row of its own: a single gateway's record comes
    back as it is."""
    tab = data.get("actuators_state") or {}
    st = np.asarray(tab.get("status", np.zeros((0, 0))), dtype=float)
    if st.ndim != 2 or st.size == 0:
        return tab
    carried = np.nan_to_num(st, nan=0).astype(int) != NOT_CARRIED
    if carried.all():
        return tab
    t = _col(tab, "t_s")
    cyl = {k: np.array(tab[k], dtype=float) for k in ACTUATOR_COLUMNS if np.shape(tab.get(k)) == st.shape}
    first, filled, merged = [], [], {k: [] for k in cyl}
    parts: dict[float, int] = {}  # stamp -> its merged row
    groups: list[list[int]] = []
    for i in range(st.shape[0]):
        j = None if carried[i].all() else parts.get(round(float(t[i]), 9))
        if j is None:
            if not carried[i].all():
                parts[round(float(t[i]), 9)] = len(first)
            first.append(i)
            groups.append([i])
            filled.append(carried[i].copy())
            for k, v in cyl.items():
                merged[k].append(v[i].copy())
            continue
        new = carried[i] & ~filled[j]
        for k, v in cyl.items():
            merged[k][j][new] = v[i][new]
        filled[j] |= new
        groups[j].append(i)
    out = {}
    for k, v in tab.items():
        if k in cyl:
            out[k] = np.asarray(merged[k])
            continue
        col = np.asarray(v)[first]
        if k in ("seq", "wall_s"):
            highest = _col(tab, k)
            col = np.asarray([max(highest[i] for i in g) for g in groups], dtype=float).reshape(col.shape)
        out[k] = col
    return out


def _tpdo_missing(a: dict, sc, data: dict) -> tuple[bool, str]:
    """actuators/state status entries (sample, cylinder) with after_s <= t_s <= until_s (default: no end)
    flagged no_feedback (no TPDO answered that SYNC): their fraction at most `fraction` and/or their count at
    most `count`. until_s = the run's duration counts the loop only: a real-time gateway goes on sending SYNCs
    (HOLD) after the plant has ended, while the run's processes stop around it."""
    if "fraction" not in a and "count" not in a:
        return False, "give 'fraction' or 'count' (the bound on cylinder-periods without TPDO)"
    tab = merged_actuator_state(data)  # several gateways: one row per stamp; not carried counts nowhere
    t, st = _col(tab, "t_s"), np.asarray(tab.get("status", np.zeros((0, 0))), dtype=float)
    if st.ndim != 2 or st.size == 0:
        return False, "no actuators/state samples"
    after = _num(a.get("after_s", 0.0), sc)
    until = _num(a["until_s"], sc) if "until_s" in a else math.inf
    keep = (t >= after - TIME_TOLERANCE_S) & (t <= until + TIME_TOLERANCE_S)
    window = f"t >= {after:g} s" if math.isinf(until) else f"{after:g} s <= t <= {until:g} s"
    st = np.nan_to_num(st[keep], nan=0).astype(int)
    if st.size == 0:
        return False, f"no actuators/state samples with {window}"
    flagged = (st & STATUS_FLAGS["no_feedback"]) != 0
    n, m = int(flagged.sum()), max(int((st != NOT_CARRIED).sum()), 1)
    frac = n / m
    per_cyl = flagged.sum(axis=0)
    worst = int(np.argmax(per_cyl))
    names = actuator_names(sc)
    wname = (names[worst] if worst < len(names) else f"#{worst}") if n else "none"
    ok = True
    bounds = []
    if "fraction" in a:
        fb = _num(a["fraction"], sc)
        ok &= frac <= fb
        bounds.append(f"fraction {100 * fb:.2f} %")
    if "count" in a:
        cb = _num(a["count"], sc)
        ok &= n <= cb
        bounds.append(f"count {cb:g}")
    return bool(ok), (f"{n} of {m} cylinder-periods without TPDO ({100 * frac:.2f} %), worst cylinder {wname} "
                      f"{int(per_cyl[worst])} ({window}, {st.shape[0]} samples; bound {', '.join(bounds)})")


def memory_growth_mib_per_min(series) -> float:
    """A process's VmRSS growth over the second half of its samples ([[wall s, kB], ...]): the least-squares
    slope in MiB/min, where a leak shows after the start-up's allocations; NaN with fewer than 3 samples there."""
    a = np.asarray(series, dtype=float)
    if a.ndim != 2 or a.shape[0] < 3:
        return float("nan")
    half = a[a[:, 0] >= a[0, 0] + 0.5 * (a[-1, 0] - a[0, 0])]
    if half.shape[0] < 3 or np.ptp(half[:, 0]) <= 0:
        return float("nan")
    return float(np.polyfit(half[:, 0] / 60.0, half[:, 1] / 1024.0, 1)[0])


def _memory_growth_at_most(a: dict, sc, result: dict) -> tuple[bool, str]:
    """Every sampled process (or the one named) grew by at most mib_per_min over the second half of the run.
    Processes in a guest host are not sampled (their VmRSS is the guest's); a named process without samples
    fails."""
    bound = _num(a["mib_per_min"], sc)
    mem = result.get("memory_kB", {})
    names = [a["process"]] if a.get("process") else sorted(mem)
    rows, ok = [], bool(names)
    for name in names:
        slope = memory_growth_mib_per_min(mem.get(name, []))
        good = not math.isnan(slope) and slope <= bound
        ok &= good
        rows.append(f"{name} {'no samples' if math.isnan(slope) else f'{slope:+.3f}'}")
    return ok, f"growth over the second half, MiB/min (bound {bound:g}): " + (", ".join(rows) or "no process sampled")


# bench_timer lists its first 32 wake-ups later than 5 ms (late_events; LoopTiming::kMaxEvents of
# idl/loop_timing.hpp); a full list may have lost some.
FLOOR_LATE_EVENTS_KEPT = 32


def _floor_summary(result: dict | None, name: str) -> tuple[dict | None, str]:
    """The bench_timer summary of the run's process `name` (machine_floor), or None and what is missing."""
    floor = machine_floor(result or {}).get(name)
    if floor is not None and "over_deadline" in floor:
        return floor, ""
    log = ((result or {}).get("logs") or {}).get(name)
    return None, (f"no bench_timer summary of process '{name}' "
                  + (f"in its log {log}" if log else "(no such process in the run)"))


def _deadline_misses_within_floor(a: dict, sc, data: dict, result: dict) -> tuple[bool, str]:
    """Plant ticks later than one control period (as the Timing table counts them) at most the machine floor's
    over_deadline (the bench_timer process `process` of the same run) + per_10000_ticks per 10 000 ticks,
    rounded up."""
    name = a["process"]
    floor, missing = _floor_summary(result, name)
    if floor is None:
        return False, missing
    misses, ticks, period = plant_deadline_misses(data)
    if not ticks:
        return False, "no plant/truth lateness samples"
    if not period:
        return False, "no model/info control_period_s recorded"
    per = _num(a.get("per_10000_ticks", 1), sc)
    slack = math.ceil(per * ticks / 10000 - 1e-12)
    allowed = int(floor["over_deadline"]) + slack
    ok = misses <= allowed
    note = ""
    if abs(float(floor.get("deadline_ms", 1e3 * period)) - 1e3 * period) > 1e-9:
        note = f"; note: the floor's deadline is {floor['deadline_ms']:g} ms, the control period {1e3 * period:g} ms"
    return ok, (f"{misses} of {ticks} plant ticks later than one control period ({1e3 * period:g} ms); allowed "
                f"{allowed} = floor {name} {floor['over_deadline']} of {floor.get('wakeups', '?')} wake-ups later than "
                f"{floor.get('deadline_ms', '?')} ms + {slack} ({per:g} per 10 000 ticks, rounded up){note}")


def _end_to_end_latency_below(a: dict, sc, data: dict, result: dict, out: Path | None) -> tuple[bool, str]:
    """p99 and/or max of the end-to-end latency (end_to_end_latency) below the bounds `p99`, `max` (ms)."""
    if "p99" not in a and "max" not in a:
        return False, "give 'p99' and/or 'max' (ms)"
    lat = end_to_end_latency(out, result)
    e2e = lat["latency_s"]
    if not e2e.size:
        return False, f"no end-to-end latency: {lat['missing']}"
    p99, mx = 1e3 * float(np.percentile(e2e, 99)), 1e3 * float(e2e.max())
    ok = True
    bounds = []
    if "p99" in a:
        ok &= p99 < _num(a["p99"], sc)
        bounds.append(f"p99 < {_num(a['p99'], sc):g} ms")
    if "max" in a:
        ok &= mx < _num(a["max"], sc)
        bounds.append(f"max < {_num(a['max'], sc):g} ms")
    period = control_period_s(data)
    over = f", {int(np.sum(e2e > period))} later than {1e3 * period:g} ms" if period else ""
    return bool(ok), (f"{e2e.size} command samples: median {1e3 * float(np.median(e2e)):.3f} ms, p99 {p99:.3f} ms, "
                      f"max {mx:.3f} ms{over} (bound {', '.join(bounds)}); {clock_offset_text(lat.get('clock', {}))}")


def clock_offset_text(clock: dict) -> str:
    """How the rig's RPDO times were put on this host's clock (rig_clock_offset), for details and tables."""
    if "offset_ns" not in clock:
        return f"rig clock taken as this host's ({clock.get('missing', 'no estimate')})"
    return (f"rig clock {1e-6 * clock['offset_ns']:+.3f} ms from this host's, "
            f"+- {1e-6 * clock['uncertainty_ns']:.3f} ms (subtracted)")


def _device_state_within(a: dict, sc, data: dict, fault_events: dict, offset: float) -> tuple[bool, str]:
    """An actuators/state sample stamped at most within_s (simulation time) after fault `fault` shows actuator
    `actuator` (a name of the building file, an index, or "all") in device `state` (and/or with `flag`
    node_lost / no_feedback set); with `stays = true` it holds from then on to the end: the bound applies to
    the start of its final stretch (a flicker before it, e.g. a TPDO that answered the SYNC before the fault
    but came after the next one, is named in the detail); with `at_end = true` only the last sample counts (the
    last one stamped at or before `until_s` if given; without `flag`, no status flag may be set there)."""
    fe = fault_events.get(a["fault"])
    if fe is None:
        return False, f"fault {a['fault']} was never injected"
    tab = merged_actuator_state(data)  # several gateways: one row per stamp
    t, st = _col(tab, "t_s"), np.asarray(tab.get("status", np.zeros((0, 0))), dtype=float)
    if st.size == 0:
        return False, "no actuators/state samples"
    st = np.nan_to_num(st, nan=0).astype(int)
    names = actuator_names(sc)
    which = a.get("actuator", "all")
    if which == "all":
        cols = list(range(st.shape[1]))
    elif isinstance(which, int):
        cols = [which]
    elif which in names:
        cols = [names.index(which)]
    else:
        return False, f"actuator '{which}' is neither 'all', an index nor a name of the building ({len(names)} actuators)"
    want_state = a.get("state")
    if want_state is not None and want_state not in DEVICE_STATES:
        return False, f"state '{want_state}' is not one of {', '.join(DEVICE_STATES)}"
    flag = a.get("flag")
    if flag is not None and flag not in STATUS_FLAGS:
        return False, f"flag '{flag}' is not one of {', '.join(STATUS_FLAGS)}"

    def holds(row) -> bool:
        v = st[row, cols]
        good = v != NOT_CARRIED  # a cylinder no gateway carried at that stamp holds no state
        if want_state is not None:
            good &= (v & 0x07) == DEVICE_STATES[want_state]
        if flag is not None:
            good &= (v & STATUS_FLAGS[flag]) != 0
        return bool(good.all())

    order = np.argsort(t, kind="stable")
    if a.get("at_end", False):  # the last sample: that state, and no flag set unless one is asked for
        if "until_s" in a:
            until = _num(a["until_s"], sc)
            order = np.array([i for i in order if t[i] <= until + TIME_TOLERANCE_S], dtype=int)
            if order.size == 0:
                return False, f"no actuators/state sample at or before t = {until:g} s"
        last = order[-1]
        v = st[last, cols]
        good = np.ones(len(cols), dtype=bool) if want_state is None else (v & 0x07) == DEVICE_STATES[want_state]
        good &= (v & STATUS_FLAGS[flag]) != 0 if flag is not None else (v & 0xC0) == 0
        good &= v != NOT_CARRIED
        bad = [describe_status(int(x)) for x in v[~good]]
        return bool(good.all()), (f"{which} at the end (t = {t[last]:.3f} s): "
                                  + ("all " + describe_status(int(v[0])) if good.all() else
                                     f"{len(bad)} not {want_state or ''}{'+' + flag if flag else ''}, e.g. {bad[0]}"))
    after = [i for i in order if t[i] >= fe["sim_s"] - TIME_TOLERANCE_S]
    first = next((i for i in after if holds(i)), None)
    bound = _num(a.get("within_s", math.inf), sc)
    label = f"{which} {want_state or ''}{'+' + flag if flag else ''}".strip()
    if first is None:
        last = describe_status(int(st[order[-1], cols[0]]))
        return False, f"{label}: never after the fault (sim {fe['sim_s']:.3f} s); last: {last}"
    delay = t[first] - fe["sim_s"]
    ok = delay <= bound + TIME_TOLERANCE_S
    detail = f"{label} at t = {t[first]:.3f} s, {delay * 1e3:.0f} ms after the fault (bound {bound * 1e3:.0f} ms)"
    if a.get("stays", False):
        final = None  # the start of the final stretch in which every sample holds
        for i in reversed(after):
            if not holds(i):
                break
            final = i
        left = next((i for i in after if t[i] >= t[first] and not holds(i)), None)
        if final is None:  # it does not hold at the end
            ok = False
            detail += f"; left it at t = {t[left]:.3f} s ({describe_status(int(st[left, cols[0]]))})"
        elif left is not None:  # left it and came back for good
            final_delay = t[final] - fe["sim_s"]
            ok = final_delay <= bound + TIME_TOLERANCE_S
            detail += (f"; left it at t = {t[left]:.3f} s ({describe_status(int(st[left, cols[0]]))}) and held it "
                       f"from t = {t[final]:.3f} s to the end, {final_delay * 1e3:.0f} ms after the fault")
        else:
            detail += f"; kept to the end (t = {t[order[-1]]:.3f} s)"
    return ok, detail


def fault_reactions(sc, data: dict, result: dict) -> list[str]:
    """Markdown table: per injected fault its detection (first health event of severity >= WARNING that is not
    the injection's acknowledgement) and reactions (first change of any cylinder's status on actuators/state,
    first mpc event), each as wall and simulation delay after the injection."""
    faults = [e for e in result["events"] if "fault" in e]
    if not faults:
        return []
    offset = float(result.get("recorder_wall_offset_s", 0.0))
    events = sorted(run_health_events(sc, data, result), key=lambda e: e["wall_s"])
    clock = SimClock(data, offset)
    sim_end = float(result.get("sim_s", 0.0))
    names = actuator_names(sc)
    acks = ack_codes(sc.registry)
    tab = merged_actuator_state(data)  # several gateways: one row per stamp
    at_t = _col(tab, "t_s") if tab else np.zeros(0)
    st = np.nan_to_num(np.asarray(tab.get("status", np.zeros((0, 0))), dtype=float), nan=0).astype(int) if tab else None

    def delays(wall, sim):
        w = "-" if wall is None else f"{1e3 * wall:.0f} ms"
        return f"{w} / {'-' if math.isnan(sim) else f'{1e3 * sim:.0f} ms'}"

    def wall_of(e):  # only host-stamped events have an exact wall delay
        return wall_delay(e, fe, sim_end) if host_stamped(e, sim_end) and "epoch_s" in fe else None

    md = ["## Fault reactions", "",
          "Delays after the injection, wall / simulation time. Wall delays of actuator_gw and cylinder_sim events come "
          "from their host-clock stamps (exact); the others, and every simulation delay of a host-stamped event "
          "(the simulation time the plant had reached when the recorder received it), from the recorder's "
          "reception times (DDS delivery to the recorder included). Device state: the first "
          "actuators/state sample stamped at or after the fault's simulation time whose status differs from the "
          "sample before.", "",
          "| fault | injected (wall / sim) | detection: first health event | delay | device state: first change "
          "on actuators/state | delay | mpc: first event | delay |", "|---|---|---|---|---|---|---|---|"]
    for fe in faults:
        w0, s0 = fe["wall_s"], fe["sim_s"]
        later = sorted((e for e in events if after_fault(e, fe, sim_end)), key=lambda e: sim_time_of(e, clock, sim_end))
        det = next((e for e in later if e["severity"] >= 1 and e["code"] not in acks), None)
        det_txt, det_d = ("-", "-")
        if det:
            det_txt = f"{det['source']} #{det['code']}: {det['text'][:60]}".replace("|", "/")
            det_d = delays(wall_of(det), sim_time_of(det, clock, sim_end) - s0)
        dev_txt, dev_d = ("-", "-")
        if st is not None and st.size:
            order = np.argsort(at_t, kind="stable")
            before = [i for i in order if at_t[i] < s0 - TIME_TOLERANCE_S]
            ref = st[before[-1]] if before else st[order[0]]
            chg = next((i for i in order if at_t[i] >= s0 - TIME_TOLERANCE_S and not np.array_equal(st[i], ref)), None)
            if chg is not None:
                dev_txt = status_changes(ref, st[chg], names)
                dev_d = delays(None, at_t[chg] - s0)
        mpc = next((e for e in later if e["source"] == "mpc" and e["severity"] >= 1), None)
        mpc_txt, mpc_d = ("-", "-")
        if mpc:
            mpc_txt = f"#{mpc['code']}: {mpc['text'][:60]}".replace("|", "/")
            mpc_d = delays(wall_of(mpc), sim_time_of(mpc, clock, sim_end) - s0)
        md.append(f"| {fe['fault']} ({fe['kind']} {fe['target']}) | {w0:.3f} s / {s0:.3f} s | {det_txt} | {det_d} | "
                  f"{dev_txt} | {dev_d} | {mpc_txt} | {mpc_d} |")
    return md + [""]


def estimation_error_series(data: dict) -> tuple[np.ndarray, np.ndarray]:
    """RMS displacement error of each estimator/state sample against plant/truth at the same stamp."""
    tr, es = data.get("plant_truth"), data.get("estimator_state")
    if not tr or not es or _col(es, "t_s").size == 0:
        return np.zeros(0), np.zeros(0)
    xt, xe = np.asarray(tr["x"]), np.asarray(es["x"])
    if xe.shape[1] != xt.shape[1]:
        return np.zeros(0), np.zeros(0)
    idx = {round(t, 9): i for i, t in enumerate(_col(tr, "t_s"))}
    n = xt.shape[1] // 2
    ts, err = [], []
    for j, t in enumerate(_col(es, "t_s")):
        i = idx.get(round(t, 9))
        if i is not None:
            ts.append(t)
            err.append(np.sqrt(np.mean((xe[j, n:] - xt[i, n:]) ** 2)))
    return np.asarray(ts), np.asarray(err)


def estimation_error(data: dict, after_s: float = 0.0):
    ts, err = estimation_error_series(data)
    keep = ts >= after_s - TIME_TOLERANCE_S
    if not keep.any():
        return None
    return float(np.sqrt(np.mean(err[keep] ** 2)))


def bus_load_series(data: dict, load_code: int) -> dict[str, tuple[list[float], list[float]]]:
    """Per CAN interface, the bus load that actuator_gw reports once per window (health code `load_code`:
    bus_load_code): (recorder wall s, percent)."""
    h = data.get("system_health")
    if not h:
        return {}
    out: dict[str, tuple[list[float], list[float]]] = {}
    code, wall, texts = _col(h, "code"), _col(h, "wall_s"), h.get("text", [])
    sources = h.get("source", [])
    for i in range(min(code.size, wall.size, len(texts), len(sources))):
        if int(code[i]) != load_code or sources[i] != "actuator_gw":
            continue
        parts = texts[i].split()
        if len(parts) < 3 or parts[0] != "bus_load":
            continue
        try:
            pct = float(parts[2])
        except ValueError:
            continue
        w, p = out.setdefault(parts[1], ([], []))
        w.append(float(wall[i]))
        p.append(pct)
    return out


def plots(data: dict, out: Path, result: dict | None = None, registry=None,
          labels: dict[str, list[str]] | None = None) -> list[str]:
    """The report's plots (PNG and SVG in OUT/plots; the paths of the PNGs relative to OUT); registry: the bus
    load's health code (none: no bus load plot); labels: the names of actuators, sensors and DOFs for the axes
    (plot_labels; none or missing: indices)."""
    labels = labels or {}
    act_names, sen_names, dof_names = (labels.get(k) or [] for k in ("actuators", "sensors", "dofs"))
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    pdir = out / "plots"
    pdir.mkdir(exist_ok=True)
    made = []

    def save(fig, name):
        fig.tight_layout()
        for ext in ("png", "svg"):
            fig.savefig(pdir / f"{name}.{ext}", dpi=110)
        plt.close(fig)
        made.append(f"plots/{name}.png")

    tr = data.get("plant_truth")
    if tr and _col(tr, "t_s").size:
        t = _col(tr, "t_s")
        fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
        ax[0].plot(t, -_col(tr, "supplied_J"), label="withdrawn")
        ax[0].plot(t, _col(tr, "dissipated_J"), label="dissipated")
        ax[0].set_xlabel("t [s]"); ax[0].set_ylabel("energy [J]"); ax[0].legend(); ax[0].grid(alpha=.3)
        ax[1].semilogy(t, np.maximum(_col(tr, "hamiltonian_J"), 1e-12))
        ax[1].set_xlabel("t [s]"); ax[1].set_ylabel("H(x(t)) [J]"); ax[1].grid(alpha=.3, which="both")
        save(fig, "energy")
        x = np.asarray(tr["x"])
        n = x.shape[1] // 2
        if n >= 6:
            fig, ax = plt.subplots(figsize=(6, 3.4))
            # The DOF with the largest excursion: for the shipped towers the top storey's sway.
            q = x[:, n:]
            j = int(np.nanargmax(np.nanmax(np.abs(q), axis=0)))
            # DOF names only when they are the plant state's (n of them; a rotation in mrad)
            dof = _label(dof_names if len(dof_names) == n else [], j, f"q[{j}]")
            unit = "mrad" if dof.split()[-1] in ("rx", "ry", "rz") else "mm"
            ax.plot(t, q[:, j] * 1e3, label=f"{dof} (largest excursion)")
            es = data.get("estimator_state")
            if es and _col(es, "t_s").size and np.asarray(es["x"]).shape[1] == x.shape[1]:
                ax.plot(_col(es, "t_s"), np.asarray(es["x"])[:, n + j] * 1e3, "--", label="estimate")
            ax.set_xlabel("t [s]"); ax.set_ylabel(f"displacement of DOF {dof} [{unit}]"); ax.legend(); ax.grid(alpha=.3)
            save(fig, "displacement")
    sen = data.get("plant_sensors")
    if sen and _col(sen, "t_s").size and np.asarray(sen.get("values", np.zeros((0, 0)))).ndim == 2:
        v = np.array(sen["values"], dtype=float)
        valid = np.asarray(sen.get("valid", np.ones_like(v)))
        if valid.shape == v.shape:
            v[valid == 0] = np.nan
        if v.shape[1] and np.any(np.isfinite(v)):
            # The sensor with the largest reading (SI units as the building file gives them).
            j = int(np.nanargmax(np.nanmax(np.abs(np.where(np.isfinite(v), v, 0.0)), axis=0)))
            name = _label(sen_names, j, f"sensor {j}")
            fig, ax = plt.subplots(figsize=(6, 3.4))
            ax.plot(_col(sen, "t_s"), v[:, j], lw=.7, label=f"{name} (largest reading of {v.shape[1]})")
            unit = _label(labels.get("sensor_units") or [], j, "SI")
            ax.set_xlabel("t [s]"); ax.set_ylabel(f"sensor {name} [{unit}]"); ax.legend(loc="upper right")
            ax.grid(alpha=.3)
            save(fig, "sensor")
    lim = np.asarray(data["model_info"]["force_max_N"]).reshape(-1) if "model_info" in data else None

    def force_figure(t, f, ylabel: str, name: str):
        """Forces over time (kN, one line per actuator), the three largest peaks named, the limits dashed."""
        fig, ax = plt.subplots(figsize=(6, 3.4))
        lines = ax.plot(t, f / 1e3, lw=.7)
        if f.ndim == 2 and f.shape[0]:  # the three largest peaks by actuator name
            peak = np.max(np.abs(np.nan_to_num(f)), axis=0)
            top = [int(k) for k in np.argsort(-peak)[:3]]
            ax.legend([lines[k] for k in top], [_label(act_names, k, f"actuator {k}") for k in top],
                      loc="upper right", fontsize="small", title="largest peaks", title_fontsize="small")
        if lim is not None and lim.size:
            ax.axhline(lim.max() / 1e3, color="k", ls="--", lw=1); ax.axhline(-lim.max() / 1e3, color="k", ls="--", lw=1)
        ax.set_xlabel("t [s]"); ax.set_ylabel(ylabel); ax.grid(alpha=.3)
        save(fig, name)

    cmd = data.get("mpc_command")
    if cmd and _col(cmd, "t_s").size:
        force_figure(_col(cmd, "t_s"), np.asarray(cmd["force_N"], dtype=float), "commanded force [kN]", "forces")
    state = merged_actuator_state(data)  # several gateways: one row of the building per stamp
    fs = np.asarray(state.get("force_N", np.zeros((0, 0))), dtype=float)
    if fs.ndim == 2 and fs.size and np.shape(state.get("status")) == fs.shape:
        ts = _col(state, "t_s")
        order = np.argsort(ts, kind="stable")
        carried = np.nan_to_num(np.asarray(state["status"], dtype=float), nan=0).astype(int) != NOT_CARRIED
        fs = np.where(carried, fs, np.nan)[order]  # a cylinder no gateway carried: a gap, not 0 N
        force_figure(ts[order], fs, "force measured by the cylinders [kN]", "cylinder_forces")
    diag = data.get("mpc_diagnostics")
    if diag and _col(diag, "t_s").size:
        fig, ax = plt.subplots(figsize=(6, 3.4))
        ax.plot(_col(diag, "t_s"), _col(diag, "solve_us") / 1e3, ".", ms=3)
        ax.set_xlabel("t [s]"); ax.set_ylabel("MPC solve time [ms]"); ax.grid(alpha=.3)
        save(fig, "solve_times")
    tr = data.get("plant_truth")
    late = _col(tr, "lateness_s") if tr else np.zeros(0)
    if late.size and np.any(late > 0):  # real time only (lateness is 0 in lockstep)
        fig, ax = plt.subplots(figsize=(6, 3.4))
        ax.semilogy(_col(tr, "t_s"), np.maximum(late * 1e3, 1e-3), ".", ms=2, label="plant tick lateness")
        period = _col(data.get("model_info"), "control_period_s") if data.get("model_info") else np.zeros(0)
        if period.size:
            ax.axhline(float(period.reshape(-1)[0]) * 1e3, color="C3", lw=1, label="one control period")
        ax.set_xlabel("t [s]"); ax.set_ylabel("lateness [ms]"); ax.legend(loc="upper right")
        ax.grid(alpha=.3, which="both")
        save(fig, "lateness")
    loads = bus_load_series(data, bus_load_code(registry)) if registry is not None else {}
    if loads:
        fig, ax = plt.subplots(figsize=(6, 3.4))
        for iface, (w, pct) in sorted(loads.items()):
            ax.plot(w, pct, ".-", label=iface)
        ax.set_xlabel("wall time of the recorder [s]"); ax.set_ylabel("bus load [%]"); ax.legend(); ax.grid(alpha=.3)
        save(fig, "bus_load")
    ts, err = estimation_error_series(data)
    if ts.size:
        fig, ax = plt.subplots(figsize=(6, 3.4))
        ax.semilogy(ts, np.maximum(err, 1e-12))
        ax.set_xlabel("t [s]"); ax.set_ylabel("RMS displacement error [m]"); ax.grid(alpha=.3, which="both")
        save(fig, "estimation_error")
    lat = end_to_end_latency(out, result) if result is not None else {"latency_s": np.zeros(0)}
    if lat["latency_s"].size:  # a real-time CAN run: actuator_gw's rpdo.csv and plant_sim's t0_realtime_ns
        fig, ax = plt.subplots(figsize=(6, 3.4))
        ax.plot(lat["stamp_s"], lat["latency_s"] * 1e3, ".", ms=3, label="sensor frame stamp -> RPDO on the bus")
        period = control_period_s(data)
        if period:
            ax.axhline(period * 1e3, color="C3", lw=1, label="one control period")
        ax.set_xlabel("stamp of the command (simulation time) [s]"); ax.set_ylabel("end-to-end latency [ms]")
        ax.legend(loc="upper right"); ax.grid(alpha=.3)
        save(fig, "end_to_end_latency")
    return made


def machine_floor(result: dict) -> dict:
    """The summaries ({"bench":"timer",...}, the last such line of its log) of every bench_timer process of
    the run: the machine's own lateness floor beside the loop (docs/realtime.md, "Soak benchmark")."""
    floors = {}
    for name, log in (result.get("logs") or {}).items():
        try:
            lines = Path(log).read_text(errors="replace").splitlines()
        except OSError:
            continue
        for line in reversed(lines):
            if line.startswith('{"bench":"timer"'):
                try:
                    floors[name] = json.loads(line)
                except json.JSONDecodeError:
                    pass
                break
    return floors


def _loop_events(result: dict) -> tuple[dict, set]:
    """({process: [(t_realtime_s, ms, "late" | "work"), ...]}, the processes among them that are floors): the
    stalls each loop listed in its summary, the first 32 over 5 ms with the wall clock at which they ended
    (actuator_gw's and cylinder_sim's wake_late_events / work_events, bench_timer's late_events: the same rule,
    idl/loop_timing.hpp). From the last line of each log whose JSON object carries them."""
    found, floors = {}, set()
    for name, log in (result.get("logs") or {}).items():
        try:
            lines = Path(log).read_text(errors="replace").splitlines()
        except OSError:
            continue
        for line in reversed(lines):
            if "late_events" not in line:
                continue
            try:
                obj, _ = json.JSONDecoder().raw_decode(line[line.index("{"):])
            except (ValueError, json.JSONDecodeError):
                continue
            if not isinstance(obj, dict):
                continue
            ev = [(float(t), float(ms), "late") for t, ms in obj.get("wake_late_events", obj.get("late_events", []))]
            ev += [(float(t), float(ms), "work") for t, ms in obj.get("work_events", [])]
            found[name] = sorted(ev)
            if obj.get("bench") == "timer":
                floors.add(name)
            break
    return found, floors


def loop_stalls(result: dict, window_s: float = 0.05) -> list[dict]:
    """The loops' stalls over 5 ms grouped into one row where they end within window_s of each other:
    [{"t_realtime_s": first end, "by": {process: ("late" | "work", ms)}, "floors": [names]}], where
    floors names the bench_timers (empty loops: timer_floor on this host, rig_floor above the rig's loops in
    its guest) late in the same window: where one on the loop's own host is, the host stalled, not the loop
    (docs/rig-guest.md, "Stalls in the guest"). Each host's own clock (a guest's is within a few ms of this
    host's)."""
    events, floors = _loop_events(result)
    flat = sorted((t, ms, kind, name) for name, ev in events.items() for t, ms, kind in ev)
    rows = []
    for t, ms, kind, name in flat:
        if not rows or t - rows[-1]["t_realtime_s"] > window_s:
            rows.append({"t_realtime_s": t, "by": {}, "floors": []})
        row = rows[-1]
        if name not in row["by"] or row["by"][name][1] < ms:  # a floor's consecutive late wake-ups: the largest
            row["by"][name] = (kind, ms)
        if name in floors and name not in row["floors"]:
            row["floors"].append(name)
    return rows


def planned_input_periods(result: dict) -> dict:
    """{process: SYNC periods on a planned input} from each actuator_gw's summary (planned_input_periods of its
    finished event, GATEWAY_SUMMARY_MARKER): the periods the next mpc/command was late for and the gateway sent
    the previous one's planned input instead (docs/mpc.md, "Planned inputs")."""
    found = {}
    for name in (result.get("logs") or {}):
        summary = _last_json_object(result, name, GATEWAY_SUMMARY_MARKER)
        if summary and "planned_input_periods" in summary:
            found[name] = int(summary["planned_input_periods"])
    return found


def control_period_s(data: dict) -> float | None:
    """model/info control_period_s of the record (None when no model/info was recorded)."""
    if "model_info" not in data:
        return None
    cp = np.asarray(data["model_info"].get("control_period_s", np.zeros(0))).reshape(-1)
    return float(cp[0]) if cp.size else None


def plant_deadline_misses(data: dict) -> tuple[int, int, float | None]:
    """(plant ticks later than one control period, plant ticks, control period s): plant/truth lateness_s
    against model/info control_period_s (no period recorded: no miss counted)."""
    tr = data.get("plant_truth")
    late = _col(tr, "lateness_s") if tr else np.zeros(0)
    period = control_period_s(data)
    return (int(np.sum(late > period)) if period and late.size else 0), int(late.size), period


PLANT_SUMMARY_MARKER = "plant_sim finished: "


def _last_json_object(result: dict, process: str, marker: str) -> dict | None:
    """The JSON object that follows `marker` on the last line of `process`'s log (result["logs"][process])
    that has one; None when there is no log or no such line."""
    log = (result.get("logs") or {}).get(process)
    if not log:
        return None
    try:
        lines = Path(log).read_text(errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        i = line.find(marker)
        if i < 0:
            continue
        try:
            obj, _ = json.JSONDecoder().raw_decode(line[i + len(marker):].lstrip())
        except json.JSONDecodeError:
            continue
        if isinstance(obj, dict):
            return obj
    return None


def plant_summary(result: dict) -> dict | None:
    """plant_sim's final summary: the JSON object after "plant_sim finished: " on the last such line of its log
    (result["logs"]["plant_sim"]); None when there is no log or no such line."""
    return _last_json_object(result, "plant_sim", PLANT_SUMMARY_MARKER)


GATEWAY_SUMMARY_MARKER = "actuator_gw: [824] "


def rig_clock_offset(result: dict, gateway: str = "actuator_gw") -> dict:
    """The rig host's CLOCK_REALTIME minus this host's, estimated the way NTP does from two one-way minima:
    actuator_gw's command_clock_delta_min_ns d1 (mpc/command: this host's source stamp -> the rig's reception)
    and plant_sim's input_clock_delta_min_ns d2 (actuators/state: the rig's source stamp -> this host's
    reception). d1 = offset + t1 and d2 = -offset + t2 for the shortest transits t1, t2 >= 0, so offset =
    (d1 - d2) / 2 to within (d1 + d2) / 2, half the shortest round trip (exact when t1 = t2).
    Returns {"offset_ns", "uncertainty_ns"} (ints), or {"missing": why} when either figure is absent."""
    gw = _last_json_object(result, gateway, GATEWAY_SUMMARY_MARKER)
    plant = plant_summary(result)
    d1 = gw.get("command_clock_delta_min_ns") if gw else None
    d2 = plant.get("input_clock_delta_min_ns") if plant else None
    if d1 is None or d2 is None:
        return {"missing": f"no command_clock_delta_min_ns in {gateway}'s summary" if d1 is None
                else "no input_clock_delta_min_ns in plant_sim's summary"}
    d1, d2 = int(d1), int(d2)
    return {"offset_ns": (d1 - d2) // 2, "uncertainty_ns": (d1 + d2) // 2}


def run_dir(sc, result: dict, out: Path | None = None) -> Path | None:
    """The run's output directory: out if given, else the scenario's {out} variable, else the parent of the
    logs directory."""
    if out is not None:
        return Path(out)
    v = (getattr(sc, "resolved_variables", None) or {}).get("out") if sc is not None else None
    if v:
        return Path(v)
    logs = list((result.get("logs") or {}).values())
    return Path(logs[0]).parent.parent if logs else None


SYNC_COB_ID = 0x080


def bus_frames(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(stamps in s, COB-IDs) of the standard frames in a bus log in candump's log format
    (`(1700000000.123456) vcan0 080#`; extended and error frames, 8 hex digits, left out)."""
    stamps, ids = [], []
    with open(path, errors="replace") as f:
        for line in f:
            parts = line.split()
            if len(parts) < 3 or not parts[0].startswith("("):
                continue
            cid = parts[2].split("#", 1)[0]
            if len(cid) != 3:  # 8 hex digits: an extended id or an error frame
                continue
            try:
                ids.append(int(cid, 16))
                stamps.append(float(parts[0].strip("()")))
            except ValueError:
                ids = ids[:len(stamps)]
    return np.asarray(stamps, dtype=float), np.asarray(ids, dtype=np.int64)


def bus_sync_stamps(path: Path) -> np.ndarray:
    """The CLOCK_REALTIME stamps (s) of the SYNC frames (COB-ID 0x080, standard id, not an error frame) in a bus
    log in candump's log format."""
    t, ids = bus_frames(path)
    return t[ids == SYNC_COB_ID]


def _first_new_id(t: np.ndarray, ids: np.ndarray, t0: float) -> float | None:
    seen = set(ids[t <= t0].tolist())
    new = np.nonzero((t > t0) & ~np.isin(ids, list(seen)))[0]
    return float(t[new[0]]) if new.size else None


def first_new_id_after(path: Path, t0: float) -> float | None:
    """The stamp of the first frame after t0 whose COB-ID was not on the bus before t0 (a flood's first frame:
    the loop's own ids are all on the bus before it), None when there is none."""
    return _first_new_id(*bus_frames(path), t0)


def sync_periods(stamps: np.ndarray, period_s: float) -> dict:
    """The SYNCs of a periodic gateway against its period: the gateway sends them on a grid of its own clock
    (late ticks are sent late, skipped ones not at all), so each gap between two SYNCs lost round(gap / period)
    - 1 periods. Counted per gap, not as the span's periods less the SYNCs seen: the SYNC phase lock moves the
    grid by a little now and then (actuator_gw/sync_phase_lock.hpp), and over a span those moves add up to half
    a period and more, which the span's count took for a lost SYNC (can-flood-can-realtime: "1 lost" with no gap
    longer than 13.1 ms). Also the gaps' median and maximum and where the largest one ends."""
    res = {"n": int(stamps.size), "lost": 0, "median_gap_s": float("nan"), "max_gap_s": float("nan"),
           "max_gap_at_s": float("nan")}
    if stamps.size < 2:
        return res
    t = np.sort(stamps)
    gaps = np.diff(t)
    lost = int(np.sum(np.maximum(0, np.rint(gaps / period_s).astype(np.int64) - 1)))
    i = int(np.argmax(gaps))
    res.update(lost=lost, median_gap_s=float(np.median(gaps)), max_gap_s=float(gaps[i]), max_gap_at_s=float(t[i + 1]))
    return res


def _sync_periods_lost(a: dict, sc, fault_events: dict, out: Path | None,
                       result: dict | None = None) -> tuple[bool, str]:
    """sync_periods_lost_at_most: SYNC periods lost on the bus (the run's bus log, OUT/can/IFACE.log) from the
    last SYNC before the fault's request (its wall time, epoch_s) to the end of the log, or over the whole log
    without `fault`: at most at_most (default 0). start = "first_new_id": from the last SYNC before the first
    frame after the request whose id was not on the bus before it (a flood's first frame), leaving out what
    acting on the request cost (in a guest host the agent starts the flood's generator there, and a process
    start stalls the guest's one CPU for tens of ms). beyond_background = true: the periods the window loses
    beyond the rate the log lost before the fault's request (lost / grid periods there, rounded up over the
    window's periods): what the fault cost, not the machine (another process at a higher priority, a loaded
    host), as deadline_misses_within_floor does for the plant. floor = PROCESS: a bench_timer of the same run on
    the rig's host (at a priority above the rig's loops, at the control rate) whose wake-ups in the window later
    than half a period (its late_events, on the rig's clock as the bus log) are added to the bound: a period in
    which even that timer could not run on time is the machine's, not the gateway's (a stall of S costs the
    timer round(S / period) such wake-ups and the bus as many SYNCs, by the gaps' rule of sync_periods). A
    summary without late_events, or with the full 32, falls back to its wake-ups later than its deadline (which
    must then be one period) over the whole run. after_s / until_s (simulation time; without `fault`): only the
    SYNCs from the last one before after_s to the first one after until_s, the run's window without its start-up
    and its shut-down (plant_sim's t0_realtime_ns put on the bus log's clock); with `fault`, until_s alone ends
    the fault's window there (the processes' stop after the plant's end stalls the guest: not the fault's). The
    request's time (this host's clock) is put on the bus log's
    (bus_log_clock_offset: a guest host's can_log stamps with the guest's clock)."""
    ifaces = list(getattr(sc, "can_interfaces", None) or [])
    iface = a.get("interface") or (ifaces[0] if ifaces else None)
    if iface is None or out is None:
        return False, "no CAN interface or no run directory for the bus log"
    path = Path(out) / "can" / f"{iface}.log"
    if not path.exists():
        return False, f"no bus log {path} (HIL_BUS_LOG=0?)"
    period = _num(a["period_s"], sc)
    bound = int(_num(a.get("at_most", 0), sc))
    frames_t, frames_id = bus_frames(path)  # read once: a soak's log is tens of MB
    log_offset = bus_log_clock_offset(sc, result, iface)
    t = all_t = frames_t[frames_id == SYNC_COB_ID]
    whole = sync_periods(t, period)
    where, t0 = "the whole log", None
    if a.get("fault"):
        fe = fault_events.get(a["fault"])
        if fe is None or "epoch_s" not in fe:
            return False, f"fault {a['fault']} was never injected (or has no wall-clock time)"
        t0 = float(fe["epoch_s"]) + log_offset
        where = f"from the last SYNC before fault {a['fault']} to the end"
        if a.get("start", "request") == "first_new_id":
            first = _first_new_id(frames_t, frames_id, t0)
            if first is None:
                return False, f"no frame with a new id on the bus after fault {a['fault']}'s request"
            where = (f"from the last SYNC before fault {a['fault']}'s first frame on the bus "
                     f"(+{first - t0:.3f} s after the request) to the end")
            t0 = first
        before = np.nonzero(t <= t0)[0]
        t = t[before[-1]:] if before.size else t
    if a.get("after_s") is not None or a.get("until_s") is not None:
        # The run's window in simulation time (after_s only without a fault: the fault's window starts at it;
        # until_s ends either, the shut-down after the run being neither the run's nor the fault's).
        t0_ns = int((plant_summary(result or {}) or {}).get("t0_realtime_ns") or 0)
        if t0_ns <= 0:
            return False, "after_s / until_s need plant_sim's t0_realtime_ns (a real-time run's summary)"
        sim0 = t0_ns * 1e-9 + log_offset  # simulation time 0 on the bus log's clock
        lo = None if a.get("fault") else _num(a.get("after_s", 0), sc)
        hi = _num(a["until_s"], sc) if a.get("until_s") is not None else None
        if lo is not None:
            first = np.nonzero(t <= sim0 + lo)[0]
            t = t[first[-1]:] if first.size else t
            where = f"from t = {lo:g} s to the end"
        if hi is not None:
            last = np.nonzero(t >= sim0 + hi)[0]
            t = t[:last[0] + 1] if last.size else t
            where = where.replace("to the end", f"to t = {hi:g} s" if lo is None else f"to {hi:g} s")
    w = sync_periods(t, period)
    if w["n"] < 2:
        return False, f"{w['n']} SYNC frames in {path.name} ({where})"
    at = f" at +{w['max_gap_at_s'] - t0:.3f} s" if t0 is not None else ""
    background = ""
    if a.get("beyond_background") and a.get("fault"):
        b = sync_periods(all_t[all_t <= float(fault_events[a["fault"]]["epoch_s"]) + log_offset], period)
        grid = b["n"] + b["lost"]
        if grid < 100:
            return False, f"only {b['n']} SYNCs before fault {a['fault']}'s request: no background rate"
        allowed = math.ceil(b["lost"] / grid * (w["n"] + w["lost"]) - 1e-9)
        bound += allowed
        background = f" = at_most + {allowed} (the background: {b['lost']} lost of {grid} before the request)"
    if a.get("floor"):
        name = a["floor"]
        floor, missing = _floor_summary(result, name)
        if floor is None:
            return False, f"floor: {missing}"
        events, half = floor.get("late_events"), 0.5 * period
        if events is not None and len(events) < FLOOR_LATE_EVENTS_KEPT and half >= 5e-3 - 1e-12:
            # The window's own stalls, by the gaps' rule: a wake-up later than half a period is a SYNC gap that
            # rounds to one more period (a stall of S costs the timer round(S / period) such wake-ups).
            n = sum(1 for te, ms in events if t[0] <= float(te) <= t[-1] + period and 1e-3 * float(ms) > half)
            bound += n
            background += (f" = at_most + floor {name} {n} wake-ups in the window later than half a period "
                           f"({1e3 * half:g} ms)")
        else:
            if abs(float(floor.get("deadline_ms", 1e3 * period)) - 1e3 * period) > 1e-9:
                return False, (f"floor {name}: its deadline is {floor['deadline_ms']:g} ms, the SYNC period "
                               f"{1e3 * period:g} ms")
            bound += int(floor["over_deadline"])
            background += (f" = at_most + floor {name} {floor['over_deadline']} of {floor.get('wakeups', '?')} "
                           f"wake-ups later than {floor['deadline_ms']:g} ms")
    ok = w["lost"] <= bound
    return ok, (f"{w['lost']} SYNC periods lost {where} ({w['n']} SYNCs; gap median {1e3 * w['median_gap_s']:.2f} ms, "
                f"max {1e3 * w['max_gap_s']:.1f} ms{at}; bound {bound}{background}); whole log: {whole['lost']} lost "
                f"of {whole['n'] + whole['lost']}, max gap {1e3 * whole['max_gap_s']:.1f} ms")


def end_to_end_latency(out: Path | None, result: dict) -> dict:
    """End-to-end latency of each command sample, sensor frame stamp -> RPDO on the bus, on the wall clock:
    sent_realtime_ns (OUT/rpdo.csv, written by actuator_gw: the CLOCK_REALTIME just after the first RPDO batch
    carrying the command went onto the bus) - (t0_realtime_ns + stamp_ns), where t0_realtime_ns (plant_sim's
    final summary) is the CLOCK_REALTIME of simulation time 0 in real-time mode and stamp_ns the command's
    stamp (simulation ns of the sensor frame / plant state it was computed from).
    The command of frame 0 (stamp 0) is left out: with plant_sim's start handshake (docs/plant_sim.md,
    "Real-time start") frame 0 goes out before the clock starts, and the clock starts on that command's answer,
    so its "latency" is the start-up's, not the loop's.
    Returns {"stamp_s", "latency_s" (arrays, in rpdo.csv order), "unsent" (rows with sent_realtime_ns <= 0,
    left out: a command superseded before its SYNC slot), "start" (rows of stamp 0, left out), "missing" (""
    when the data is there, else what is missing), "csv" (its path)}, and where rpdo.csv has the command's way
    (source_realtime_ns, reception_realtime_ns: actuator_gw since session 15) "parts": {"compute_s" (frame ->
    the mpc wrote the command, this host), "transit_s" (written -> the rig's DDS receive thread got it),
    "rig_s" (got -> RPDO on the bus: the wait for the SYNC slot)}, arrays beside latency_s that add up to it.
    Integer ns throughout: CLOCK_REALTIME ns do not fit a double's 53 bits."""
    res = {"stamp_s": np.zeros(0), "latency_s": np.zeros(0), "unsent": 0, "start": 0, "missing": "", "csv": None}
    if out is None:
        res["missing"] = "no run directory (for rpdo.csv)"
        return res
    path = Path(out) / "rpdo.csv"
    res["csv"] = str(path)
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        res["missing"] = f"no {path} (actuator_gw's RPDO send times)"
        return res
    rows = [ln.strip() for ln in lines if ln.strip()]
    if not rows:
        res["missing"] = f"{path} is empty"
        return res
    header = [h.strip() for h in rows[0].split(",")]
    try:
        i_stamp, i_sent = header.index("stamp_ns"), header.index("sent_realtime_ns")
    except ValueError:
        res["missing"] = f"{path}: header {rows[0]!r} has no stamp_ns and sent_realtime_ns"
        return res
    way = [header.index(h) for h in ("source_realtime_ns", "reception_realtime_ns") if h in header]
    stamps, sent, ways = [], [], []
    for ln in rows[1:]:
        cells = ln.split(",")
        try:
            st, se = int(cells[i_stamp]), int(cells[i_sent])
            w = [int(cells[i]) for i in way]
        except (IndexError, ValueError):
            continue
        if se <= 0:
            res["unsent"] += 1
            continue
        if st == 0:
            res["start"] += 1
            continue
        stamps.append(st)
        sent.append(se)
        ways.append(w)
    if not stamps:
        res["missing"] = f"{path} has no command sample with a send time"
        return res
    summary = plant_summary(result)
    if summary is None:
        res["missing"] = "no 'plant_sim finished: {...}' summary in plant_sim's log"
        return res
    t0 = summary.get("t0_realtime_ns")
    if not t0 or int(t0) <= 0:
        res["missing"] = ("t0_realtime_ns is 0 in plant_sim's summary (not real time)" if t0 is not None
                          else "no t0_realtime_ns in plant_sim's summary (lockstep, or an older plant_sim)")
        return res
    st_ns = np.asarray(stamps, dtype=np.int64)
    # rpdo.csv's times are the rig host's clock: put them on this host's (rig_clock_offset; 0 if not known). With
    # several gateways OUT/rpdo.csv is the first's (actuator_gw0 of can-realtime-two-gateways.toml); plant_sim's
    # d2 is then the minimum over every gateway's states, so with guests of different clocks the offset is only
    # approximate (docs/actuator_gw.md, "Several gateways").
    logs = result.get("logs") or {}
    gateway = "actuator_gw" if "actuator_gw" in logs else next(
        (n for n in sorted(logs) if n.startswith("actuator_gw")), "actuator_gw")
    clock = rig_clock_offset(result, gateway)
    res["clock"] = clock
    offset = np.int64(clock.get("offset_ns", 0))
    res["stamp_s"] = st_ns * 1e-9
    frame_ns = np.int64(int(t0)) + st_ns
    sent_ns = np.asarray(sent, dtype=np.int64) - offset
    res["latency_s"] = (sent_ns - frame_ns) * 1e-9
    w = np.asarray(ways, dtype=np.int64)
    if len(way) == 2 and w.size and np.all(w > 0):  # every row has the way (0: an older or idle gateway)
        source, reception = w[:, 0], w[:, 1] - offset
        res["parts"] = {"compute_s": (source - frame_ns) * 1e-9, "transit_s": (reception - source) * 1e-9,
                        "rig_s": (sent_ns - reception) * 1e-9}
    return res


def timing_and_memory(data: dict, result: dict, out: Path | None = None) -> list[str]:
    """Markdown: deadline misses and latencies (plant lateness, MPC and estimator solve times, the end-to-end
    latency sensor frame -> RPDO on the bus of a real-time CAN run; medians and p99) and each process's memory
    over the run (VmRSS at start and end, growth per minute over the second half, where a leak shows). The
    soak benchmark (deploy/scenarios/soak-realtime.toml) reads these."""
    md = []
    period = control_period_s(data)
    rows = []
    tr = data.get("plant_truth")
    late = _col(tr, "lateness_s") if tr else np.zeros(0)
    if late.size:
        misses, _, _ = plant_deadline_misses(data)
        rows.append(f"| plant tick lateness | {1e3 * np.median(late):.3f} ms | {1e3 * np.percentile(late, 99):.3f} ms | "
                    f"{1e3 * late.max():.3f} ms | {misses} of {late.size} ticks later than one control period"
                    f"{f' ({1e3 * period:g} ms)' if period else ''} |")
    for key, label in (("mpc_diagnostics", "MPC solve"), ("estimator_state", "estimator solve")):
        tab = data.get(key)
        us = _col(tab, "solve_us") if tab else np.zeros(0)
        if us.size:
            over = int(np.sum(us > 1e6 * period)) if period else 0
            rows.append(f"| {label} | {np.median(us) / 1e3:.3f} ms | {np.percentile(us, 99) / 1e3:.3f} ms | "
                        f"{us.max() / 1e3:.3f} ms | {over} of {us.size} above one control period |")
    lat = end_to_end_latency(out, result)
    e2e = lat["latency_s"]
    if e2e.size:
        over = int(np.sum(e2e > period)) if period else 0
        unsent = f"; {lat['unsent']} never sent" if lat["unsent"] else ""
        rows.append(f"| end-to-end: sensor frame stamp -> RPDO on the bus (wall clock) | {1e3 * np.median(e2e):.3f} ms | "
                    f"{1e3 * np.percentile(e2e, 99):.3f} ms | {1e3 * e2e.max():.3f} ms | {over} of {e2e.size} command "
                    f"samples later than one control period{f' ({1e3 * period:g} ms)' if period else ''}{unsent}; "
                    f"{clock_offset_text(lat.get('clock', {}))} |")
        for key, label in (("compute_s", "sensor frame stamp -> mpc/command written (estimator and mpc, this host)"),
                           ("transit_s", "mpc/command written -> received on the rig (DDS over the link)"),
                           ("rig_s", "received on the rig -> RPDO on the bus (the wait for the SYNC slot)")):
            part = lat.get("parts", {}).get(key)
            if part is not None:
                over = int(np.sum(part > period)) if period else 0
                rows.append(f"| &nbsp;&nbsp;of which: {label} | {1e3 * np.median(part):.3f} ms | "
                            f"{1e3 * np.percentile(part, 99):.3f} ms | {1e3 * part.max():.3f} ms | {over} above one "
                            f"control period |")
    for name, n in planned_input_periods(result).items():
        rows.append(f"| {name}: SYNC periods on a planned input (the next command late) | - | - | - | {n} |")
    for name, floor in machine_floor(result).items():
        rows.append(f"| machine floor: {name} (bench_timer, empty loop at {floor['rate_hz']:g} Hz, same run) | "
                    f"{floor['median_ms']:.3f} ms | {floor['p99_ms']:.3f} ms | {floor['max_ms']:.3f} ms | "
                    f"{floor['over_deadline']} of {floor['wakeups']} wake-ups later than {floor['deadline_ms']:g} ms |")
    if rows:
        md += ["## Timing", "", "| quantity | median | p99 | max | deadline misses |", "|---|---|---|---|---|"]
        md += rows + [""]
    stalls = loop_stalls(result)
    if stalls:
        names = sorted({n for r in stalls for n in r["by"]})
        plant = plant_summary(result) or {}
        t0 = plant.get("t0_realtime_ns")
        md += ["## Stalls (loop wake-ups later than 5 ms and iterations longer than 5 ms)", "",
               "Each loop's first 32, grouped where they ended within 50 ms of each other, on each host's clock "
               "(t from the plant's start); *floors* names the bench_timers (empty loops) late in the same window: "
               "one on the loop's own host means that the host stalled, not the loop "
               "(docs/rig-guest.md, \"Stalls in the guest\").", "",
               "| t | " + " | ".join(names) + " | floors |", "|---|" + "---|" * len(names) + "---|"]
        for r in stalls[:40]:
            when = (f"{r['t_realtime_s'] - 1e-9 * int(t0):+.3f} s" if t0 else f"{r['t_realtime_s']:.3f} s (wall)")
            by = {n: f"{kind} {ms:.1f} ms" for n, (kind, ms) in r["by"].items()}
            md.append(f"| {when} | " + " | ".join(by.get(n, "-") for n in names) +
                      f" | {', '.join(r['floors']) or '-'} |")
        if len(stalls) > 40:
            md.append(f"| ({len(stalls) - 40} more) |" + " |" * (len(names) + 1))
        md.append("")
    mem = result.get("memory_kB", {})
    if mem:
        md += ["## Memory (VmRSS, sampled once per second)", "",
               "| process | start | end | max | growth over the second half |", "|---|---|---|---|---|"]
        for name, series in mem.items():
            a = np.asarray(series, dtype=float)
            slope = memory_growth_mib_per_min(series)
            md.append(f"| {name} | {a[0, 1] / 1024:.1f} MiB | {a[-1, 1] / 1024:.1f} MiB | {a[:, 1].max() / 1024:.1f} MiB | "
                      f"{'-' if np.isnan(slope) else f'{slope:+.3f} MiB/min'} ({a.shape[0]} samples) |")
        md.append("")
    return md


def write_report(sc, out: Path, record: Path | None, result: dict) -> tuple[bool, str]:
    data = _load(record)
    acct = energy_account(data)
    checks = evaluate(sc, data, result, acct, out)
    # Every fault acknowledged by its performer (hil/faults.py fault_acknowledgements; docs/launcher.md).
    checks += fault_acknowledgements(sc, result, run_health_events(sc, data, result))
    if not result.get("recorded"):
        checks.append({"kind": "record", "name": "record written", "passed": False, "detail": "hil-recorder failed"})
    if result.get("launch_error"):
        checks.append({"kind": "launch", "name": "scenario ran", "passed": False, "detail": result["launch_error"]})
    if result.get("leftover_shm"):
        checks.append({"kind": "cleanup", "name": "no shared memory left", "passed": False,
                       "detail": ", ".join(result["leftover_shm"])})
    images = plots(data, out, result, sc.registry, plot_labels(sc, data))
    (out / "assertions.json").write_text(json.dumps(checks, indent=2))
    passed = all(c["passed"] for c in checks if not c.get("goal"))
    strict = [c for c in checks if not c.get("goal")]
    goals = [c for c in checks if c.get("goal")]
    goal_text = f", goals met {sum(c['passed'] for c in goals)}/{len(goals)}" if goals else ""
    md = [f"# Scenario report: {sc.name}", "", sc.description, "",
          f"Result: **{'PASS' if passed else 'FAIL'}** ({sum(c['passed'] for c in strict)}/{len(strict)} assertions"
          f"{goal_text}); "
          f"simulated {result['sim_s']:.3f} s in {result['wall_s']:.1f} s wall; DDS domain {result['domain_id']}.", ""]
    ver = result.get("version") or {}
    if ver:
        md += [f"Built from version {ver.get('version', 'unknown')}, commit `{ver.get('commit', 'unknown')}`"
               f"{' (' + ver['error'] + ')' if ver.get('error') else ''}.", ""]
    md += ["## Energy", ""]
    if acct:
        md += ["| initial H(0) | withdrawn -int u^T y | dissipated | external work | remaining H(T) | balance residual |",
               "|---|---|---|---|---|---|",
               f"| {acct['initial_J']:.1f} J | {acct['withdrawn_J']:.1f} J | {acct['dissipated_J']:.1f} J | "
               f"{acct['external_J']:.1f} J | {acct['remaining_J']:.3g} J | {acct['balance_residual_J']:.2e} J |", ""]
        for name, ref in sc.references.items():
            md.append(f"- reference {name}: {float(ref):.1f} J withdrawn; this run {acct['withdrawn_J']:.1f} J "
                      f"({100 * acct['withdrawn_J'] / float(ref):.1f} %)")
        md.append("")
    else:
        md += ["No plant/truth samples were recorded.", ""]
    md += ["## Assertions", "", "| assertion | result | detail |", "|---|---|---|"]
    for c in checks:
        result_text = ('goal met' if c['passed'] else '*goal not met*') if c.get('goal') else (
            'pass' if c['passed'] else '**FAIL**')
        md.append(f"| {_cell(c['name'])} | {result_text} | {_cell(c['detail'])} |")
    md += [""] + fault_reactions(sc, data, result) + timing_and_memory(data, result, out)
    md += ["## Timeline (launcher events and health events of severity warning or above)", "",
           "| wall [s] | sim [s] | event |", "|---|---|---|"]
    timeline = [(e["wall_s"], e["sim_s"], e["what"]) for e in result["events"]]
    timeline += [(e["wall_s"], e["t_s"], f"health {e['source']} #{e['code']}: {e['text'][:100]}")
                 for e in run_health_events(sc, data, result)
                 if e["severity"] >= 1]
    for w, s, what in sorted(timeline)[:200]:
        # actuator_gw and cylinder_sim stamp their events with the host's monotonic clock, not simulation
        # time: a stamp beyond the run's simulated span is shown as "-" rather than as 1e9 s.
        sim = f"{s:.3f}" if 0.0 <= s <= result["sim_s"] + 1.0 else "-"
        md.append(f"| {w:.3f} | {sim} | {what.replace('|', '/')} |")
    md += ["", "## Plots", ""] + [f"![{Path(i).stem}]({i})" for i in images]
    md += ["", "## Processes", "", "| process | exit codes | restarts | log |", "|---|---|---|---|"]
    for n, codes in result["exit_codes"].items():
        md.append(f"| {n} | {codes} | {result['restarts'][n]} | {relative(result['logs'][n], out)} |")
    md += ["", f"Record: `{relative(record, out)}` (HDF5; Python `h5py`, Matlab `h5read`: docs/recorder.md)."]
    text = relative_text("\n".join(md) + "\n", out)
    (out / "report.md").write_text(text)
    (out / "report.html").write_text(_html(sc.name, text, passed, out))
    return passed, str(out / "report.md")


def _cell(text) -> str:
    """TEXT for a Markdown table cell: a '|' in it (|f| - limit) escaped, a line break a space."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def relative(path, out: Path) -> str:
    """A path as the report shows it: relative to the run directory OUT (the report moves with its run)."""
    if path is None:
        return "none"
    p = Path(path)
    if not p.is_absolute():
        return str(p)
    return os.path.relpath(p, os.path.abspath(out))


def relative_text(text: str, out: Path) -> str:
    """TEXT with every mention of the run directory OUT (as given and resolved) made relative to it: paths in
    assertion details and events, e.g. OUT/rpdo.csv, read rpdo.csv."""
    for d in sorted({str(Path(out)), str(Path(out).resolve())}, key=len, reverse=True):
        if os.path.isabs(d) and d != "/":  # not a longer name that begins with it (OUT2/...)
            text = re.sub(re.escape(d) + r"(/|(?![\w-]|\.\w))", lambda m: "" if m.group(1) else ".", text)
    return text


_SVG_ID = re.compile(r'\bid="([^"]+)"')


def inline_svg(path: Path, prefix: str) -> str | None:
    """The SVG file PATH as an element to inline in HTML: without its XML prolog and DOCTYPE, every id (and
    each reference to one) prefixed with PREFIX so that several plots' clip paths and glyphs stay apart in
    one document. None when the file is missing or holds no <svg>."""
    try:
        text = path.read_text()
    except OSError:
        return None
    start = text.find("<svg")
    if start < 0:
        return None
    svg = text[start:]
    ids = set(_SVG_ID.findall(svg))
    if ids:
        ref = re.compile(r'(\bid="|url\(#|href="#)(' + "|".join(re.escape(i) for i in sorted(ids, key=len, reverse=True))
                         + r')(?=[")])')
        svg = ref.sub(lambda m: m.group(1) + prefix + m.group(2), svg)
    return svg


def _escape_raw_html(md: str) -> str:
    """The Markdown with '<' outside code spans escaped: the report's texts (process output, assertion details)
    are text, never HTML, which Python-Markdown would otherwise pass through."""
    parts = md.split("`")
    return "`".join(p.replace("<", "&lt;") if k % 2 == 0 else p for k, p in enumerate(parts))


_IMG = re.compile(r'<img alt="([^"]*)" src="([^"]+)\.png" ?/?>')


def _html(title: str, md: str, passed: bool | None = None, out: Path | None = None) -> str:
    """report.html: the Markdown rendered by Python-Markdown (tables), self-contained: each plot
    plots/NAME.png that has plots/NAME.svg beside it is inlined as SVG (else the PNG as a data: URI); the
    verdict and each assertion's result coloured (classes pass, fail, goal-met, goal-not-met)."""
    try:
        import markdown
    except ImportError:  # deploy/packages.txt lists python3-markdown; without it the text as it is
        body = ("<p class='fail'>python3-markdown is not installed (deploy/hil setup): the report as text.</p>"
                f"<pre>{html.escape(md)}</pre>")
    else:
        body = markdown.markdown(_escape_raw_html(md), extensions=["tables"], output_format="html")

    def plot(m):
        alt, stem = html.unescape(m.group(1)), html.unescape(m.group(2))
        svg = inline_svg(out / f"{stem}.svg", f"{Path(stem).name}-") if out is not None else None
        if svg is None and out is not None and (out / f"{stem}.png").exists():
            import base64
            data = base64.b64encode((out / f"{stem}.png").read_bytes()).decode()
            svg = f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'
        if svg is None:
            return f"<span class='missing'>[plot {html.escape(alt)} missing]</span>"
        return f"<span class='plot' title='{html.escape(alt)}'>{svg}</span>"

    body = _IMG.sub(plot, body)
    for text, cls in (("pass", "pass"), ("<strong>FAIL</strong>", "fail"), ("goal met", "goal-met"),
                      ("<em>goal not met</em>", "goal-not-met")):
        body = body.replace(f"<td>{text}</td>", f"<td class='{cls}'>{text}</td>")
    body = body.replace("<strong>PASS</strong>", "<strong class='verdict pass'>PASS</strong>", 1)
    body = body.replace("<strong>FAIL</strong>", "<strong class='verdict fail'>FAIL</strong>", 1) \
        if "class='verdict" not in body else body
    verdict = "" if passed is None else f" class='{'pass' if passed else 'fail'}'"
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto;padding:0 1em}"
             "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:3px 6px}"
             "th{background:#f3f3f3}code{background:#f3f3f3;padding:0 3px}"
             ".pass{color:#1b5e20;background:#c8e6c9}.fail{color:#b71c1c;background:#ffcdd2}"
             ".goal-met{color:#1b5e20}.goal-not-met{color:#8d6e00;background:#fff3c4}"
             ".verdict{padding:1px 8px;border-radius:3px}"
             ".plot{display:inline-block;margin:4px;width:48%;vertical-align:top}"
             ".plot svg,.plot img{width:100%;height:auto}"
             "body.pass{border-top:6px solid #2e7d32}body.fail{border-top:6px solid #c62828}")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{style}</style></head><body{verdict}>{body}</body></html>\n")
