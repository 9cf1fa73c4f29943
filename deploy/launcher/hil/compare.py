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

    [[case]]
    key = "ph"                            # unique; DIR/<key>/ holds the run
    name = "closed loop, pH cost"
    set = ["cost=ph"]                     # hil-launch --set overrides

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
"""
from __future__ import annotations

import argparse
import html
import json
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from . import LAUNCHER, ROOT
from . import report as report_mod

ASSERT_KINDS = {"withdraws_more", "fraction_of_open_loop_at_least", "withdrawn_at_least_J"}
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
    cases = []
    for i, k in enumerate(doc.get("case", [])):
        wc = f"{path}: case[{i}]"
        key = _need(k, "key", str, wc)
        if not key or "/" in key or key.startswith("."):
            raise ComparisonError(f"{wc}.key: '{key}' must be a plain folder name")
        sets = k.get("set", [])
        if not isinstance(sets, list) or not all(isinstance(s, str) and "=" in s for s in sets):
            raise ComparisonError(f"{wc}.set: expected a list of \"VAR=VALUE\" strings")
        cases.append({"key": key, "name": k.get("name", key), "set": sets})
    if not cases:
        raise ComparisonError(f"{path}: no [[case]]")
    keys = [k["key"] for k in cases]
    if len(set(keys)) != len(keys):
        raise ComparisonError(f"{path}: case keys must be unique, got {keys}")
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
        else:
            if open_loop is None:
                raise ComparisonError(f"{wa}: needs [comparison] open_loop (the hil-ocp weight)")
            if _need(a, "open_loop_case", str, wa) not in OPEN_LOOP_CASES:
                raise ComparisonError(f"{wa}.open_loop_case: '{a['open_loop_case']}' is not one of "
                                      f"{', '.join(OPEN_LOOP_CASES)}")
            _need(a, "value", float, wa)
        asserts.append(dict(a, name=a.get("name", f"{kind} {a['case']}")))
    return {"path": path, "name": name, "description": c.get("description", ""), "scenario": scenario,
            "open_loop": open_loop, "building": building, "cases": cases, "asserts": asserts}


def open_loop_rows(weight: str, building: str, out: Path, bin_dir: Path) -> dict:
    """hil-ocp's paper study for one weight: {case: {withdrawn_J, ...}}."""
    cmd = [str(bin_dir / "hil-ocp"), "paper", "--weight", weight, "--out", str(out), "--json", "--building", building]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0 or not r.stdout.strip():
        raise RuntimeError(f"hil-ocp failed ({r.returncode}): {r.stderr.strip()[-400:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])[weight]


def evaluate(cmp: dict, closed: dict, open_loop: dict) -> list[dict]:
    out = []
    for a in cmp["asserts"]:
        mine = closed.get(a["case"], {}).get("withdrawn_J")
        ok, detail = False, ""
        if mine is None:
            detail = f"case {a['case']} has no record"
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
        out.append({"name": a["name"], "passed": bool(ok), "detail": detail})
    return out


def plots(cmp: dict, series: dict, out: Path) -> list[str]:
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
    return names


def write_report(cmp: dict, out: Path, closed: dict, open_loop: dict, runs: dict, checks: list[dict],
                 plot_names: list[str]) -> Path:
    lines = [f"# Comparison {cmp['name']}", "", cmp["description"], "",
             f"Scenario: `{cmp['scenario']}`, one run per case (hil-launch --set ...); open-loop rows: "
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
        status = f"{'pass' if run['exit'] == 0 else 'FAIL'} ([report]({c['key']}/report.md), {run['wall_s']:.0f} s)"
        if r:
            lines.append(f"| {c['name']} | {r['withdrawn_J']:.1f} | {r['dissipated_J']:.1f} | {r['remaining_J']:.3g} | "
                         f"{r['initial_J']:.1f} | {pct(r['withdrawn_J'])} | {status} |")
        else:
            lines.append(f"| {c['name']} | - | - | - | - | - | {status} (no record) |")
    lines += ["", "## Plots", ""] + [f"![{n}](plots/{n}.png)" for n in plot_names]
    lines += ["", "## Assertions", "", "| assertion | result | detail |", "|---|---|---|"]
    for c in cmp["cases"]:
        lines.append(f"| run of case {c['key']} passes its scenario's assertions | "
                     f"{'pass' if runs[c['key']]['exit'] == 0 else 'FAIL'} | hil-launch exit {runs[c['key']]['exit']} |")
    for ch in checks:
        lines.append(f"| {ch['name']} | {'pass' if ch['passed'] else 'FAIL'} | {ch['detail']} |")
    md = "\n".join(lines) + "\n"
    (out / "report.md").write_text(md)
    body = html.escape(md)
    (out / "report.html").write_text(
        f"<!doctype html><meta charset=utf-8><title>{html.escape(cmp['name'])}</title>"
        "<body style='font-family:sans-serif'>" + "".join(
            f"<img src='plots/{n}.svg' style='max-width:100%'>" for n in plot_names) + f"<pre>{body}</pre>")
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
    closed, runs, series = {}, {}, {}
    for i, c in enumerate(cmp["cases"]):
        print(f"[hil-compare] {cmp['name']}: case {i + 1}/{len(cmp['cases'])} {c['key']} ({' '.join(c['set'])})",
              file=sys.stderr)
        cmd = [sys.executable, str(LAUNCHER), str(cmp["scenario"]),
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
        print(f"[hil-compare] {c['key']}: exit {rc}, withdrawn "
              f"{acct.get('withdrawn_J', float('nan')):.1f} J in {runs[c['key']]['wall_s']:.0f} s", file=sys.stderr)
    checks = evaluate(cmp, closed, open_loop)
    plot_names = plots(cmp, series, out) if series else []
    path = write_report(cmp, out, closed, open_loop, runs, checks, plot_names)
    (out / "comparison.json").write_text(json.dumps(
        {"open_loop": open_loop, "closed_loop": closed, "runs": runs, "assertions": checks}, indent=2))
    ok = all(r["exit"] == 0 for r in runs.values()) and all(c["passed"] for c in checks) and (
        not cmp["open_loop"] or bool(open_loop))
    for ch in checks:
        if not ch["passed"]:
            print(f"hil-compare: FAIL {ch['name']}: {ch['detail']}", file=sys.stderr)
    print(f"hil-compare: {cmp['name']}: {'PASS' if ok else 'FAIL'}", file=sys.stderr)
    print(path)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
