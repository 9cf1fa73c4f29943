#!/usr/bin/python3
"""Unit tests of hil-compare's response figures and report (deploy/launcher/hil/compare.py) without processes,
on a synthetic record: a three-level building (ground, two storeys) whose truth state is known in closed form,
so RMS and peak top displacement, peak interstorey drift, supplied and withdrawn energy, peak force and the
energy balance have exact values; the reductions against a reference case and their assertions (goal ones
too); a run whose supplied energy stays 0 applied no force; the comparison file's new keys and their errors;
the HTML report self-contained (rendered tables, plots inlined as SVG, pass/fail coloured, relative paths)."""
import sys
import tempfile
import unittest
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "deploy" / "launcher"))
from hil import compare  # noqa: E402

BUILDING = """
node = [
  { id = 1, xyz_m = [0.0, 0.0, 0.0] }, { id = 2, xyz_m = [4.0, 0.0, 0.0] },
  { id = 3, xyz_m = [0.0, 0.0, 3.0] }, { id = 4, xyz_m = [4.0, 0.0, 3.0] },
  { id = 5, xyz_m = [0.0, 0.0, 6.0] }, { id = 6, xyz_m = [4.0, 0.0, 6.0] },
]
"""
# DOFs: the ground nodes have ux fixed (only rx), the others ux and rx.
DOF_NAMES = ["node 1 rx", "node 2 rx", "node 3 ux", "node 3 rx", "node 4 ux", "node 4 rx",
             "node 5 ux", "node 5 rx", "node 6 ux", "node 6 rx"]


def record(amplitude=1e-3, forces=True):
    """Storey 1 moves 0.4 a sin(w t), storey 2 a sin(w t) (node 5 and 6: a (1 +- 0.1) sin); 1000 rows."""
    t = np.arange(1000) * 0.01
    s = np.sin(2 * np.pi * t)
    n = len(DOF_NAMES)
    x = np.zeros((t.size, 2 * n))
    q = x[:, n:]
    q[:, 2] = q[:, 4] = 0.4 * amplitude * s
    q[:, 6], q[:, 8] = 1.1 * amplitude * s, 0.9 * amplitude * s
    q[:, 3] = 5.0  # a rotation: not a displacement
    # supplied: +1 J per row for 99 rows, then -2 J per row; H, dissipated, external to close the balance
    step = np.where(np.arange(t.size) < 100, 1.0, -2.0) if forces else np.zeros(t.size)
    step[0] = 0.0  # the first row is t = 0
    sup = np.cumsum(step)
    ext = 3.0 * np.arange(t.size)
    dis = 0.5 * np.arange(t.size)
    H = ext + sup - dis
    f = np.zeros((t.size, 2))
    f[:, 0] = 5e4 * s
    f[7, 1] = -8e4
    return {"plant_truth": {"t_s": t.reshape(-1, 1), "x": x, "supplied_J": sup.reshape(-1, 1),
                            "external_J": ext.reshape(-1, 1), "dissipated_J": dis.reshape(-1, 1),
                            "hamiltonian_J": H.reshape(-1, 1)},
            "model_info": {"dof_names": np.array([DOF_NAMES])},
            "mpc_command": {"force_N": f}}


