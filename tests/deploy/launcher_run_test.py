#!/usr/bin/python3
"""launcher_run_test: one run of the launcher (deploy/launcher/hil/run.py) and its command line (hil/cli.py) alone,
with a fake hil-recorder and shell processes instead of the testbench's.

The run: processes start in order, discovery waits for the topics, faults are injected when the recorder's
simulation time reaches them (a kill, then the restart by policy; a sigstop and its SIGCONT; a FaultCommand
through the recorder; a plant_sim fault sent ahead with fault_at), the clock's exit ends the run, run.json and
the report are written and the assertions decide the exit status. The command line: exit 2 before anything
starts for no registry, a registry without the report's codes, an unknown code name, a missing executable
or a bad --set; nothing is created under --out then.
"""
import contextlib
import io
import json
import os
import shutil
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import cli, run  # noqa: E402
from hil.registry import Registry  # noqa: E402
from hil.scenario import load_scenario  # noqa: E402

FIXTURE = Path(__file__).resolve().parent / "registry_fixture.json"

# Simulation time advances 0.01 s per status query (the launcher asks about every 20 ms: the SIGCONT 0.1 wall s
# after the sigstop at 0.1 comes before the FaultCommand at 0.3, the clock ends at 3 s wall); every command is logged to $HIL_FAKE_LOG.
FAKE_RECORDER = """#!/usr/bin/python3
import json, os, sys
t = 0.0
log = open(os.environ["HIL_FAKE_LOG"], "a")
for line in sys.stdin:
    log.write(line)
    log.flush()
    cmd = line.split()
    if cmd[0] == "status":
        t += 0.0 if os.environ.get("HIL_FAKE_STALL") else 0.01
        print(json.dumps({"wall_s": 0.0, "sim_time_s": round(t, 6), "energy_J": 1.0,
                          "matched": {"plant/truth": 1}}))
    elif cmd[0] == "stop":
        print(json.dumps({}))
        sys.exit(0)
    else:
        print(json.dumps({}))
    sys.stdout.flush()
"""

SCENARIO = """
[scenario]
name = "fake-run"
wait_for_topics = ["plant/truth"]
timeout_s = 60

[[process]]
name = "victim"
exe = "sleeper"
restart = "on-failure"
max_restarts = 1

[[process]]
name = "frozen"
exe = "sleeper"

[[process]]
name = "cylinder_sim"
exe = "cylinder_sim"

[[process]]
name = "plant_sim"
exe = "plant_sim"
role = "clock"

[[fault]]
name = "k"
at_s = 0.05
kind = "kill"
target = "victim"

[[fault]]
name = "s"
at_s = 0.1
kind = "sigstop"
target = "frozen"
duration_s = 0.1

[[fault]]
name = "c"
at_s = 0.3
kind = "stuck"
target = "A05"

[[fault]]
name = "p"
at_s = 0.2
kind = "sensor_dropout"
target = "plant_sim:*"

[[assert]]
name = "clock ok"
kind = "process_exit"
process = "plant_sim"
code = "ok"
"""


