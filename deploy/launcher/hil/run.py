"""One run of a scenario (hil-launch after its checks, cli.py): the recorder, guest hosts, the processes in
order, discovery, the fault schedule, restarts by policy, the end (the clock process exits or the timeout),
stop (SIGTERM, then SIGKILL), the record, run.json and the report. Returns the exit status: 0 when every
assertion passed, 1 otherwise (2: the run's DDS profiles could not be made).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from . import ROOT
from . import report as report_mod
from .buslog import start_bus_logs, stop_bus_logs
from .dds_qos import best_effort_profiles, profiles_source
from .domains import claim_domain
from .faults import FaultContext, inject
from .guest_host import GUEST_KERNEL_KEYS, GuestHost, GuestProcess
from .hosts import setup_hosts, teardown_hosts
from .scenario import Scenario, ScenarioError, expand, resolve_variables, scheduled
from .supervise import MemorySampler, Recorder, ShmTracker, Supervised, clean_shm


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


# A run whose simulation time has not advanced for this long (wall clock, after discovery) is reported,
# once per stall, with each process's last log line: a CI log that shows only the start of a long failed run
# still says where it stopped (issue 17: a lockstep run in a user-mode guest once stepped 20 s per tick).
STALL_REPORT_S = 30.0


def log_tail(path: Path, lines: int, width: int = 240) -> list[str]:
    """The last `lines` non-empty lines of a log (each cut to `width` characters); [] if it cannot be read."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 64 * 1024))
            text = f.read().decode("utf-8", "replace")
    except OSError:
        return []
    rows = [r.rstrip() for r in text.splitlines() if r.strip()]
    return [r if len(r) <= width else r[:width] + " ..." for r in rows[-lines:]]


def report_logs(procs: dict, what: str, lines: int):
    """Prints, for each process, the end of its log (stderr): where a stalled or failed run stopped."""
    print(f"hil-launch: {what}; the end of each process's log:", file=sys.stderr)
    for name, sp in procs.items():
        for row in log_tail(sp.log_path, lines):
            print(f"hil-launch:   {name}: {row}", file=sys.stderr)


