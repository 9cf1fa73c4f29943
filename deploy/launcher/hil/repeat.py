"""hil-repeat SCENARIO --runs N --out DIR: one scenario run N times, each assertion's pass count over the runs.

For a claim such as "its assertions hold in at least 19 of 20 runs on this machine" (issue 15, the main job in
real time): each run goes through hil-launch into DIR/run-01 ... DIR/run-NN (its own record, logs, report and
assertions.json), one after the other. Then DIR/repeat.md (and repeat.json) hold a table of every assertion
with the runs it passed in (strict ones and goals apart), a table of the runs (exit status, strict assertions
passed, goals met, wall time) and the count of runs in which every strict assertion held. Exit status: 0 when at
least --need runs (default: all) passed every strict assertion, 1 otherwise, 2 for bad arguments. The last line
printed is the path of repeat.md.

    deploy/hil-repeat deploy/scenarios/can-estimator-realtime.toml --runs 20 --need 19 --out out/repeat
    deploy/hil-repeat deploy/scenarios/can-estimator.toml --runs 3 --out out/r --set duration_s=0.5

A run whose assertions.json is missing (hil-launch failed before its report: exit 2, or it was killed) counts as
failed in every assertion.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from . import LAUNCHER, ROOT


def run_once(scenario: Path, out: Path, bin_dir: Path, sets: list[str]) -> dict:
    """One hil-launch run into out; its exit status, wall time and assertions (name, goal, passed, detail)."""
    cmd = [sys.executable, str(LAUNCHER), str(scenario), "--out", str(out), "--bin", str(bin_dir)]
    for s in sets:
        cmd += ["--set", s]
    (out / "assertions.json").unlink(missing_ok=True)  # an earlier run's into the same DIR must not count
    t0 = time.monotonic()
    rc = subprocess.call(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.monotonic() - t0
    try:
        checks = json.loads((out / "assertions.json").read_text())
    except (OSError, ValueError):
        checks = None
    return {"exit": rc, "wall_s": wall, "assertions": checks}


def summarise(runs: list[dict]) -> dict:
    """Per assertion (in the order of their first appearance) the runs it passed in; per run its strict and goal
    counts; the runs in which every strict assertion held (and hil-launch exited 0)."""
    names: dict[str, dict] = {}
    for r in runs:
        for c in r["assertions"] or []:
            names.setdefault(c["name"], {"goal": bool(c.get("goal")), "passed": 0, "failed_details": []})
    for r in runs:
        seen = {c["name"]: c for c in (r["assertions"] or [])}
        strict_ok = strict_n = goals_ok = goals_n = 0
        for name, a in names.items():
            c = seen.get(name)
            ok = bool(c and c["passed"])
            if ok:
                a["passed"] += 1
            elif c and len(a["failed_details"]) < 3:
                a["failed_details"].append(c.get("detail", ""))
            if a["goal"]:
                goals_n += 1
                goals_ok += ok
            else:
                strict_n += 1
                strict_ok += ok
        r["strict"] = [strict_ok, strict_n]
        r["goals"] = [goals_ok, goals_n]
        r["passed"] = r["exit"] == 0 and r["assertions"] is not None and strict_ok == strict_n
    return {"assertions": names, "passed_runs": sum(r["passed"] for r in runs), "runs": len(runs)}


def write_report(scenario: Path, sets: list[str], runs: list[dict], summary: dict, need: int, out: Path) -> Path:
    n = len(runs)
    ok = summary["passed_runs"] >= need
    walls = sorted(r["wall_s"] for r in runs)
    lines = [f"# hil-repeat: {scenario.name}, {n} runs", "",
             f"**{'PASS' if ok else 'FAIL'}**: every strict assertion held in **{summary['passed_runs']} of {n}** runs "
             f"(needed: {need}). Scenario `{scenario}`" + (f", `--set {' '.join(sets)}`" if sets else "") +
             f"; wall time per run median {walls[n // 2]:.1f} s, max {walls[-1]:.1f} s.", "",
             "| assertion | kind | runs passed | first failures |", "|---|---|---|---|"]
    for name, a in summary["assertions"].items():
        details = "; ".join(d.replace("|", "/")[:160] for d in a["failed_details"])
        lines.append(f"| {name.replace('|', '/')} | {'goal' if a['goal'] else 'strict'} | {a['passed']} of {n} | {details} |")
    lines += ["", "| run | hil-launch exit | strict passed | goals met | wall s | report |", "|---|---|---|---|---|---|"]
    for i, r in enumerate(runs, 1):
        s, g = r["strict"], r["goals"]
        lines.append(f"| {i} | {r['exit']} | {s[0]}/{s[1]} | {g[0]}/{g[1]} | {r['wall_s']:.1f} | "
                     f"[run-{i:02d}](run-{i:02d}/report.md) |")
    path = out / "repeat.md"
    path.write_text("\n".join(lines) + "\n")
    (out / "repeat.json").write_text(json.dumps({"scenario": str(scenario), "set": sets, "need": need,
                                                 "passed_runs": summary["passed_runs"], "runs": runs,
                                                 "assertions": summary["assertions"]}, indent=2))
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="hil-repeat", description=__doc__.splitlines()[0])
    ap.add_argument("scenario", type=Path, help="scenario file (TOML)")
    ap.add_argument("--runs", type=int, required=True, help="how many runs (1 to 1000)")
    ap.add_argument("--need", type=int, help="runs that must pass every strict assertion (default: all)")
    ap.add_argument("--out", type=Path, required=True, help="output directory")
    ap.add_argument("--set", action="append", default=[], metavar="VAR=VALUE", help="hil-launch --set, repeatable")
    ap.add_argument("--bin", type=Path, default=Path(os.environ.get("HIL_BIN_DIR", ROOT / "build/bin")),
                    help="directory of the executables (default build/bin)")
    args = ap.parse_args(argv)
    need = args.runs if args.need is None else args.need
    if not 1 <= args.runs <= 1000:
        print(f"hil-repeat: --runs {args.runs}: expected 1 to 1000", file=sys.stderr)
        return 2
    if not 0 <= need <= args.runs:
        print(f"hil-repeat: --need {need}: expected 0 to --runs ({args.runs})", file=sys.stderr)
        return 2
    if not args.scenario.is_file():
        print(f"hil-repeat: {args.scenario}: no such scenario file", file=sys.stderr)
        return 2
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for i in range(1, args.runs + 1):
        r = run_once(args.scenario.resolve(), out / f"run-{i:02d}", args.bin.resolve(), args.set)
        runs.append(r)
        summary = summarise(runs)
        s, g = r["strict"], r["goals"]
        print(f"[hil-repeat] run {i}/{args.runs}: {'PASS' if r['passed'] else 'FAIL'} (exit {r['exit']}, "
              f"{s[0]}/{s[1]} strict, goals {g[0]}/{g[1]}) in {r['wall_s']:.1f} s | "
              f"{summary['passed_runs']} of {i} passed so far", file=sys.stderr)
    summary = summarise(runs)
    path = write_report(args.scenario, args.set, runs, summary, need, out)
    ok = summary["passed_runs"] >= need
    print(f"hil-repeat: {args.scenario.name}: {'PASS' if ok else 'FAIL'} "
          f"({summary['passed_runs']} of {args.runs} runs passed every strict assertion; needed {need})", file=sys.stderr)
    print(path)
    return 0 if ok else 1
