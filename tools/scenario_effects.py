"""Each scenario against the paper's model with the built-in greedy controller, paired on
the same seeds, and whether the paper's qualitative trends survive imperfect sensing.

    python tools/scenario_effects.py            # prints Markdown; ~1 minute on 2 cores
    python tools/scenario_effects.py --out results/scenarios/effects.md

Paired because every scenario rule draws from its own random stream: both arms start
from the same arrivals and hazard flips. CIs are 95% t intervals of the paired difference.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import xsycon_env as xs
from xsycon_env.stats import mean_ci

SCENARIOS = ["wind", "obstacle_map", "bounded", "human_beacons", "failures", "battery", "noisy_sensing", "hotspots"]
METRICS = [
    ("miss_rate", "{:+.3f}"),
    ("mean_latency", "{:+.1f}"),
    ("mean_ttfr", "{:+.1f}"),
    ("coverage_entropy", "{:+.2f}"),
]
BASELINE = dict(num_carriers=25, hazard=0.15, p_new_de=0.03, kappa=1.2)


def runs(cfg: xs.Config, seeds: range) -> list[dict[str, float]]:
    return [xs.Simulation(cfg, seed=s).run() for s in seeds]


def effects(seeds: range) -> str:
    control = runs(xs.load_config(None, **BASELINE), seeds)
    lines = [
        f"Each scenario minus the paper's model at the baseline (C = 25, hazard 0.15, p_new_de 0.03, kappa 1.2), "
        f"built-in greedy controller, {len(seeds)} paired seeds; mean difference ± 95% CI (t = paired t).",
        "",
        "| scenario | " + " | ".join(m for m, _ in METRICS) + " |",
        "|---|" + "---|" * len(METRICS),
    ]
    base_cells = []
    for m, fmt in METRICS:
        mean, half = mean_ci([r[m] for r in control])
        base_cells.append(fmt.replace("+", "").format(mean) + " ± " + fmt.replace("+", "").format(half))
    lines.append("| (paper's model: the values) | " + " | ".join(base_cells) + " |")
    for name in SCENARIOS:
        treated = runs(xs.load_config(xs.config_path(f"scenarios/{name}.toml")), seeds)
        cells = []
        for m, fmt in METRICS:
            d = np.array([a[m] - b[m] for a, b in zip(treated, control)])
            mean, half = mean_ci(list(d))
            t = d.mean() / (d.std(ddof=1) / np.sqrt(len(d))) if d.std(ddof=1) > 0 else 0.0
            cells.append(f"{fmt.format(mean)} ± {fmt.replace('+', '').format(half)} (t {t:+.1f})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def trends_under_noise(seeds: range) -> str:
    """The paper's main trends (more carriers: less latency; higher kappa with hazards:
    the detour trade-off) with perfect and with imperfect sensing."""
    lines = [
        "",
        "The paper's trends with perfect sensing and with `[sensing]` at three strengths "
        f"(hazard 0.15, p_new_de 0.03; {len(seeds)} seeds per cell; mean time in system, ticks):",
        "",
        "| sensing | C=10 | C=25 | C=50 | C=100 | kappa 0.5 (C=25) | kappa 1.6 (C=25) |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, table in [
        ("perfect (SPEC)", None),
        ("noise 0.3", dict(noise=0.3, dropout=0.0, occlusion_hz=0.0)),
        ("noise 0.3, dropout 0.2, smoke 4", dict(noise=0.3, dropout=0.2, occlusion_hz=4.0)),
        ("noise 1.0, dropout 0.4", dict(noise=1.0, dropout=0.4, occlusion_hz=0.0)),
    ]:
        over = {} if table is None else {f"sensing.{k}": v for k, v in table.items()}
        cells = []
        for c, kappa in [(10, 1.2), (25, 1.2), (50, 1.2), (100, 1.2), (25, 0.5), (25, 1.6)]:
            cfg = xs.load_config(None, **{**BASELINE, "num_carriers": c, "kappa": kappa, **over})
            lat = [r["mean_latency"] for r in runs(cfg, seeds)]
            m, h = mean_ci(lat)
            cells.append(f"{m:.0f} ± {h:.0f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--out", help="also write the Markdown here")
    args = p.parse_args()
    seeds = range(1, args.seeds + 1)
    text = effects(seeds) + "\n" + trends_under_noise(range(1, 11)) + "\n"
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
