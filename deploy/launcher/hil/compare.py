"""hil-compare COMPARISON.toml --out DIR: one scenario run once per case, the cases' energy side by side.

A comparison file names a scenario (deploy/scenarios/*.toml), its cases (each a set of `--set VAR=VALUE`
overrides for hil-launch) and, optionally, the open-loop optima to compare with (hil-ocp's paper study on
the same building). Each case runs through hil-launch into DIR/<case key>/ (its own record, logs, report and
assertions). Then DIR/report.md and DIR/report.html get the energy table (open-loop rows from hil-ocp,
closed-loop rows from the records), plots of the withdrawn energy and the Hamiltonian over time for every
case, and the comparison's own assertions with pass/fail. Exit status: 0 when every case's run and every
assertion passed, 1 otherwise, 2 for a bad comparison file. The last line printed is the report's path.

    deploy/hil-compare deploy/scenarios/paper-comparison.toml --out out/paper-comparison

Format (errors name the file, the key and what is wrong):

    [comparison]
    name = "paper-comparison"
    description = "..."
    scenario = "ideal-estimator.toml"     # relative to this file's folder (or absolute)
    open_loop = "hamiltonian"             # optional: hil-ocp paper --weight W --json gives the open-loop rows
    building = "../buildings/paper-6storey.toml"   # for hil-ocp (relative to this file; default the paper tower)

    response_direction = "x"              # optional: the direction of the response figures (x | y)

    [[case]]
    key = "ph"                            # unique; DIR/<key>/ holds the run
    name = "closed loop, pH cost"
    set = ["cost=ph"]                     # hil-launch --set overrides
    scenario = "other.toml"               # optional: this case's scenario instead of [comparison] scenario
    reference = "uncontrolled"            # optional: the case its response reductions are relative to

    [[assert]]
    name = "the pH cost withdraws the most"
    kind = "withdraws_more"               # case withdraws more than every case of `than`
    case = "ph"
    than = ["lq_mu_1e-6", "lq_mu_1e-8"]

    [[assert]]
    kind = "fraction_of_open_loop_at_least"   # case's withdrawn energy >= value x hil-ocp's case `open_loop_case`
    case = "ph"
    open_loop_case = "ph"                 # uncontrolled | lq_mu_1e-6 | lq_mu_1e-8 | ph
    value = 0.8

    [[assert]]
    kind = "withdrawn_at_least_J"         # case's withdrawn energy >= value
    case = "lq_mu_1e-6"
    value = 100.0

    [[assert]]
    kind = "reduction_at_least"           # 1 - metric(case) / metric(case's reference) >= value
    case = "wind_ph"
    metric = "rms_top_m"                  # rms_top_m | peak_top_m | peak_drift_m
    value = 0.5
    goal = true                           # optional: reported (goal met / not met), does not fail the comparison

    [[assert]]
    kind = "energy_balance_closes"        # |H(0) + external + supplied - dissipated - H(T)| <= value x scale,
    case = "wind_ph"                      # scale = max(H(0), |external|, dissipated, max H): runs from rest too
    value = 1e-6

Response figures (every case, from its record; `response()`): the truth state's displacements along
response_direction at every storey level of the building (the scenario's `building` variable: node
coordinates; a level's displacement is the mean over its nodes with that DOF, the ground level's is 0):
RMS and peak of the top level's, the peak interstorey drift (difference of consecutive levels), the energy the
actuators supplied and withdrew (the positive and negative increments of int u^T y per control period), the
external work of the loads, the peak applied force (mpc/command's |f|; none when the supplied energy stayed
exactly 0, as with plant_sim --forces zero) and the energy balance residual.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from . import LAUNCHER, ROOT
from . import report as report_mod

ASSERT_KINDS = {"withdraws_more", "fraction_of_open_loop_at_least", "withdrawn_at_least_J", "reduction_at_least",
                "energy_balance_closes"}
RESPONSE_METRICS = ("rms_top_m", "peak_top_m", "peak_drift_m")
OPEN_LOOP_CASES = ("uncontrolled", "lq_mu_1e-6", "lq_mu_1e-8", "ph")
OPEN_LOOP_NAMES = {"uncontrolled": "uncontrolled", "lq_mu_1e-6": "open-loop optimum, quadratic mu = 1e-6",
                   "lq_mu_1e-8": "open-loop optimum, quadratic mu = 1e-8", "ph": "open-loop optimum, pH cost"}


class ComparisonError(Exception):
    """A bad comparison file: says which file, which key and what is wrong."""


def _need(table: dict, key: str, kind, where: str):
    if key not in table:
        raise ComparisonError(f"{where}.{key}: missing")
    v = table[key]
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        v = float(v)
    if not isinstance(v, kind) or (kind is float and isinstance(v, bool)):
        raise ComparisonError(f"{where}.{key}: expected {kind.__name__}, got {type(v).__name__} ({v!r})")
    return v


def load_comparison(path: Path) -> dict:
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as e:
        raise ComparisonError(f"{path}: cannot read ({e.strerror})")
    except tomllib.TOMLDecodeError as e:
        raise ComparisonError(f"{path}: not valid TOML: {e}")
    unknown = set(doc) - {"comparison", "case", "assert"}
    if unknown:
        raise ComparisonError(f"{path}: unknown table(s) {', '.join(sorted(unknown))} (known: comparison, case, assert)")
    c = _need(doc, "comparison", dict, str(path))
    w = f"{path}: [comparison]"
    name = _need(c, "name", str, w)
    scenario = Path(_need(c, "scenario", str, w))
    if not scenario.is_absolute():
        scenario = path.resolve().parent / scenario
    if not scenario.exists():
        raise ComparisonError(f"{w}.scenario: {scenario} does not exist")
    open_loop = c.get("open_loop")
    if open_loop is not None and open_loop not in ("hamiltonian", "top-storey"):
        raise ComparisonError(f"{w}.open_loop: '{open_loop}' is not hamiltonian or top-storey")
    building = Path(c.get("building", str(ROOT / "deploy/buildings/paper-6storey.toml")))
    if not building.is_absolute():
        building = path.resolve().parent / building
    if open_loop is not None and not building.exists():
        raise ComparisonError(f"{w}.building: {building} does not exist")
    direction = c.get("response_direction", "x")
    if direction not in ("x", "y"):
        raise ComparisonError(f"{w}.response_direction: '{direction}' is not x or y")
    cases = []
    for i, k in enumerate(doc.get("case", [])):
        wc = f"{path}: case[{i}]"
        key = _need(k, "key", str, wc)
        if not key or "/" in key or key.startswith("."):
            raise ComparisonError(f"{wc}.key: '{key}' must be a plain folder name")
        sets = k.get("set", [])
        if not isinstance(sets, list) or not all(isinstance(s, str) and "=" in s for s in sets):
            raise ComparisonError(f"{wc}.set: expected a list of \"VAR=VALUE\" strings")
        case_scenario = scenario
        if "scenario" in k:
            case_scenario = Path(_need(k, "scenario", str, wc))
            if not case_scenario.is_absolute():
                case_scenario = path.resolve().parent / case_scenario
            if not case_scenario.exists():
                raise ComparisonError(f"{wc}.scenario: {case_scenario} does not exist")
        reference = k.get("reference")
        if reference is not None and not isinstance(reference, str):
            raise ComparisonError(f"{wc}.reference: expected a case key, got {reference!r}")
        cases.append({"key": key, "name": k.get("name", key), "set": sets, "scenario": case_scenario,
                      "reference": reference})
    if not cases:
        raise ComparisonError(f"{path}: no [[case]]")
    keys = [k["key"] for k in cases]
    if len(set(keys)) != len(keys):
        raise ComparisonError(f"{path}: case keys must be unique, got {keys}")
    for i, k in enumerate(cases):
        if k["reference"] is not None and (k["reference"] not in keys or k["reference"] == k["key"]):
            raise ComparisonError(f"{path}: case[{i}].reference: '{k['reference']}' is not another case's key "
                                  f"({', '.join(keys)})")
    asserts = []
    for i, a in enumerate(doc.get("assert", [])):
        wa = f"{path}: assert[{i}]"
        kind = _need(a, "kind", str, wa)
        if kind not in ASSERT_KINDS:
            raise ComparisonError(f"{wa}.kind: unknown '{kind}' (known: {', '.join(sorted(ASSERT_KINDS))})")
        if _need(a, "case", str, wa) not in keys:
            raise ComparisonError(f"{wa}.case: '{a['case']}' is not a case key ({', '.join(keys)})")
        if kind == "withdraws_more":
            than = _need(a, "than", list, wa)
            bad = [t for t in than if t not in keys]
            if bad or not than:
                raise ComparisonError(f"{wa}.than: {bad or 'empty'}: expected case keys ({', '.join(keys)})")
        elif kind == "withdrawn_at_least_J":
            _need(a, "value", float, wa)
        elif kind == "reduction_at_least":
            if _need(a, "metric", str, wa) not in RESPONSE_METRICS:
                raise ComparisonError(f"{wa}.metric: '{a['metric']}' is not one of {', '.join(RESPONSE_METRICS)}")
            _need(a, "value", float, wa)
            if next(k for k in cases if k["key"] == a["case"])["reference"] is None:
                raise ComparisonError(f"{wa}.case: case '{a['case']}' has no reference (the case it is reduced from)")
        elif kind == "energy_balance_closes":
            _need(a, "value", float, wa)
        else:
            if open_loop is None:
                raise ComparisonError(f"{wa}: needs [comparison] open_loop (the hil-ocp weight)")
            if _need(a, "open_loop_case", str, wa) not in OPEN_LOOP_CASES:
                raise ComparisonError(f"{wa}.open_loop_case: '{a['open_loop_case']}' is not one of "
                                      f"{', '.join(OPEN_LOOP_CASES)}")
            _need(a, "value", float, wa)
        if not isinstance(a.get("goal", False), bool):
            raise ComparisonError(f"{wa}.goal: expected true or false")
        asserts.append(dict(a, name=a.get("name", f"{kind} {a['case']}")))
    return {"path": path, "name": name, "description": c.get("description", ""), "scenario": scenario,
            "open_loop": open_loop, "building": building, "cases": cases, "asserts": asserts,
            "direction": direction}


def open_loop_rows(weight: str, building: str, out: Path, bin_dir: Path) -> dict:
    """hil-ocp's paper study for one weight: {case: {withdrawn_J, ...}}."""
    cmd = [str(bin_dir / "hil-ocp"), "paper", "--weight", weight, "--out", str(out), "--json", "--building", building]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0 or not r.stdout.strip():
        raise RuntimeError(f"hil-ocp failed ({r.returncode}): {r.stderr.strip()[-400:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])[weight]


def case_building(case: dict, root: Path = ROOT) -> Path | None:
    """The building file of a case: its scenario's variable `building` with the case's --set overrides."""
    from .scenario import ScenarioError, apply_overrides, load_scenario, resolve_variables
    try:
        sc = load_scenario(Path(case["scenario"]))
        apply_overrides(sc, case["set"])
        v = resolve_variables({**sc.variables, "root": str(root), "out": "", "bin": ""})
    except (ScenarioError, OSError, ValueError):
        return None
    return Path(v["building"]) if v.get("building") else None


def storey_levels(building: Path) -> list[tuple[float, list[int]]]:
    """[(height z in m, node ids)] of the building file's nodes, one entry per distinct z (1 mm), lowest first."""
    doc = tomllib.loads(Path(building).read_text())
    levels: dict[int, list[int]] = {}
    for n in doc.get("node", []):
        levels.setdefault(round(float(n["xyz_m"][2]) * 1000), []).append(int(n["id"]))
    return [(z / 1000.0, ids) for z, ids in sorted(levels.items())]


def response(data: dict, levels: list[tuple[float, list[int]]], direction: str = "x") -> dict:
    """The response figures of one record (the module docstring): {rms_top_m, peak_top_m, peak_drift_m,
    supplied_J, withdrawn_J, external_J, peak_force_N, balance_rel, t_s, top_m}; {} without the truth state or
    the DOF names (model_info/dof_names, which hil-recorder writes from the scenario's building)."""
    tr = data.get("plant_truth")
    mi = data.get("model_info") or {}
    names = report_mod._text_list(mi.get("dof_names"))
    if not tr or not names or "x" not in tr:
        return {}
    x = np.asarray(tr["x"], dtype=float)
    n_dof = len(names)
    if x.ndim != 2 or x.shape[1] != 2 * n_dof:
        return {}
    q = x[:, n_dof:]
    index = {nm: i for i, nm in enumerate(names)}
    comp = "u" + direction
    disp = []  # per level: mean displacement over its nodes with the DOF (the ground level: 0 where fixed)
    for _, ids in levels:
        cols = [index[f"node {i} {comp}"] for i in ids if f"node {i} {comp}" in index]
        disp.append(q[:, cols].mean(axis=1) if cols else np.zeros(q.shape[0]))
    if len(disp) < 2:
        return {}
    top = disp[-1]
    drift = np.max([np.max(np.abs(disp[k] - disp[k - 1])) for k in range(1, len(disp))])
    sup = report_mod._col(tr, "supplied_J")
    steps = np.diff(np.concatenate([[0.0], sup]))
    H = report_mod._col(tr, "hamiltonian_J")
    ext = report_mod._col(tr, "external_J")
    dis = report_mod._col(tr, "dissipated_J")
    residual = H[0] + (ext[-1] if ext.size else 0.0) + sup[-1] - dis[-1] - H[-1]
    scale = max(H[0], abs(ext[-1]) if ext.size else 0.0, dis[-1], H.max())
    f = np.asarray((data.get("mpc_command") or {}).get("force_N", np.zeros((0, 0))), dtype=float)
    applied = bool(np.any(sup != 0.0))
    return {"rms_top_m": float(np.sqrt(np.mean(top ** 2))), "peak_top_m": float(np.max(np.abs(top))),
            "peak_drift_m": float(drift), "supplied_J": float(steps[steps > 0].sum()),
            "withdrawn_J": float(max(0.0, -steps[steps < 0].sum())), "external_J": float(ext[-1]) if ext.size else 0.0,
            "peak_force_N": float(np.nanmax(np.abs(f))) if applied and f.size else 0.0,
            "balance_rel": float(abs(residual) / scale) if scale > 0 else 0.0,
            "t_s": report_mod._col(tr, "t_s").tolist(), "top_m": top.tolist()}


def reduction(cmp: dict, resp: dict, key: str, metric: str) -> float | None:
    """1 - metric(case) / metric(its reference case), None when either is missing."""
    case = next(c for c in cmp["cases"] if c["key"] == key)
    mine, ref = resp.get(key, {}).get(metric), resp.get(case["reference"] or "", {}).get(metric)
    if mine is None or not ref:
        return None
    return 1.0 - mine / ref


def evaluate(cmp: dict, closed: dict, open_loop: dict, resp: dict | None = None) -> list[dict]:
    out = []
    resp = resp or {}
    for a in cmp["asserts"]:
        mine = closed.get(a["case"], {}).get("withdrawn_J")
        ok, detail = False, ""
        if mine is None:
            detail = f"case {a['case']} has no record"
        elif a["kind"] == "reduction_at_least":
            r = reduction(cmp, resp, a["case"], a["metric"])
            ref = next(c for c in cmp["cases"] if c["key"] == a["case"])["reference"]
            if r is None:
                detail = f"no {a['metric']} of {a['case']} or of its reference {ref}"
            else:
                ok = r >= a["value"]
                change = f"{100 * r:.1f} % less" if r >= 0 else f"{-100 * r:.1f} % MORE"
                detail = (f"{a['metric']} {1e3 * resp[a['case']][a['metric']]:.3f} mm against {ref} "
                          f"{1e3 * resp[ref][a['metric']]:.3f} mm: {change} (bound {100 * a['value']:.0f} % less)")
        elif a["kind"] == "energy_balance_closes":
            b = resp.get(a["case"], {}).get("balance_rel")
            if b is None:
                detail = f"case {a['case']} has no response figures"
            else:
                ok = b <= a["value"]
                detail = f"|residual| / energy scale = {b:.2e} (bound {a['value']:.0e})"
        elif a["kind"] == "withdraws_more":
            others = {t: closed.get(t, {}).get("withdrawn_J") for t in a["than"]}
            missing = [t for t, v in others.items() if v is None]
            ok = not missing and all(mine > v for v in others.values())
            detail = f"{a['case']} {mine:.1f} J against " + ", ".join(
                f"{t} {v:.1f} J" if v is not None else f"{t} (no record)" for t, v in others.items())
        elif a["kind"] == "withdrawn_at_least_J":
            ok = mine >= a["value"]
            detail = f"{a['case']} {mine:.1f} J (bound {a['value']:.1f} J)"
        else:
            ref = open_loop.get(a["open_loop_case"], {}).get("withdrawn_J")
            if ref is None:
                detail = f"no open-loop row {a['open_loop_case']}"
            else:
                frac = mine / ref if ref else float("inf")
                ok = frac >= a["value"]
                detail = (f"{a['case']} {mine:.1f} J = {100 * frac:.1f} % of the open-loop {a['open_loop_case']} "
                          f"{ref:.1f} J (bound {100 * a['value']:.0f} %)")
        out.append({"name": a["name"], "passed": bool(ok), "detail": detail, "goal": bool(a.get("goal", False))})
    return out


def plots(cmp: dict, series: dict, out: Path, resp: dict | None = None) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    (out / "plots").mkdir(exist_ok=True)
    names = []
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    for c in cmp["cases"]:
        s = series.get(c["key"])
        if s is None:
            continue
        a1.plot(s["t_s"], s["withdrawn_J"], label=c["name"])
        a2.semilogy(s["t_s"], [max(h, 1e-12) for h in s["hamiltonian_J"]], label=c["name"])
    a1.set(xlabel="t [s]", ylabel="withdrawn energy -int u^T y dt [J]", title="Withdrawn energy")
    a2.set(xlabel="t [s]", ylabel="H(x(t)) [J]", title="Hamiltonian")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(out / "plots" / f"energy.{ext}")
    plt.close(fig)
    names.append("energy")
    groups = {}  # the top displacement of every case, one panel per scenario
    for c in cmp["cases"]:
        if (resp or {}).get(c["key"], {}).get("t_s"):
            groups.setdefault(Path(c["scenario"]).stem, []).append(c)
    if groups:
        fig, axes = plt.subplots(len(groups), 1, figsize=(11, 3.2 * len(groups)), squeeze=False)
        for ax, (stem, cases) in zip(axes[:, 0], groups.items()):
            for c in cases:
                r = resp[c["key"]]
                ax.plot(r["t_s"], [1e3 * v for v in r["top_m"]], label=c["name"], lw=0.8)
            ax.set(xlabel="t [s]", ylabel=f"top u{cmp['direction']} [mm]", title=f"Top displacement: {stem}")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        fig.tight_layout()
        for ext in ("png", "svg"):
            fig.savefig(out / "plots" / f"response.{ext}")
        plt.close(fig)
        names.append("response")
    return names


def write_report(cmp: dict, out: Path, closed: dict, open_loop: dict, runs: dict, checks: list[dict],
                 plot_names: list[str], resp: dict | None = None) -> Path:
    resp = resp or {}
    strict = [c for c in checks if not c.get("goal")]
    passed = all(r["exit"] == 0 for r in runs.values()) and all(c["passed"] for c in strict)
    def shown(p):  # relative: to the project for a shipped scenario, else to the report's folder
        p = Path(p).resolve()
        return str(p.relative_to(ROOT.resolve())) if p.is_relative_to(ROOT.resolve()) else report_mod.relative(p, out)
    scenarios = sorted({shown(c["scenario"]) for c in cmp["cases"]})
    lines = [f"# Comparison {cmp['name']}", "", cmp["description"], "",
             f"Result: **{'PASS' if passed else 'FAIL'}**", "",
             f"Scenario{'s' if len(scenarios) > 1 else ''}: " + ", ".join(f"`{x}`" for x in scenarios)
             + ", one run per case (hil-launch --set ...); open-loop rows: "
             + (f"`hil-ocp paper --weight {cmp['open_loop']}`" if cmp["open_loop"] else "none"), "",
             "## Energy", "",
             "| case | withdrawn J | dissipated J | remaining H(T) J | initial J | % of open-loop pH optimum | run |",
             "|---|---|---|---|---|---|---|"]
    ref = open_loop.get("ph", {}).get("withdrawn_J")

    def pct(w):
        return f"{100 * w / ref:.1f} %" if ref else "-"
    for key in OPEN_LOOP_CASES:
        r = open_loop.get(key)
        if r:
            lines.append(f"| {OPEN_LOOP_NAMES[key]} | {r['withdrawn_J']:.1f} | {r['dissipated_J']:.1f} | "
                         f"{r['remaining_J']:.3g} | {r['initial_J']:.1f} | {pct(r['withdrawn_J'])} | hil-ocp |")
    for c in cmp["cases"]:
        r, run = closed.get(c["key"]), runs[c["key"]]
        status = f"{'pass' if run['exit'] == 0 else '**FAIL**'} ([report]({c['key']}/report.md), {run['wall_s']:.0f} s)"
        if r:
            lines.append(f"| {c['name']} | {r['withdrawn_J']:.1f} | {r['dissipated_J']:.1f} | {r['remaining_J']:.3g} | "
                         f"{r['initial_J']:.1f} | {pct(r['withdrawn_J'])} | {status} |")
        else:
            lines.append(f"| {c['name']} | - | - | - | - | - | {status} (no record) |")
    if resp:
        lines += ["", f"## Response (u{cmp['direction']})", "",
                  "Reductions in parentheses: against the case's reference. Supplied and withdrawn: the positive and "
                  "negative parts of the actuators' int u^T y; external: the loads' work.", "",
                  "| case | RMS top mm | peak top mm | peak interstorey drift mm | supplied J | withdrawn J | "
                  "external J | peak force kN | balance residual |", "|---|---|---|---|---|---|---|---|---|"]

        def fig(key, metric):  # the figure in mm, and its change against the reference (-: a reduction)
            r = reduction(cmp, resp, key, metric)
            return f"{1e3 * resp[key][metric]:.3f}" + (f" ({-100 * r:+.1f} %)" if r is not None else "")
        for c in cmp["cases"]:
            r = resp.get(c["key"])
            if not r:
                lines.append(f"| {c['name']} | - | - | - | - | - | - | - | - |")
                continue
            lines.append(f"| {c['name']} | {fig(c['key'], 'rms_top_m')} | {fig(c['key'], 'peak_top_m')} | "
                         f"{fig(c['key'], 'peak_drift_m')} | {r['supplied_J']:.2f} | {r['withdrawn_J']:.2f} | "
                         f"{r['external_J']:.2f} | {r['peak_force_N'] / 1e3:.2f} | {r['balance_rel']:.1e} |")
    lines += ["", "## Plots", ""] + [f"![{n}](plots/{n}.png)" for n in plot_names]
    lines += ["", "## Assertions", "", "| assertion | result | detail |", "|---|---|---|"]
    for c in cmp["cases"]:
        lines.append(f"| run of case {c['key']} passes its scenario's assertions | "
                     f"{'pass' if runs[c['key']]['exit'] == 0 else '**FAIL**'} | hil-launch exit {runs[c['key']]['exit']} |")
    for ch in checks:
        result = ("goal met" if ch["passed"] else "*goal not met*") if ch.get("goal") else (
            "pass" if ch["passed"] else "**FAIL**")
        lines.append(f"| {report_mod._cell(ch['name'])} | {result} | {report_mod._cell(ch['detail'])} |")
    md = report_mod.relative_text("\n".join(lines) + "\n", out)
    (out / "report.md").write_text(md)
    # Self-contained like the run report (report.py): rendered Markdown, plots inlined as SVG, pass/fail
    # coloured; the links to the cases' reports go to their HTML.
    page = report_mod._html(cmp["name"], md, passed, out)
    page = re.sub(r'href="([^"/]+)/report\.md"', r'href="\1/report.html"', page)
    (out / "report.html").write_text(page)
    return out / "report.md"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="hil-compare", description=__doc__.splitlines()[0])
    ap.add_argument("comparison", type=Path, help="comparison file (TOML)")
    ap.add_argument("--out", type=Path, required=True, help="output directory")
    ap.add_argument("--bin", type=Path, default=Path(os.environ.get("HIL_BIN_DIR", ROOT / "build/bin")),
                    help="directory of the executables (default build/bin)")
    args = ap.parse_args(argv)
    try:
        cmp = load_comparison(args.comparison)
    except ComparisonError as e:
        print(f"hil-compare: {e}", file=sys.stderr)
        return 2
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    open_loop = {}
    if cmp["open_loop"]:
        print(f"[hil-compare] {cmp['name']}: open-loop study (hil-ocp paper --weight {cmp['open_loop']})",
              file=sys.stderr)
        try:
            open_loop = open_loop_rows(cmp["open_loop"], str(cmp["building"]), out / "open-loop", args.bin.resolve())
        except (RuntimeError, OSError, ValueError) as e:
            print(f"hil-compare: {e}", file=sys.stderr)
    closed, runs, series, resp = {}, {}, {}, {}
    for i, c in enumerate(cmp["cases"]):
        print(f"[hil-compare] {cmp['name']}: case {i + 1}/{len(cmp['cases'])} {c['key']} ({' '.join(c['set'])})",
              file=sys.stderr)
        cmd = [sys.executable, str(LAUNCHER), str(c["scenario"]),
               "--out", str(out / c["key"]), "--bin", str(args.bin.resolve())]
        for s in c["set"]:
            cmd += ["--set", s]
        t0 = time.monotonic()
        rc = subprocess.call(cmd, stdout=subprocess.DEVNULL)
        runs[c["key"]] = {"exit": rc, "wall_s": time.monotonic() - t0}
        data = report_mod._load(out / c["key"] / "record.h5")
        acct = report_mod.energy_account(data)
        if acct:
            closed[c["key"]] = acct
            tr = data["plant_truth"]
            series[c["key"]] = {"t_s": list(report_mod._col(tr, "t_s")),
                                "withdrawn_J": list(-report_mod._col(tr, "supplied_J")),
                                "hamiltonian_J": list(report_mod._col(tr, "hamiltonian_J"))}
        building = case_building(c)
        if building is not None and building.is_file() and data:
            r = response(data, storey_levels(building), cmp["direction"])
            if r:
                resp[c["key"]] = r
        print(f"[hil-compare] {c['key']}: exit {rc}, withdrawn "
              f"{acct.get('withdrawn_J', float('nan')):.1f} J in {runs[c['key']]['wall_s']:.0f} s", file=sys.stderr)
    checks = evaluate(cmp, closed, open_loop, resp)
    plot_names = plots(cmp, series, out, resp) if series else []
    path = write_report(cmp, out, closed, open_loop, runs, checks, plot_names, resp)
    figures = {k: {m: v for m, v in r.items() if m not in ("t_s", "top_m")} for k, r in resp.items()}
    (out / "comparison.json").write_text(json.dumps(
        {"open_loop": open_loop, "closed_loop": closed, "response": figures, "runs": runs, "assertions": checks},
        indent=2))
    ok = all(r["exit"] == 0 for r in runs.values()) and all(c["passed"] for c in checks if not c.get("goal")) and (
        not cmp["open_loop"] or bool(open_loop))
    for ch in checks:
        if not ch["passed"]:
            print(f"hil-compare: {'goal not met' if ch.get('goal') else 'FAIL'} {ch['name']}: {ch['detail']}",
                  file=sys.stderr)
    print(f"hil-compare: {cmp['name']}: {'PASS' if ok else 'FAIL'}", file=sys.stderr)
    print(path)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
