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

import signal
import sys


def _interrupted(*_: object) -> None:
    sys.exit("interrupted; nothing written")


# Before the slow imports, so that Ctrl-C at any point is one line, not a traceback.
signal.signal(signal.SIGINT, _interrupted)

import argparse  # noqa: E402
import csv  # noqa: E402
import math  # noqa: E402
from pathlib import Path  # noqa: E402

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_rows(path: Path, columns: tuple[str, ...]) -> list[dict[str, float]]:
    """The named columns of a CSV as floats; a one-line error naming the file otherwise."""
    try:
        with path.open() as f:
            return [{c: float(row[c]) for c in columns} for row in csv.DictReader(f)]
    except (KeyError, ValueError, TypeError) as e:
        raise SystemExit(f"{path}: expected numeric columns {', '.join(columns)} ({e})") from None


def read_curve(path: Path) -> tuple[np.ndarray, np.ndarray]:
    rows = [r for r in read_rows(path, ("agent_steps", "mean_latency")) if math.isfinite(r["mean_latency"])]
    return np.array([r["agent_steps"] for r in rows]), np.array([r["mean_latency"] for r in rows])


def read_eval(path: Path) -> float:
    return float(np.mean([r["mean_latency"] for r in read_rows(path, ("mean_latency",))]))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, help="folder holding seed*/progress.csv (and seed*/eval.csv)")
    p.add_argument("--references", type=Path, help="the study's references.csv (greedy, oracle)")
    p.add_argument("--out", type=Path, default=Path("rllib_learning_curves.png"))
    args = p.parse_args()
    if args.references and not args.references.is_file():
        raise SystemExit(f"--references {args.references}: no such file; expected the study's references.csv")
    seeds = sorted(d for d in args.runs.glob("seed*") if (d / "progress.csv").is_file())
    if not seeds:
        raise SystemExit(f"{args.runs}: no seed*/progress.csv; expected xsycon train's runs (--seed K --out .../seedK)")
    # The curves on a common grid of agent-steps (each seed logs at its own iterations).
    curves = [read_curve(d / "progress.csv") for d in seeds]
    empty = [d.name for d, (steps, _) in zip(seeds, curves) if len(steps) == 0]
    if empty:
        raise SystemExit(f"{', '.join(empty)}: no finished episode in progress.csv yet; train longer")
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
    if args.references:
        with args.references.open() as f:
            names = [row.get("policy", "?") for row in csv.DictReader(f)]
        for k, (name, row) in enumerate(zip(names, read_rows(args.references, ("mean_latency",)))):
            ax.axhline(row["mean_latency"], ls="--", color=f"C{k + 1}", label=name)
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
