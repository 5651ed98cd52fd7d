"""RLlib PPO's learning curves across training seeds, beside the algorithm study's references
(docs/results.md, "More than one algorithm").

    python tools/rllib_seed_curves.py runs/study_algorithms/rllib_ppo \\
        --references results/study_algorithms/references.csv \\
        --out results/study_algorithms/rllib_learning_curves.png

Reads each `seed*/progress.csv` that `xsycon train configs/train/rllib_ppo.toml` wrote and
each `seed*/eval.csv` of `xsycon eval ... --episodes 10 --seed 1000`. RLlib keeps only its
final checkpoint, so its curve is its own training log (the stochastic policy, mean time in
system over its last 100 episodes), and the evaluated point at the end is the final model
with greedy actions on the study's 10 seeded episodes, as every study arm is evaluated.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_curve(path: Path) -> tuple[np.ndarray, np.ndarray]:
    steps, latency = [], []
    with path.open() as f:
        for row in csv.DictReader(f):
            value = float(row["mean_latency"])
            if math.isfinite(value):
                steps.append(int(row["agent_steps"]))
                latency.append(value)
    return np.array(steps), np.array(latency)


def read_eval(path: Path) -> float:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return float(np.mean([float(r["mean_latency"]) for r in rows]))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, help="folder holding seed*/progress.csv (and seed*/eval.csv)")
    p.add_argument("--references", type=Path, help="the study's references.csv (greedy, oracle)")
    p.add_argument("--out", type=Path, default=Path("rllib_learning_curves.png"))
    args = p.parse_args()
    seeds = sorted(d for d in args.runs.glob("seed*") if (d / "progress.csv").is_file())
    if not seeds:
        raise SystemExit(
            f"{args.runs}: no seed*/progress.csv; expected the runs of xsycon train --seed K --out .../seedK"
        )
    # The curves on a common grid of agent-steps (each seed logs at its own iterations).
    curves = [read_curve(d / "progress.csv") for d in seeds]
    grid = np.linspace(max(c[0][0] for c in curves), min(c[0][-1] for c in curves), 200)
    values = np.array([np.interp(grid, s, v) for s, v in curves])
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    ax.fill_between(grid / 1e6, values.min(0), values.max(0), alpha=0.25, color="C0", label="range over seeds")
    ax.plot(
        grid / 1e6,
        values.mean(0),
        color="C0",
        label=f"training log (stochastic actions, mean of its last 100 episodes), mean of {len(seeds)} seeds",
    )
    evaluated = [(d.name, read_eval(d / "eval.csv")) for d in seeds if (d / "eval.csv").is_file()]
    if evaluated:
        end = grid[-1] / 1e6
        ax.plot(
            [end] * len(evaluated),
            [v for _, v in evaluated],
            "o",
            color="C3",
            label="final model, evaluated (greedy actions, the study's 10 episodes)",
        )
    if args.references and args.references.is_file():
        with args.references.open() as f:
            for k, row in enumerate(csv.DictReader(f)):
                ax.axhline(float(row["mean_latency"]), ls="--", color=f"C{k + 1}", label=row["policy"])
    ax.set_yscale("log")
    ax.set_xlabel("agent-steps (millions)")
    ax.set_ylabel("time in system (ticks, log scale)")
    ax.set_title("RLlib PPO at the baseline: learning curves over training seeds")
    ax.legend(fontsize=8)
    fig.text(0.01, 0.01, "python tools/rllib_seed_curves.py " + str(args.runs), fontsize=7, color="0.4")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    for name, v in evaluated:
        print(f"{name}: evaluated time in system {v:.1f} ticks")


if __name__ == "__main__":
    main()
