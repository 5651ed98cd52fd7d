"""Learning curves of SB3 PPO (over the Rust VecEnv) and RLlib PPO (over the ParallelEnv)
on the same env and budget, by agent-steps and by wall time (docs/distributed.md).

    python tools/rllib_vs_sb3.py --timesteps 1024000 --out /tmp/rvs

Both train the shipped configs with 500-tick episodes (so that episodes end often enough
to draw a curve within the budget); each point is the mean time in system of the episodes
that ended since the previous update.
"""

from __future__ import annotations

import argparse
import csv
import math
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def config(name: str, out: Path, max_ticks: int) -> Path:
    text = (ROOT / "configs" / "train" / name).read_text()
    base = (ROOT / "configs" / "paper.toml").resolve()
    path = out / name
    path.write_text(text.replace('base = "../paper.toml"', f'base = "{base}"\nmax_ticks = {max_ticks}'))
    return path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=1_024_000)
    p.add_argument("--max-ticks", type=int, default=500)
    p.add_argument("--out", default="/tmp/rllib_vs_sb3")
    p.add_argument("--figure", default="docs/img/rllib_vs_sb3.png")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {}
    for name, label in (("ppo_baseline.toml", "SB3 PPO, Rust VecEnv"), ("rllib_ppo.toml", "RLlib PPO, ParallelEnv")):
        run = out / name.removesuffix(".toml")
        cmd = [sys.executable, "-m", "xsycon_env.cli", "train", str(config(name, out, args.max_ticks))]
        subprocess.run([*cmd, "--timesteps", str(args.timesteps), "--out", str(run)], check=True)
        with open(run / "progress.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        if name.startswith("ppo"):
            pts = [
                (float(r["time/total_timesteps"]), float(r["time/time_elapsed"]), r.get("episode/mean_latency", ""))
                for r in rows
            ]
        else:
            pts = [(float(r["agent_steps"]), float(r["seconds"]), r["mean_latency"]) for r in rows]
        runs[label] = [(s, t, float(v)) for s, t, v in pts if v not in ("", "nan") and not math.isnan(float(v))]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for label, pts in runs.items():
        axes[0].plot([p[0] for p in pts], [p[2] for p in pts], "o-", ms=3, label=label)
        axes[1].plot([p[1] for p in pts], [p[2] for p in pts], "o-", ms=3, label=label)
        if pts:
            s, t, v = pts[-1]
            print(f"{label}: {len(pts)} points; last: time in system {v:.1f} at {s:,.0f} agent-steps, {t:.0f} s")
        else:
            print(f"{label}: no episode ended")
    axes[0].set(xlabel="agent-steps", ylabel="time in system (ticks)", title="By budget")
    axes[1].set(xlabel="wall time (s)", title="By wall time (2-core machine)")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.suptitle(f"PPO, shared policy, baseline, {args.max_ticks}-tick episodes: SB3 vs RLlib")
    fig.text(0.01, 0.01, f"python tools/rllib_vs_sb3.py --timesteps {args.timesteps}", fontsize=6, color="gray")
    Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=120, bbox_inches="tight")
    print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
