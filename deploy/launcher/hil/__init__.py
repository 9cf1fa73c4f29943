"""The scenario launcher of the testbench (deploy/hil-launch, deploy/hil-compare), one module per concern.

    registry.py    the registry of health codes, exit codes and fault kinds (build/share/hil/registry.json,
                   written by the build): names and numbers, the fault kinds with their performer and target
    scenario.py    the scenario file: schema, parsing, validation (ScenarioError names file, key, reason),
                   the checks against the registry, variables and --set, host kinds, which faults the
                   launcher performs itself
    dds_qos.py     the run's own DDS profiles ([scenario] dds_best_effort)
    hosts.py       network namespaces, the launcher's bridge, veth pairs and taps of the [host.*] tables
    guest_agent.py the launcher's agent inside a guest host (a script; its file protocol, no network)
    guest_host.py  a [host.*] of kind "uml": a user-mode-linux guest and its processes
    supervise.py   process supervision: one scenario process, the recorder (the launcher's DDS bridge), the
                   memory and shared-memory samplers
    faults.py      fault injection: process signals, FaultCommands, the launcher's CAN and network faults and
                   their undo when their duration ends
    report.py      the report: energy table, plots, fault timeline, the assertions on the record
    run.py         one run: start, discovery, the fault schedule, restarts, stop, record and report
    compare.py     hil-compare: one scenario once per case, side by side
    cli.py         hil-launch's command line: the checks before anything starts (exit 2), deploy/vcan-run

Each module imports only modules above it in this list, so each can be loaded and tested alone (the
launcher_*_test.py of tests/deploy). The scenario format: docs/scenario-format.md; the launcher: docs/launcher.md.
"""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]  # the repository
LAUNCHER = ROOT / "deploy" / "launcher" / "hil_launch.py"  # the entry script (deploy/hil-launch runs it)
