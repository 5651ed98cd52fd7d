"""Compare policies on the same seeded episodes (``xsycon eval``)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from xsycon_env.stats import mean_ci

#: Reported metrics, in table order, with their column titles.
REPORTED = [
    ("miss_rate", "miss rate"),
    ("mean_latency", "time in system"),
    ("mean_ttfr", "TTFR"),
    ("service_throughput", "throughput"),
    ("energy_per_task", "energy/task"),
    ("coverage_entropy", "coverage entropy"),
]


def run_episodes(
    config: Any, policy: str, episodes: int, seed: int, threads: int = 2, progress: bool = True, label: str = ""
) -> list[dict[str, Any]]:
    """One episode per world: world ``i`` is the episode seeded ``seed + i`` (the same
    episodes for every policy). Returns each episode's SPEC metrics."""
    from tqdm.auto import tqdm

    from baselines import make_policy
    from xsycon_env.vector import VecEnv

    pol = make_policy(policy, config, seed=seed)
    observation = getattr(pol, "observation", None)
    if observation is not None:
        config = config.replace(observation=observation)  # the learned model's own inputs
    venv = VecEnv(config, num_worlds=episodes, seed=seed, threads=threads)
    obs = venv.reset()
    metrics: list[dict[str, Any] | None] = [None] * episodes
    with tqdm(
        total=int(config.max_ticks), unit="tick", desc=label or policy, disable=not progress, mininterval=0.5
    ) as bar:
        while any(m is None for m in metrics):
            obs, _, _, _, infos = venv.step(pol(obs))
            for e in infos:
                if metrics[e["world"]] is None:
                    metrics[e["world"]] = e["metrics"]
            bar.update(1)
    return [dict(m, episode=i, seed=seed + i) for i, m in enumerate(metrics) if m is not None]


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (config, policy): mean and 95% CI of each reported metric, and the paired
    difference to greedy on the same episodes where greedy was run."""
    out = []
    keys = list(dict.fromkeys((r["config"], r["policy"]) for r in rows))
    for cfg, pol in keys:
        mine = sorted((r for r in rows if (r["config"], r["policy"]) == (cfg, pol)), key=lambda r: r["seed"])
        greedy = sorted((r for r in rows if (r["config"], r["policy"]) == (cfg, "greedy")), key=lambda r: r["seed"])
        s: dict[str, Any] = {"config": cfg, "policy": pol, "episodes": len(mine)}
        for m, _ in REPORTED:
            s[m] = mean_ci([r[m] for r in mine])
            if pol != "greedy" and len(greedy) == len(mine):
                s[f"{m}_vs_greedy"] = mean_ci([a[m] - b[m] for a, b in zip(mine, greedy)])
        out.append(s)
    return out


def markdown(summary: list[dict[str, Any]]) -> str:
    fmt = {"miss_rate": "{:.3f}", "service_throughput": "{:.4f}", "coverage_entropy": "{:.3f}"}
    head = "| config | policy | episodes | " + " | ".join(t for _, t in REPORTED) + " |"
    lines = [head, "|" + "---|" * (3 + len(REPORTED))]
    for s in summary:
        cells = []
        for m, _ in REPORTED:
            f = fmt.get(m, "{:.1f}")
            mean, half = s[m]
            cells.append(f"{f.format(mean)} ± {f.format(half)}")
        lines.append(f"| {s['config']} | {s['policy']} | {s['episodes']} | " + " | ".join(cells) + " |")
    diffs = [s for s in summary if "miss_rate_vs_greedy" in s]
    if diffs:
        lines += [
            "",
            "Paired difference to greedy on the same episodes (policy minus greedy, 95% CI):",
            "",
            "| config | policy | miss rate | time in system | TTFR |",
            "|---|---|---|---|---|",
        ]
        for s in diffs:
            cells = [
                f"{s[m + '_vs_greedy'][0]:+.3f} ± {s[m + '_vs_greedy'][1]:.3f}"
                if m == "miss_rate"
                else f"{s[m + '_vs_greedy'][0]:+.1f} ± {s[m + '_vs_greedy'][1]:.1f}"
                for m in ("miss_rate", "mean_latency", "mean_ttfr")
            ]
            lines.append(f"| {s['config']} | {s['policy']} | " + " | ".join(cells) + " |")
    lines += ["", "Values: mean ± half-width of the 95% t confidence interval over episodes."]
    return "\n".join(lines) + "\n"


def evaluate(
    config_paths: list[str],
    policies: list[str],
    episodes: int = 10,
    seed: int = 1000,
    overrides: dict[str, Any] | None = None,
    out: str | Path | None = "eval",
    progress: bool = True,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Run every policy on every config over the same seeded episodes; write
    ``{out}.csv`` (one row per episode) and ``{out}.md`` (the summary table)."""
    from xsycon_env import load_config

    rows: list[dict[str, Any]] = []
    paths = config_paths or [str(Path(__file__).resolve().parents[1] / "configs" / "baseline.toml")]
    for path in paths:
        cfg = load_config(path, **(overrides or {}))
        name = Path(path).stem
        for pol in policies:
            label = f"{name}: {Path(pol).parent.name + '/' if pol.endswith('.zip') else ''}{Path(pol).stem}"
            for r in run_episodes(cfg, pol, episodes, seed, progress=progress, label=label):
                rows.append({"config": name, "policy": pol, **r})
    summary = summarise(rows)
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(out.with_suffix(".csv"), "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        out.with_suffix(".md").write_text(markdown(summary))
    return rows, summary


def evaluate_cli(args: Any) -> int:
    from xsycon_env.cli import parse_set

    _, summary = evaluate(
        args.configs, args.policy, episodes=args.episodes, seed=args.seed, overrides=parse_set(args.set), out=args.out
    )
    print(markdown(summary))
    print(f"wrote {Path(args.out).with_suffix('.csv')} and {Path(args.out).with_suffix('.md')}")
    return 0
