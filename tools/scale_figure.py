"""The scaling figure of docs/benchmarks.md: cost per (cell + carrier) per tick from the
paper's 33 x 33 world to 2049 x 2049 and 400,000 carriers.

    python tools/scale_figure.py [--out docs/img/scale.png] [--runs 3]

Runs `cargo bench --bench scale` --runs times (about a minute with its build, then some
20 s a run), prints each table and draws the median of each point, with the range of the
runs as error bars: on a shared host one run can land in a slow minute.
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROW = re.compile(r"^\s*(\d+)\^2\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)x\s+([\d.]+)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="docs/img/scale.png")
    p.add_argument("--runs", type=int, default=3, help="bench runs to take the median of (default 3)")
    args = p.parse_args()
    if args.runs < 1:
        p.error(f"--runs {args.runs}: expected a whole number of runs, at least 1")
    root = Path(__file__).resolve().parents[1]
    try:  # before the minute of benchmarking, so that a bad --out fails at once
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        sys.exit(f"scale_figure: cannot write --out {args.out}: {e.strerror or e}")
    runs = []
    for k in range(args.runs):
        print(f"bench run {k + 1} of {args.runs}", flush=True)
        try:
            out = subprocess.run(
                ["cargo", "bench", "-q", "--bench", "scale"], cwd=root, capture_output=True, text=True, check=True
            ).stdout
        except subprocess.CalledProcessError as e:
            last = (e.stderr or "").strip().splitlines()[-1:] or [f"exit {e.returncode}"]
            sys.exit(f"scale_figure: cargo bench --bench scale failed: {last[0]}")
        print(out)
        points = {
            (m[0], m[1]): m
            for m in (tuple(float(g) for g in m.groups()) for m in map(ROW.match, out.splitlines()) if m)
        }
        runs.append((float(re.search(r"C = 25: ([\d.]+) ns", out).group(1)), points))
    base = statistics.median(b for b, _ in runs)
    # Per point: the median ticks/s and ns per entity over the runs, and their range.
    rows, spread = [], {}
    for key in runs[0][1]:
        got = [r[key] for _, r in runs if key in r]
        ns = [g[3] for g in got]
        rows.append((key[0], key[1], statistics.median(g[2] for g in got), statistics.median(ns)))
        spread[key] = (min(ns), max(ns))
    print(f"median of {args.runs} runs (baseline 33^2, C = 25: {base:.2f} ns per entity)")
    for side, c, tps, ns in rows:
        lo, hi = spread[(side, c)]
        print(f"{int(side):>5}^2 {int(c):>8} {tps:>12.1f} {ns:>8.2f} ns ({lo:.2f}-{hi:.2f}) {ns / base:>6.2f}x")
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for side in sorted({r[0] for r in rows}):
        pts = [r for r in rows if r[0] == side]
        xs, ys = [r[0] ** 2 + r[1] for r in pts], [r[3] for r in pts]
        err = [[r[3] - spread[r[:2]][0] for r in pts], [spread[r[:2]][1] - r[3] for r in pts]]
        ax.errorbar(xs, ys, yerr=err, fmt="o-", capsize=2, label=f"{int(side)}^2 world")
        for r in pts:
            ax.annotate(
                f"C={int(r[1]):,}\n{r[2]:,.0f} ticks/s",
                (r[0] ** 2 + r[1], r[3]),
                fontsize=6,
                textcoords="offset points",
                xytext=(4, 4),
            )
    ax.axhline(base, color="k", lw=0.8, ls="--", label=f"paper's world (33^2, C = 25): {base:.1f} ns")
    ax.plot([], [], " ", label=f"median of {args.runs} runs; bars: their range")
    ax.axhline(3 * base, color="r", lw=0.8, ls=":", label="3x the paper's world (the target)")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="cells + carriers",
        ylabel="ns per (cell + carrier) per tick",
        title="Cost per entity and tick, one simulation, built-in controller (2-core machine)",
    )
    # Room on the right for the largest world's labels, the legend beside the axes.
    ax.set_xlim(right=max(r[0] ** 2 + r[1] for r in rows) * 4)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.text(0.01, 0.005, "python tools/scale_figure.py  (cargo bench --bench scale)", fontsize=6, color="gray")
    try:
        fig.savefig(args.out, dpi=130, bbox_inches="tight")
    except OSError as e:
        sys.exit(f"scale_figure: cannot write --out {args.out}: {e.strerror or e}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        # The benchmark runs in a child process, which gets the same Ctrl-C.
        sys.exit("scale_figure: interrupted, no figure written")
