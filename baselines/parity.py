"""How far is the greedy policy driven through the env from the built-in controller?

In the built-in controller (SPEC 7) each carrier decides at its turn, seeing the moves
already made this tick. Through the env in the simultaneous mode every carrier decides
from one snapshot taken before the moves; in the sequential mode each decides at its
turn, as in the built-in controller. This measures both against the built-in controller
on the paper's baseline slice (C 25, hazard 0.15, p_new_de 0.03) at every kappa of the
grid, with Welch's t per metric (independent seeds: the env's greedy draws its tie noise
from its own generator, so the runs are the same process, not the same runs).

    python -m baselines.parity --seeds 30
"""

from __future__ import annotations

import argparse

import numpy as np

from baselines.evaluate import REPORTED, run_episodes
from xsycon_env.stats import welch_t

KAPPAS = (0.5, 0.8, 1.2, 1.6)


def parity(
    seeds: int = 30,
    seed: int = 1,
    jobs: int = 2,
    kappas: tuple[float, ...] = KAPPAS,
    turns: tuple[str, ...] = ("simultaneous", "sequential"),
) -> list[dict]:
    """Welch's t per (kappa, metric) of greedy through the env against the built-in
    controller, on ``seeds`` seeded episodes each (independent seeds of the same setting)."""
    import csv
    import tempfile
    from pathlib import Path

    import xsycon_env as xs

    rows = []
    with tempfile.TemporaryDirectory(prefix="xsycon_parity_") as tmp:
        for kappa in kappas:
            cfg = xs.load_config(hazard=0.15, p_new_de=0.03, kappa=kappa)
            env_runs = {
                t: run_episodes(
                    cfg, "greedy", seeds, seed, threads=jobs, label=f"env greedy ({t}), kappa {kappa}", turns=t
                )
                for t in turns
            }
            spec, out = Path(tmp) / f"k{kappa}.toml", Path(tmp) / f"k{kappa}.csv"
            spec.write_text(
                # Built-in runs on seeds after the env's, so the two samples are independent.
                f"hazard = 0.15\np_new_de = 0.03\nkappa = {kappa}\n"
                f"[sweep]\nseeds = {seeds}\nseed_start = {seed + seeds}\n"
            )
            xs.run_sweep(spec, out, jobs=jobs)
            with open(out) as f:
                builtin = list(csv.DictReader(f))
            for t in turns:
                for m, _ in REPORTED:
                    a = np.array([r[m] for r in env_runs[t]], float)
                    b = np.array([float(r[m]) for r in builtin])
                    rows.append(
                        {
                            "turns": t,
                            "kappa": kappa,
                            "metric": m,
                            "env": a.mean(),
                            "builtin": b.mean(),
                            "t": welch_t(a, b),
                        }
                    )
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=30)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    rows = parity(args.seeds, args.seed)
    print(f"| turns | kappa | metric | greedy via env | built-in | Welch t ({args.seeds} + {args.seeds} runs) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['turns']} | {r['kappa']} | {r['metric']} | {r['env']:.4g} | {r['builtin']:.4g} | {r['t']:+.2f} |")


if __name__ == "__main__":
    main()