class Base(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = Path(self.tmp.name)
        self.bin = self.dir / "build" / "bin"
        self.bin.mkdir(parents=True)
        sleeper, clock = "#!/bin/sh\nexec sleep 30\n", "#!/bin/sh\nsleep 3\nexit 0\n"
        for name, text in (("hil-recorder", FAKE_RECORDER), ("sleeper", sleeper), ("cylinder_sim", sleeper),
                           ("plant_sim", clock)):
            (self.bin / name).write_text(text)
            (self.bin / name).chmod(0o755)
        self.log = self.dir / "recorder-commands"
        os.environ["HIL_FAKE_LOG"] = str(self.log)
        self.scenario = self.dir / "s.toml"
        self.scenario.write_text(SCENARIO)

    def tearDown(self):
        os.environ.pop("HIL_FAKE_LOG", None)
        self.tmp.cleanup()


class OneRun(Base):
    def test_the_schedule_restarts_and_the_report(self):
        sc = load_scenario(self.scenario, Registry.load(FIXTURE))
        out = self.dir / "out"
        with contextlib.redirect_stdout(io.StringIO()) as stdout, contextlib.redirect_stderr(io.StringIO()) as err:
            rc = run.run(sc, out, self.bin)
        # The fake cylinder_sim and plant_sim acknowledge nothing (no health event): their faults fail the run.
        self.assertEqual(rc, 1, err.getvalue())
        self.assertEqual(stdout.getvalue().splitlines()[-1], str(out / "report.md"))
        result = json.loads((out / "run.json").read_text())
        what = [e["what"] for e in result["events"]]
        self.assertEqual(what[:5], ["start victim", "start frozen", "start cylinder_sim", "start plant_sim",
                                    "all discovered"])
        order = ["fault k: kill victim", "restart victim (exit -9, restart 1)", "fault s: sigstop frozen for 0.1 s",
                 "SIGCONT frozen", "fault c: stuck A05", "plant_sim exited 0"]
        self.assertEqual([w for w in what if w in order], order)
        fault_p = next(e for e in result["events"] if e.get("fault") == "p")
        self.assertEqual((fault_p["sim_s"], fault_p["scheduled"]), (0.2, True))
        self.assertEqual(result["restarts"], {"victim": 1, "frozen": 0, "cylinder_sim": 0, "plant_sim": 0})
        self.assertEqual(result["exit_codes"]["victim"][0], -9)
        self.assertEqual(result["exit_codes"]["plant_sim"], [0])
        commands = self.log.read_text().splitlines()
        self.assertIn("fault_at 0.2 plant_sim:* sensor_dropout 0.0", commands)  # sent ahead, before the loop
        self.assertLess(commands.index("fault_at 0.2 plant_sim:* sensor_dropout 0.0"),
                        commands.index("fault A05 stuck 0.0"))
        self.assertEqual(commands[-1], "stop")
        checks = json.loads((out / "assertions.json").read_text())
        self.assertEqual([(c["name"], c["passed"]) for c in checks], [
            ("clock ok", True), ("fault k (kill victim) acknowledged by launcher", True),
            ("fault s (sigstop frozen) acknowledged by launcher", True),
            ("fault p (sensor_dropout plant_sim:*) acknowledged by plant_sim", False),
            ("fault c (stuck A05) acknowledged by cylinder_sim", False)])
        self.assertIn("cylinder_sim never acknowledged it (no health event cylinder_sim.fault_injected",
                      checks[-1]["detail"])
        self.assertIn("| victim | [-9, ", (out / "report.md").read_text())
        self.assertTrue((out / "logs" / "victim.log").read_text().count("--- start:") == 2)

    def test_a_failed_assertion_is_exit_1(self):
        self.scenario.write_text(SCENARIO.replace('code = "ok"', 'code = "usage"'))
        sc = load_scenario(self.scenario, Registry.load(FIXTURE))
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
            self.assertEqual(run.run(sc, self.dir / "out", self.bin), 1)
        self.assertIn("FAIL clock ok: plant_sim exit codes [0]", err.getvalue())
        # A failed run ends with each process's last log lines (all a CI log may keep of it).
        self.assertIn("hil-launch: fake-run failed; the end of each process's log:", err.getvalue())
        self.assertRegex(err.getvalue(), r"hil-launch:   plant_sim: --- start: .*plant_sim")

    def test_a_stalled_simulation_time_is_reported_once_with_the_logs(self):
        os.environ["HIL_FAKE_STALL"] = "1"  # the fake recorder's simulation time stays at 0
        self.addCleanup(os.environ.pop, "HIL_FAKE_STALL", None)
        self.addCleanup(setattr, run, "STALL_REPORT_S", run.STALL_REPORT_S)
        run.STALL_REPORT_S = 0.5
        self.scenario.write_text(SCENARIO.split("[[fault]]")[0] + SCENARIO[SCENARIO.index("[[assert]]"):])
        sc = load_scenario(self.scenario, Registry.load(FIXTURE))
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
            run.run(sc, self.dir / "out", self.bin)  # the clock (plant_sim) exits after 3 s
        stalls = [r for r in err.getvalue().splitlines() if "has not advanced" in r]
        self.assertEqual(len(stalls), 1, err.getvalue())
        self.assertRegex(stalls[0], r"simulation time has not advanced from 0\.000 s for [0-9]+ s \(wall\)")
        self.assertIn("hil-launch:   victim: --- start:", err.getvalue())

    def test_log_tail_keeps_the_last_lines_and_cuts_long_ones(self):
        log = self.dir / "x.log"
        log.write_text("a\n\nb\n" + "c" * 300 + "\n")
        self.assertEqual(run.log_tail(log, 2), ["b", "c" * 240 + " ..."])
        self.assertEqual(run.log_tail(self.dir / "missing.log", 3), [])


class CommandLine(Base):
    def main(self, *args) -> tuple[int, str]:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
            rc = cli.main([str(self.scenario), "--out", str(self.dir / "out"), "--bin", str(self.bin), *args])
        return rc, err.getvalue()

    def install_registry(self, doc=None):
        share = self.dir / "build" / "share" / "hil"
        share.mkdir(parents=True, exist_ok=True)
        if doc is None:
            shutil.copy(FIXTURE, share / "registry.json")
        else:
            (share / "registry.json").write_text(json.dumps(doc))

    def test_no_registry(self):
        rc, err = self.main()
        self.assertEqual(rc, 2)
        self.assertIn(f"{self.dir}/build/share/hil/registry.json: no registry of health codes", err)
        self.assertFalse((self.dir / "out").exists())

    def test_a_registry_without_the_reports_codes(self):
        doc = json.loads(FIXTURE.read_text())
        doc["health_codes"] = [h for h in doc["health_codes"] if h["name"] != "actuator_gw.bus_load"]
        self.install_registry(doc)
        rc, err = self.main()
        self.assertEqual(rc, 2)
        self.assertIn("no health code named 'actuator_gw.bus_load'", err)

    def test_an_unknown_code_name(self):
        self.install_registry()
        self.scenario.write_text(self.scenario.read_text().replace('code = "ok"', 'code = "fine"'))
        rc, err = self.main()
        self.assertEqual(rc, 2)
        self.assertIn(f"hil-launch: {self.scenario}: assert[0].code: 'fine' is not an exit code of the registry", err)
        self.assertFalse((self.dir / "out").exists())

    def test_a_missing_executable_and_a_bad_set(self):
        self.install_registry()
        (self.bin / "plant_sim").unlink()
        rc, err = self.main()
        self.assertEqual(rc, 2)
        self.assertIn(f"process 'plant_sim': executable '{self.bin}/plant_sim' not found (built?)", err)
        rc, err = self.main("--set", "novalue")
        self.assertEqual(rc, 2)
        self.assertIn("--set 'novalue': expected VAR=VALUE", err)
        self.assertFalse((self.dir / "out").exists())


if __name__ == "__main__":
    unittest.main(verbosity=2)
