#!/usr/bin/python3
"""Draws bench_scaling's JSON (deploy/scaling/bench_scaling.cpp) as a log-log plot of every figure over the
storeys, with its fitted power law (least squares on log-log, the exponent bench_scaling prints), and prints
the Markdown table of docs/scaling.md.

    build/bin/bench_scaling --json out/scaling.json
    /usr/bin/python3 deploy/scaling/plot_scaling.py out/scaling.json docs/scaling.svg > table.md

Needs numpy and matplotlib (/usr/bin/python3 has them; deploy/packages.txt)."""
import json
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def fit(x, y):
    """Slope and intercept of log y over log x on the finite positive points, or None."""
    pts = [(math.log(a), math.log(b)) for a, b in zip(x, y) if b is not None and b > 0]
    if len(pts) < 2:
        return None
    lx, ly = np.array(pts).T
    slope, intercept = np.polyfit(lx, ly, 1)
    return slope, intercept


def fmt(v):
    if v is None:
        return "-"
    a = abs(v)
    return f"{v:.0f}" if a >= 100 else f"{v:.1f}" if a >= 10 else f"{v:.2f}" if a >= 1 else f"{v:.3g}"


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: plot_scaling.py SCALING.json OUT.svg|OUT.png")
    with open(sys.argv[1]) as f:
        data = json.loads(f.read().strip().splitlines()[-1])
    storeys = [s["storeys"] for s in data["sizes"]]
    figures = data["figures"]

    # The table: value (ratio to the first size) per size, the exponent, and the notes.
    head = "| figure | " + " | ".join(f"{s['storeys']} storeys ({s['n_state']} states, {s['n_inputs']} act.)"
                                      for s in data["sizes"]) + " | exponent |"
    print(head)
    print("|" + "---|" * (len(storeys) + 2))
    for fig in figures:
        cells = []
        for i, (v, r) in enumerate(zip(fig["values"], fig["ratios"])):
            if v is None:
                cells.append("not run")
            elif i == 0:
                cells.append(fmt(v))
            else:
                cells.append(f"{fmt(v)} (x{fmt(r)})")
        e = fig["exponent"]
        print(f"| {fig['label']} [{fig['unit']}] | " + " | ".join(cells) + f" | {'-' if e is None else f'{e:.2f}'} |")
    notes = [(fig["label"], s, n) for fig in figures for s, n in zip(storeys, fig["notes"]) if n]
    if notes:
        print()
        for label, s, n in notes:
            print(f"- {label}, {s} storeys: {n}")

    # The plot: ratios to the first size, so that every figure starts at 1.
    fig, ax = plt.subplots(figsize=(12, 6.5))
    colours = plt.cm.tab20(np.linspace(0, 1, 20))
    markers = "os^vD<>ph*xP"
    for k, f in enumerate(figures):
        y = [r for r in f["ratios"]]
        xs = [s for s, r in zip(storeys, y) if r is not None]
        ys = [r for r in y if r is not None]
        if len(xs) < 2:
            continue
        e = fit(storeys, y)
        label = f"{f['label']} ({'%.2f' % e[0] if e else '-'})"
        line, = ax.plot(xs, ys, marker=markers[k % len(markers)], label=label, linewidth=1.2,
                        color=colours[(3 * k) % 20])
        if e:
            xx = np.geomspace(min(xs), max(xs), 20)
            ax.plot(xx, np.exp(e[1]) * xx ** e[0], linestyle=":", color=line.get_color(), linewidth=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xticks(storeys)
    ax.set_xticklabels([str(s) for s in storeys])
    ax.minorticks_off()
    ax.set_xlabel("storeys")
    ax.set_ylabel(f"ratio to the {storeys[0]}-storey tower")
    ax.set_title("bench_scaling: ratio to 6 storeys (thread CPU time, shared 2-core machine);\n"
                 "fitted exponent in brackets, dotted: the fit", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(sys.argv[2], metadata={"Date": None} if sys.argv[2].endswith(".svg") else None)


if __name__ == "__main__":
    main()