class Response(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.building = Path(self.dir.name) / "b.toml"
        self.building.write_text(BUILDING)
        self.levels = compare.storey_levels(self.building)

    def tearDown(self):
        self.dir.cleanup()

    def test_levels_by_height(self):
        self.assertEqual(self.levels, [(0.0, [1, 2]), (3.0, [3, 4]), (6.0, [5, 6])])

    def test_figures(self):
        r = compare.response(record(), self.levels, "x")
        a = 1e-3
        s = np.sin(2 * np.pi * np.arange(1000) * 0.01)
        self.assertAlmostEqual(r["rms_top_m"], a * np.sqrt(np.mean(s ** 2)), places=12)  # mean of 1.1 and 0.9
        self.assertAlmostEqual(r["peak_top_m"], a * np.max(np.abs(s)), places=12)
        self.assertAlmostEqual(r["peak_drift_m"], 0.6 * a * np.max(np.abs(s)), places=12)  # storey 2 - storey 1
        self.assertEqual(r["supplied_J"], 99.0)
        self.assertEqual(r["withdrawn_J"], 1800.0)
        self.assertEqual(r["external_J"], 2997.0)
        self.assertEqual(r["peak_force_N"], 8e4)
        self.assertLess(r["balance_rel"], 1e-12)
        self.assertEqual(len(r["top_m"]), 1000)
        # y: no uy DOF anywhere, every level 0
        self.assertEqual(compare.response(record(), self.levels, "y")["rms_top_m"], 0.0)
        # A record without DOF names has no response figures.
        d = record()
        del d["model_info"]
        self.assertEqual(compare.response(d, self.levels), {})

    def test_no_force_when_nothing_was_supplied(self):
        r = compare.response(record(forces=False), self.levels)
        self.assertEqual((r["peak_force_N"], r["supplied_J"], r["withdrawn_J"]), (0.0, 0.0, 0.0))

    def test_a_balance_that_does_not_close(self):
        d = record()
        d["plant_truth"]["hamiltonian_J"][-1] += 30.0  # H(T) 30 J more than the account says
        r = compare.response(d, self.levels)
        H = d["plant_truth"]["hamiltonian_J"]
        self.assertAlmostEqual(r["balance_rel"], 30.0 / max(2997.0, 499.5, float(np.max(H))), places=12)


class ReportAndAssertions(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.root = Path(self.dir.name)
        (self.root / "s.toml").write_text("[scenario]\nname = 's'\n")
        (self.root / "b.toml").write_text(BUILDING)

    def tearDown(self):
        self.dir.cleanup()

    def comparison(self, extra=""):
        p = self.root / "c.toml"
        p.write_text(f"""
[comparison]
name = "c"
scenario = "s.toml"
[[case]]
key = "off"
set = ["forces=zero"]
[[case]]
key = "on"
reference = "off"
[[assert]]
name = "half the RMS"
kind = "reduction_at_least"
case = "on"
metric = "rms_top_m"
value = 0.5
[[assert]]
name = "the issue's goal"
kind = "reduction_at_least"
case = "on"
metric = "peak_drift_m"
value = 0.9
goal = true
[[assert]]
kind = "energy_balance_closes"
case = "on"
value = 1e-6
{extra}
""")
        return compare.load_comparison(p)

    def test_bad_files(self):
        for extra, needle in [
            ('[[assert]]\nkind = "reduction_at_least"\ncase = "off"\nmetric = "rms_top_m"\nvalue = 0.5\n', "has no reference"),
            ('[[assert]]\nkind = "reduction_at_least"\ncase = "on"\nmetric = "rms"\nvalue = 0.5\n', "is not one of"),
            ('[[case]]\nkey = "x"\nreference = "nobody"\n', "is not another case's key"),
            ('[[case]]\nkey = "x"\nscenario = "missing.toml"\n', "does not exist"),
        ]:
            with self.subTest(needle=needle), self.assertRaises(compare.ComparisonError) as e:
                self.comparison(extra)
            self.assertIn(needle, str(e.exception))

    def test_assertions_table_and_html(self):
        cmp = self.comparison()
        levels = compare.storey_levels(self.root / "b.toml")
        resp = {"off": compare.response(record(1e-3), levels), "on": compare.response(record(0.4e-3), levels)}
        acct = {"dissipated_J": 499.5, "remaining_J": 1.0, "initial_J": 0.0}
        closed = {"off": dict(acct, withdrawn_J=0.0), "on": dict(acct, withdrawn_J=1701.0)}
        self.assertAlmostEqual(compare.reduction(cmp, resp, "on", "rms_top_m"), 0.6, places=12)
        worse = dict(resp, on=resp["off"], off=resp["on"])
        self.assertIn("150.0 % MORE", compare.evaluate(cmp, closed, {}, worse)[0]["detail"])
        checks = compare.evaluate(cmp, closed, {}, resp)
        self.assertEqual([c["passed"] for c in checks], [True, False, True])
        self.assertEqual([c["goal"] for c in checks], [False, True, False])
        self.assertIn("60.0 % less (bound 50 % less)", checks[0]["detail"])
        out = self.root / "out"
        (out / "plots").mkdir(parents=True)
        runs = {"off": {"exit": 0, "wall_s": 1.0}, "on": {"exit": 0, "wall_s": 1.0}}
        series = {k: {"t_s": r["t_s"], "withdrawn_J": r["t_s"], "hamiltonian_J": [1.0] * len(r["t_s"])}
                  for k, r in resp.items()}
        names = compare.plots(cmp, series, out, resp)
        self.assertEqual(names, ["energy", "response"])
        md_path = compare.write_report(cmp, out, closed, {}, runs, checks, names, resp)
        md = md_path.read_text()
        self.assertIn("| on | 0.283 (-60.0 %) | 0.400 (-60.0 %) | 0.240 (-60.0 %) | 99.00 | 1800.00 |", md)
        self.assertIn("*goal not met*", md)
        self.assertIn("Result: **PASS**", md)  # a goal not met does not fail the comparison
        self.assertNotIn(str(self.root), md)
        page = (out / "report.html").read_text()
        self.assertIn("<table>", page)
        self.assertIn("<svg", page)
        self.assertNotIn("<img", page)
        self.assertIn("class='verdict pass'", page)
        self.assertIn("<td class='pass'>pass</td>", page)
        self.assertIn('href="on/report.html"', page)
        self.assertNotIn(str(self.root), page)
        # A failed assertion: FAIL coloured.
        checks[0]["passed"] = False
        compare.write_report(cmp, out, closed, {}, runs, checks, names, resp)
        page = (out / "report.html").read_text()
        self.assertIn("<td class='fail'><strong>FAIL</strong></td>", page)
        self.assertIn("class='verdict fail'", page)


if __name__ == "__main__":
    unittest.main()