def run(sc: Scenario, out: Path, bin_dir: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    log_dir = out / "logs"
    log_dir.mkdir(exist_ok=True)
    # A run's logs are its own: an earlier run into the same DIR leaves none behind (its record and report are
    # overwritten too). Within the run a restarted process appends to its log.
    for old in log_dir.glob("*.log"):
        old.unlink()
    env = dict(os.environ)
    # The run's DDS domain: the scenario's, else one that no other run or test on this machine holds while this
    # one keeps domain_lock open (until run() returns; domains.py).
    domain, domain_lock = (sc.domain_id, None) if sc.domain_id is not None else claim_domain()
    env["HIL_DOMAIN_ID"] = str(domain)
    variables = resolve_variables(dict(sc.variables, out=str(out), bin=str(bin_dir)))
    try:  # the user's profiles ([scenario] dds_profiles) or deploy/dds/profiles.xml, with dds_best_effort applied
        env["HIL_DDS_PROFILES"] = str(profiles_source(sc, variables))
        if sc.best_effort_topics:
            env["HIL_DDS_PROFILES"] = str(best_effort_profiles(Path(env["HIL_DDS_PROFILES"]), sc.best_effort_topics,
                                                               out / "dds-profiles.xml"))
    except ScenarioError as e:
        print(f"hil-launch: {e}", file=sys.stderr)
        return 2
    # UDP only: no shared-memory segment can outlive a killed process, and namespaces need UDP anyway.
    env["HIL_DDS_PARTICIPANT_PROFILE"] = "hil_participant_udp"
    if sc.security:
        # DDS Security: a fresh PKI per run (deploy/security/make-pki), every participant authenticated,
        # each process allowed to publish only its own topics (docs/security.md).
        pki = out / "pki"
        subprocess.run([str(ROOT / "deploy/security/make-pki"), str(pki)], check=True, stdout=subprocess.DEVNULL)
        env["HIL_DDS_SECURITY_DIR"] = str(pki)
    else:
        env.pop("HIL_DDS_SECURITY_DIR", None)
    sc.resolved_variables = variables
    shm = ShmTracker()
    memory = MemorySampler()
    try:
        netns = setup_hosts(sc, f"hil{os.getpid() % 10000}") if sc.hosts else {}
    except RuntimeError as e:
        print(f"hil-launch: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as e:  # setup_hosts removed what it had made
        print(f"hil-launch: interrupted ({e or 'SIGINT'}) while setting up the hosts", file=sys.stderr)
        return 1
    t_start = time.monotonic()
    epoch_offset_s = time.time() - (time.monotonic() - t_start)  # host clock at launcher wall 0
    events: list[dict] = []  # launcher timeline: faults, restarts, exits (wall and sim time)
    faults = FaultContext(sc, netns, log_dir, t_start)
    recorder_offset_s = 0.0

    record = out / "record.h5"
    # The record carries the scenario's text, and with the building the names of the DOFs (docs/recorder.md).
    recorder_args = ["--scenario", str(sc.path)] if sc.path and Path(sc.path).is_file() else []
    if variables.get("building") and Path(variables["building"]).is_file():
        recorder_args += ["--building", str(variables["building"])]
    try:
        recorder = Recorder(bin_dir, record, env, log_dir, netns.get("local"), recorder_args)
    except KeyboardInterrupt as e:
        teardown_hosts(netns)
        print(f"hil-launch: interrupted ({e or 'SIGINT'}) while starting the recorder", file=sys.stderr)
        return 1
    guests: dict[str, GuestHost] = {}
    procs: dict[str, Supervised | GuestProcess] = {}
    bus_logs: dict = {}
    bus_summary: dict = {}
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
                          out / f".guest-{h}", log_dir, env, sc.timeout_s, spec.get("rt_priority", 0),
                          {k: spec.get(k) for k in GUEST_KERNEL_KEYS})
            guests[h] = g
            boot_s = g.boot()
            for iface in g.can_interfaces:
                faults.guest_prefix[iface] = g.exec_prefix()
            events.append({"wall_s": time.monotonic() - t_start, "sim_s": 0.0,
                           "what": f"guest host {h} booted ({boot_s:.1f} s; {spec['address']}, "
                                   f"{', '.join(g.can_interfaces) or 'no CAN'})"})
        # The bus log: can_log on every CAN interface, before any process is on the bus (OUT/can/IFACE.log).
        bus_logs = start_bus_logs(sc.can_interfaces, netns, guests, out, log_dir, bin_dir)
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
        moved_at, moved_t, stall_reported = time.monotonic() - t_start, -1.0, False
        while True:
            st = recorder.ask("status")
            sim_t, energy = st["sim_time_s"], st["energy_J"]
            now = time.monotonic() - t_start
            if sim_t != moved_t:
                moved_at, moved_t, stall_reported = now, sim_t, False
            elif not stall_reported and now - moved_at >= STALL_REPORT_S:
                stall_reported = True
                report_logs(procs, f"simulation time has not advanced from {sim_t:.3f} s for {now - moved_at:.0f} s (wall)", 2)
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
            memory.sample(procs, now, {"hil-recorder": recorder.proc.pid} if recorder.proc.poll() is None else None)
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
    except KeyboardInterrupt as e:  # Ctrl-C, or SIGTERM/SIGHUP (hil/cli.py install_stop_handlers)
        interrupted = True
        print(f"hil-launch: interrupted ({e or 'SIGINT'}): stopping everything", file=sys.stderr)
        events.append({"wall_s": time.monotonic() - t_start, "sim_s": sim_t, "what": f"interrupted ({e or 'SIGINT'})"})
    except (RuntimeError, OSError, ValueError) as e:
        launch_error = str(e)
        print(f"hil-launch: {e}", file=sys.stderr)
        events.append({"wall_s": time.monotonic() - t_start, "sim_s": sim_t, "what": f"launch error: {e}"})
    finally:
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # the clean-up runs to its end
            signal.signal(s, signal.SIG_IGN)
        if _TTY:
            sys.stderr.write("\n")
        faults.undo_all(events, time.monotonic() - t_start, sim_t)
        time.sleep(0.3)  # let the last samples reach the recorder
        shm.sample([sp.host_pid() for sp in procs.values() if sp.host_pid() is not None], force=True)
        for sp in reversed(list(procs.values())):
            sp.stop()
            rc = sp.poll()
            sp.exit_codes.append(rc)
        bus_summary = stop_bus_logs(bus_logs)
        recorded = recorder.stop()
        for g in guests.values():
            g.shutdown()
        teardown_hosts(netns)
    leftover = shm.leftovers()
    shm_cleaned = clean_shm() if leftover else ""  # a crashed participant's files: fastdds shm clean
    wall = time.monotonic() - t_start
    result = {
        "scenario": sc.name, "wall_s": wall, "sim_s": sim_t, "events": events, "recorded": recorded,
        "exit_codes": {n: sp.exit_codes for n, sp in procs.items()},
        "restarts": {n: sp.restarts for n, sp in procs.items()},
        "leftover_shm": leftover, "interrupted": interrupted, "domain_id": domain, "launch_error": launch_error,
        "logs": {n: str(sp.log_path) for n, sp in procs.items()},
        "memory_kB": memory.series, "recorder_wall_offset_s": recorder_offset_s,
        "epoch_offset_s": epoch_offset_s,
        "version": report_mod.build_version(bin_dir),  # {"version", "commit"} of the executables run
        "bus_logs": bus_summary,
        "dds_lost": recorder.lost,  # samples DDS never delivered to the record, per topic
        "shm_cleaned": shm_cleaned,
    }
    (out / "run.json").write_text(json.dumps(result, indent=2))
    ok, report_path = report_mod.write_report(sc, out, record if recorded else None, result)
    checks = json.loads((out / "assertions.json").read_text())
    for c in checks:
        if not c["passed"]:
            print(f"hil-launch: {'goal not met' if c.get('goal') else 'FAIL'} {c['name']}: {c['detail']}",
                  file=sys.stderr)
    if not ok:
        report_logs(procs, f"{sc.name} failed", 6)
    strict = [c for c in checks if not c.get("goal")]
    goals = [c for c in checks if c.get("goal")]
    print(f"hil-launch: {sc.name}: {'PASS' if ok else 'FAIL'} "
          f"({sum(c['passed'] for c in strict)}/{len(strict)} assertions"
          + (f", goals met {sum(c['passed'] for c in goals)}/{len(goals)}" if goals else "") + ")", file=sys.stderr)
    print(report_path)
    return 0 if ok and not interrupted else 1
