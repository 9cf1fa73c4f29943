#!/usr/bin/python3
"""repeat_test: hil-repeat (deploy/launcher/hil/repeat.py) with a fake hil-launch whose runs pass or fail by a
script: the pass counts per assertion (strict and goals apart), the runs that passed every strict assertion,
--need deciding the exit status, a run without assertions.json counting as failed, and bad arguments (exit 2,
nothing run)."""
import contextlib
import io
import json
import os
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import repeat  # noqa: E402

# The fake hil-launch: run k (counted in $FAKE_COUNT) takes its outcome from $FAKE_PLAN[k]: "p" every assertion
# passes (exit 0), "s" the strict one fails (exit 1), "g" only the goal fails (exit 0), "x" no assertions.json.
FAKE_LAUNCH = """
import json, os, sys
from pathlib import Path
out = Path(sys.argv[sys.argv.index("--out") + 1])
count = Path(os.environ["FAKE_COUNT"])
k = int(count.read_text()) if count.exists() else 0
count.write_text(str(k + 1))
with open(os.environ["FAKE_ARGS"], "a") as f:
    f.write(" ".join(sys.argv[1:]) + "\\n")
plan = os.environ["FAKE_PLAN"][k]
if plan == "x":
    sys.exit(2)
out.mkdir(parents=True, exist_ok=True)
checks = [{"name": "energy balance closes", "passed": plan != "s", "detail": f"run {k} residual"},
          {"name": "withdrawn 90 %", "passed": plan == "p", "detail": f"run {k} 80 %", "goal": True}]
(out / "assertions.json").write_text(json.dumps(checks))
sys.exit(1 if plan == "s" else 0)
"""


class Repeat(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = Path(self.tmp.name)
        fake = self.dir / "fake_launch.py"
        fake.write_text(FAKE_LAUNCH)
        self.addCleanup(setattr, repeat, "LAUNCHER", repeat.LAUNCHER)
        repeat.LAUNCHER = fake
        self.scenario = self.dir / "s.toml"
        self.scenario.write_text("[scenario]\nname = 's'\n")
        os.environ["FAKE_COUNT"] = str(self.dir / "count")
        os.environ["FAKE_ARGS"] = str(self.dir / "args")

    def tearDown(self):
        for k in ("FAKE_COUNT", "FAKE_ARGS", "FAKE_PLAN"):
            os.environ.pop(k, None)
        self.tmp.cleanup()

    def main(self, plan: str, *args) -> tuple[int, str, str]:
        os.environ["FAKE_PLAN"] = plan
        with contextlib.redirect_stdout(io.StringIO()) as out, contextlib.redirect_stderr(io.StringIO()) as err:
            rc = repeat.main([str(self.scenario), "--out", str(self.dir / "out"), "--bin", str(self.dir), *args])
        return rc, out.getvalue(), err.getvalue()

    def test_counts_per_assertion_and_runs(self):
        rc, out, err = self.main("pgsxp", "--runs", "5", "--need", "3", "--set", "duration_s=0.5")
        self.assertEqual(rc, 0, err)  # runs 1, 2 (goal only) and 5 passed every strict assertion
        self.assertEqual(out.splitlines()[-1], str(self.dir / "out" / "repeat.md"))
        result = json.loads((self.dir / "out" / "repeat.json").read_text())
        self.assertEqual(result["passed_runs"], 3)
        self.assertEqual(result["assertions"]["energy balance closes"]["passed"], 3)  # s and x fail it
        self.assertEqual(result["assertions"]["withdrawn 90 %"]["passed"], 2)
        self.assertTrue(result["assertions"]["withdrawn 90 %"]["goal"])
        self.assertEqual([r["passed"] for r in result["runs"]], [True, True, False, False, True])
        self.assertEqual([r["strict"] for r in result["runs"]], [[1, 1], [1, 1], [0, 1], [0, 1], [1, 1]])
        md = (self.dir / "out" / "repeat.md").read_text()
        self.assertIn("held in **3 of 5** runs (needed: 3)", md)
        self.assertIn("| energy balance closes | strict | 3 of 5 | run 2 residual |", md)
        self.assertIn("| withdrawn 90 % | goal | 2 of 5 | run 1 80 %; run 2 80 % |", md)
        args = (self.dir / "args").read_text().splitlines()
        self.assertEqual(len(args), 5)
        self.assertIn(f"--out {self.dir / 'out' / 'run-04'}", args[3])
        self.assertTrue(args[0].endswith("--set duration_s=0.5"), args[0])
        self.assertIn("[hil-repeat] run 3/5: FAIL (exit 1, 0/1 strict, goals 0/1)", err)

    def test_need_defaults_to_every_run(self):
        rc, _, err = self.main("pgp", "--runs", "3")
        self.assertEqual(rc, 0, err)
        rc, _, err = self.main("pgpxxx", "--runs", "3")  # the fake's count goes on: its runs 4-6 leave no
        self.assertEqual(rc, 1, err)                      # assertions.json, and the first call's must not count
        self.assertIn("FAIL (0 of 3 runs passed every strict assertion; needed 3)", err)
        (self.dir / "count").unlink()
        rc, _, err = self.main("psp", "--runs", "3")
        self.assertEqual(rc, 1, err)
        self.assertIn("FAIL (2 of 3 runs passed every strict assertion; needed 3)", err)

    def test_bad_arguments_run_nothing(self):
        for args, message in ((["--runs", "0"], "--runs 0: expected 1 to 1000"),
                              (["--runs", "2", "--need", "3"], "--need 3: expected 0 to --runs (2)")):
            rc, _, err = self.main("pp", *args)
            self.assertEqual(rc, 2)
            self.assertIn(message, err)
        self.scenario.unlink()
        rc, _, err = self.main("pp", "--runs", "1")
        self.assertEqual((rc, "no such scenario file" in err), (2, True))
        self.assertFalse((self.dir / "count").exists())


if __name__ == "__main__":
    unittest.main(verbosity=2)
