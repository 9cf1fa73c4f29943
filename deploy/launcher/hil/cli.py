"""hil-launch SCENARIO.toml --out DIR: run one scenario of the testbench end to end.

Starts the recorder (hil-recorder, also the launcher's bridge into DDS), then the scenario's processes in
order (each on this host or in a network namespace), waits until the topics the scenario names have
writers, runs until the process with role "clock" exits (or the wall-clock timeout), injects the faults on
schedule, restarts processes by their policy, stops everything (SIGTERM, then SIGKILL), writes the record
(DIR/record.h5, HDF5 streamed during the run: h5py and Matlab h5read read it), evaluates the scenario's
assertions on the record and writes the report (DIR/report.md and DIR/report.html with plots).
Exit status: 0 when every assertion passed, 1 when one failed, 2 for a bad scenario or command line (or no
registry: build/share/hil/registry.json, written by the build), before anything starts.
SIGINT, SIGTERM and SIGHUP stop the run the same way: everything the launcher started is stopped (processes,
guests, namespaces, bridges, fault helpers), the record and the report are written, the exit status is 1.
The last line printed is the report's path.

The scenario format: docs/scenario-format.md; deploy/scenarios/ holds the shipped ones. The modules of the
launcher: hil/__init__.py.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from . import LAUNCHER, ROOT, faults, report
from .dds_qos import check_profiles, profiles_source
from .guest_host import uml_available
from .registry import Registry, RegistryError, registry_path
from .run import run
from .scenario import ScenarioError, apply_overrides, check_resolved, expand, guest_interfaces, load_scenario
from .scenario import resolve_host_kinds, resolve_variables


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def install_stop_handlers():
    """SIGINT, SIGTERM and SIGHUP raise KeyboardInterrupt (its text the signal's name) once: the run's clean-up
    (hil/run.py, its finally) then stops everything it started. Signals that arrive during the clean-up are
    ignored, so that a second Ctrl-C or a supervisor's repeated SIGTERM cannot cut it short."""
    raised = []

    def handler(signum, _frame):
        if raised:
            return
        raised.append(signum)
        raise KeyboardInterrupt(signal.Signals(signum).name)

    for s in STOP_SIGNALS:
        signal.signal(s, handler)


def call_stoppable(argv: list[str], env: dict, grace_s: float = 15.0) -> int:
    """Runs argv in a session of its own; a stop signal to the launcher goes on to its whole process group as
    SIGTERM, then SIGKILL after grace_s (deploy/vcan-run's guest and everything in it)."""
    p = subprocess.Popen(argv, env=env, start_new_session=True)
    try:
        return p.wait()
    except KeyboardInterrupt as e:
        print(f"hil-launch: {e or 'SIGINT'}: stopping {Path(argv[0]).name} (process group {p.pid})", file=sys.stderr)
        try:
            os.killpg(p.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + grace_s
        while p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait()
        return 1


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
        registry = Registry.load(registry_path(args.bin))
        report.check_registry(registry)
        faults.check_registry(registry)
    except RegistryError as e:
        print(f"hil-launch: {e}", file=sys.stderr)
        return 2
    try:
        sc = load_scenario(args.scenario, registry)
        apply_overrides(sc, args.set)
        # The variables of this run (the file's, --set, {out}, {bin}) resolved, and everything that needs them
        # checked: arguments, assertion values, times within the run, host kinds, the DDS profiles.
        variables = resolve_variables(dict(sc.variables, out=str(args.out), bin=str(args.bin)), str(sc.path))
        check_resolved(sc, variables)
        for p in sc.processes:
            exe = p.exe if "/" in p.exe else str(args.bin / p.exe)
            exe = expand(exe, variables, f"{sc.path}: process '{p.name}' exe")
            if not os.access(exe, os.X_OK):
                raise ScenarioError(f"{sc.path}: process '{p.name}': executable '{exe}' not found (built?)")
        resolve_host_kinds(sc, variables)
        check_profiles(profiles_source(sc, variables), sc.best_effort_topics, f"{sc.path}: [scenario]")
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
        inner = [sys.executable, str(LAUNCHER), str(args.scenario.resolve()),
                 "--out", str(args.out.resolve()), "--bin", str(args.bin.resolve())]
        for s in args.set:
            inner += ["--set", s]
        env = dict(os.environ, HIL_LAUNCH_IN_VCAN_RUN="1", VCAN_RUN_INTERFACES=" ".join(sc.can_interfaces))
        install_stop_handlers()
        return call_stoppable([str(ROOT / "deploy" / "vcan-run")] + inner, env)
    install_stop_handlers()
    return run(sc, args.out.resolve(), args.bin.resolve())


if __name__ == "__main__":
    sys.exit(main())
