"""What a policy does, measured: its behaviours by situation, how long it keeps a heading,
and how far the nearest carrier is when a demand appears. Greedy beside it.

    python tools/policy_behaviour.py results/ppo_grid/model.zip results/ppo_grid/distilled.json \
        --out docs/img/ppo_grid_behaviour.png

Watches every policy on the same seeded worlds at the paper's baseline (C 25, p_new_de
0.03, hazard 0.15, kappa 1.2) for --ticks ticks; prints the tables and writes the figure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baselines import make_policy  # noqa: E402
from baselines.distill import BEHAVIOURS, behaviour_labels, features  # noqa: E402
from baselines.evaluate import policy_label  # noqa: E402
from xsycon_env import config_path, load_config  # noqa: E402
from xsycon_env.vector import VecEnv  # noqa: E402

SITUATIONS = ("crowded", "next to a blocked patch", "no field sensed", "field ahead", "at a peak")


def situation(x: np.ndarray) -> np.ndarray:
    """Each carrier's situation (index into SITUATIONS), the first that applies."""
    s = np.full(len(x), 4)
    s[x[:, 2] > 0] = 3
    s[(x[:, 0] <= 0) & (x[:, 1] <= 0)] = 2
    s[x[:, 7] > 0] = 1
    s[x[:, 8] > 0.5] = 0
    return s


def watch(policy: str, ticks: int, worlds: int, seed: int) -> dict[str, np.ndarray]:
    config = load_config(config_path("baseline.toml"), observation={"scale": "normalized"})
    pol = make_policy(policy, config, seed=seed)
    if getattr(pol, "observation", None) is not None:
        config = config.replace(observation=pol.observation)
    venv = VecEnv(config, num_worlds=worlds, seed=seed, threads=1)
    obs = venv.reset()
    width = config.world_width
    labels, places, kept, spawn_dist = [], [], [], []
    last = np.full(venv.num_agents, -1)
    known = [set(venv.world(w).demands["id"].tolist()) for w in range(worlds)]
    for _ in range(ticks):
        a = pol(obs)
        x, _ = features(obs)
        labels.append(behaviour_labels(obs, a))
        places.append(situation(x))
        move = (a >= 1) & (a <= 4)
        both = move & (last >= 1) & (last <= 4)
        kept.append((both.sum(), (both & (a == last)).sum()))
        last = np.where(move, a, last)
        obs = venv.step(a)[0]
        for w in range(worlds):
            world = venv.world(w)
            d, c = world.demands, world.carriers
            for k, i in enumerate(d["id"].tolist()):
                if i not in known[w]:
                    dx = (c[:, 0] - d["pxcor"][k] + width / 2) % width - width / 2
                    dy = (c[:, 1] - d["pycor"][k] + width / 2) % width - width / 2
                    spawn_dist.append(float(np.hypot(dx, dy).min()))
            known[w] = set(d["id"].tolist())
    k = np.array(kept)
    return {
        "labels": np.concatenate(labels),
        "situations": np.concatenate(places),
        "persistence": k[:, 1].sum() / max(1, k[:, 0].sum()),
        "spawn_distance": np.array(spawn_dist),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+", help="models or rules to watch (greedy is always added)")
    ap.add_argument("--out", default="docs/img/policy_behaviour.png")
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--worlds", type=int, default=4)
    ap.add_argument("--seed", type=int, default=3000)
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ["greedy", *args.policies]
    seen = {p: watch(p, args.ticks, args.worlds, args.seed) for p in names}
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(4.6 * (len(names) + 1), 4.6))
    colours = plt.get_cmap("tab10")
    for ax, p in zip(axes, names):
        r = seen[p]
        print(f"\n{policy_label(p)}: share of each behaviour by situation (carrier-ticks)")
        print("| situation | share of time | " + " | ".join(BEHAVIOURS) + " |")
        print("|---|---|" + "---|" * len(BEHAVIOURS))
        bottom = np.zeros(len(SITUATIONS))
        shares = np.zeros((len(SITUATIONS), len(BEHAVIOURS)))
        for s in range(len(SITUATIONS)):
            sel = r["situations"] == s
            if sel.any():
                shares[s] = np.bincount(r["labels"][sel], minlength=len(BEHAVIOURS)) / sel.sum()
            print(f"| {SITUATIONS[s]} | {sel.mean():.3f} | " + " | ".join(f"{v:.2f}" for v in shares[s]) + " |")
        for b in range(len(BEHAVIOURS)):
            ax.bar(range(len(SITUATIONS)), shares[:, b], bottom=bottom, color=colours(b), label=BEHAVIOURS[b])
            bottom += shares[:, b]
        ax.set_xticks(range(len(SITUATIONS)), SITUATIONS, rotation=30, ha="right", fontsize=8)
        ax.set(ylabel="share of the carrier's actions", ylim=(0, 1))
        ax.set_title(f"{policy_label(p)}: keeps its heading {r['persistence']:.0%} of moves", fontsize=9)
        print(f"keeps its heading on {r['persistence']:.3f} of consecutive moves")
        print(f"nearest carrier when a demand appears: median {np.median(r['spawn_distance']):.2f} patches")
    axes[0].legend(fontsize=7, loc="lower left")
    ax = axes[-1]
    bins = np.linspace(0, 24, 25)
    for i, p in enumerate(names):
        ax.hist(seen[p]["spawn_distance"], bins=bins, histtype="step", lw=1.8, color=colours(i), label=policy_label(p))
    ax.set(xlabel="distance to the nearest carrier (patches)", ylabel="demands", title="when a demand appears")
    ax.legend(fontsize=8)
    fig.suptitle(
        f"What the policies do at the paper's baseline ({args.worlds} worlds x {args.ticks} ticks)\n"
        f"made by: python tools/policy_behaviour.py {' '.join(args.policies)} --out {args.out}",
        fontsize=10,
    )
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
