"""Compare policies on the same seeded episodes (``xsycon eval``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from baselines.saving import write_csv
from xsycon_env import config_path
from xsycon_env.figures import command_line
from xsycon_env.files import write_text
from xsycon_env.stats import mean_ci

#: Reported metrics, in table order, with their units. The Markdown table uses the same
#: names as the CSV's columns (SPEC 10's metric names), with the unit beside each.
REPORTED = [
    ("miss_rate", "share of spawned"),
    ("mean_latency", "ticks"),
    ("mean_ttfr", "ticks"),
    ("service_throughput", "served per tick"),
    ("energy_per_task", "moves per served"),
    ("coverage_entropy", "nats"),
]

#: Why the random baseline can miss as few demands as greedy: printed under the table.
RANDOM_NOTE = (
    "Random can miss as few demands as greedy, or fewer (at the baseline by 0.01-0.02, near the edge of the CI), "
    "because random walkers "
    "spread over the whole torus (coverage entropy near its maximum, ln 256 = 5.55 nats) and touch a new demand "
    "within a few dozen ticks, whereas greedy carriers gather on the demands whose field they already sense and "
    "leave a demand far from any field undiscovered until the swarm frees up (its mean_ttfr is several times "
    "random's). Random then serves slowly (mean_latency about twice greedy's), but mostly before miss_cutoff."
)


def policy_label(policy: str) -> str:
    """A short name for a policy: ``greedy``, ``random``, or a model's folder name
    (``results/ppo_baseline_40M/model.zip`` -> ``ppo_baseline_40M``; an RLlib run's
    ``runs/rllib_ppo/checkpoint`` -> ``rllib_ppo``)."""
    p = Path(policy)
    if p.suffix in (".zip", ".json") and p.name.startswith("model"):
        return p.parent.name or p.stem
    if p.name.startswith("checkpoint") and p.is_dir():
        return p.resolve().parent.name
    if p.is_dir():
        return p.resolve().name
    return p.stem if p.suffix else policy


def run_episodes(
    config: Any,
    policy: str,
    episodes: int,
    seed: int,
    threads: int = 2,
    progress: bool = True,
    label: str = "",
    turns: str | None = None,
) -> list[dict[str, Any]]:
    """One episode per world: world ``i`` is the episode seeded ``seed + i`` (the same
    episodes for every policy). ``turns`` overrides the config's ``env.turns``: with
    ``"sequential"`` the policy is called once per carrier turn on the batch of worlds,
    each carrier seeing the moves before it (the paper's turn order). Returns each
    episode's SPEC metrics."""
    from tqdm.auto import tqdm

    from baselines import make_policy
    from xsycon_env.progress import advance
    from xsycon_env.vector import VecEnv
    from xsycon_env.xsycon_v0 import with_turns

    config = with_turns(config, turns)
    pol = make_policy(policy, config, seed=seed)
    observation = getattr(pol, "observation", None)
    if observation is not None:
        config = config.replace(observation=observation)  # the learned model's own inputs
    venv = VecEnv(config, num_worlds=episodes, seed=seed, threads=threads)
    sequential = config.env["turns"] == "sequential"
    by_world = getattr(pol, "needs_worlds", False)  # the oracle reads the worlds, not observations
    if by_world and sequential:
        raise ValueError(f"policy {policy}: acts on whole ticks of the worlds; it cannot take sequential turns")
    obs = venv.reset_turns() if sequential else venv.reset()
    metrics: list[dict[str, Any] | None] = [None] * episodes
    with tqdm(
        total=int(config.max_ticks), unit="tick", desc=label or policy, disable=not progress, mininterval=0.5
    ) as bar:
        while any(m is None for m in metrics):
            if sequential:
                obs, _, _, _, infos, tick_done = venv.step_turn(pol(obs))
            else:
                actions = pol.act_worlds(venv) if by_world else pol(obs)
                (obs, _, _, _, infos), tick_done = venv.step(actions), True
            for e in infos:
                if metrics[e["world"]] is None:
                    metrics[e["world"]] = e["metrics"]
            if tick_done:
                advance(bar, bar.n + 1)
        bar.total = bar.n  # every episode ended: at quota (before max_ticks) or at max_ticks
    return [dict(m, episode=i, seed=seed + i) for i, m in enumerate(metrics) if m is not None]


def check_policies(policies: list[str], config: Any) -> None:
    """Load every policy once (a model file, a rule), so that a bad one is named before
    any work starts rather than after the others have run."""
    from baselines import make_policy

    for pol in policies:
        make_policy(pol, config, seed=0)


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
    head = "| config | policy | episodes | " + " | ".join(f"{m} ({unit})" for m, unit in REPORTED) + " |"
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
            "| config | policy | miss_rate | mean_latency (ticks) | mean_ttfr (ticks) |",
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
    lines += [
        "",
        "Values: mean ± half-width of the 95% t confidence interval over episodes. mean_latency is the time in "
        "system (creation to completion or miss); mean_ttfr the time to first response.",
    ]
    if any(s["policy"] == "random" for s in summary) and any(s["policy"] == "greedy" for s in summary):
        lines += ["", RANDOM_NOTE]
    return "\n".join(lines) + "\n"


def evaluate(
    config_paths: list[str],
    policies: list[str],
    episodes: int = 10,
    seed: int = 1000,
    overrides: dict[str, Any] | None = None,
    out: str | Path | None = "eval",
    progress: bool = True,
    turns: str | None = None,
    command: str | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Run every policy on every config over the same seeded episodes; write
    ``{out}.csv`` (one row per episode) and ``{out}.md`` (the summary table, after the
    ``command`` that made it if given)."""
    from xsycon_env import load_config

    rows: list[dict[str, Any]] = []
    paths = config_paths or [str(config_path("baseline.toml"))]
    # Every config and policy is checked before any episode runs: a bad name fails at once.
    configs = [load_config(path, **(overrides or {})) for path in paths]
    check_policies(policies, configs[0])
    for path, cfg in zip(paths, configs):
        name = Path(path).stem
        for pol in policies:
            short = policy_label(pol)
            for r in run_episodes(cfg, pol, episodes, seed, progress=progress, label=f"{name}: {short}", turns=turns):
                rows.append({"config": name, "policy": short, **r})
    summary = summarise(rows)
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        write_csv(out.with_suffix(".csv"), list(rows[0]), rows)
        made_by = f"Made by: `{command}`\n\n" if command else ""
        write_text(out.with_suffix(".md"), made_by + markdown(summary))
    return rows, summary


def evaluate_cli(args: Any) -> int:
    from xsycon_env.config import parse_set

    if args.grid:
        return grid_cli(args)
    _, summary = evaluate(
        args.configs,
        args.policy,
        episodes=args.episodes,
        seed=args.seed,
        overrides=parse_set(args.set),
        out=args.out,
        turns=args.turns,
        command=command_line(),
    )
    print(markdown(summary))
    print(f"wrote {Path(args.out).with_suffix('.csv')} and {Path(args.out).with_suffix('.md')}")
    return 0


def grid_cli(args: Any) -> int:
    """``xsycon eval --grid SWEEP``: every policy on every setting of the sweep's grid;
    writes ``{out}.csv``, ``{out}.md`` (the summary against greedy) and ``{out}.png``."""
    from baselines.grid_eval import evaluate_grid, gap_markdown, heatmaps, read_grid, summary_markdown

    if args.configs or args.set or args.turns:
        raise ValueError("--grid takes its settings from the sweep file: drop the configs, --set and --turns")
    csv_path = Path(args.out).with_suffix(".csv")
    have_greedy = csv_path.exists() and any(r["policy"] == "greedy" for r in read_grid(csv_path))
    if "greedy" not in args.policy and not have_greedy:
        args.policy = ["greedy", *args.policy]  # the reference every difference is taken to
    path = evaluate_grid(args.grid, args.policy, episodes=args.episodes, seed=args.seed, out=args.out)
    rows = read_grid(path)
    # The oracle last: it is the ceiling the others are read against.
    others = sorted((p for p in dict.fromkeys(r["policy"] for r in rows) if p != "greedy"), key=lambda p: p == "oracle")
    command = command_line()
    text = summary_markdown(rows, others) if others else "greedy only: nothing to compare\n"
    if "oracle" in others:
        local = [p for p in ["greedy", *others] if p != "oracle"]
        text += "\nAgainst the full-information oracle (policy / oracle, on the oracle's episodes):\n\n"
        text += gap_markdown(rows, local)
    write_text(Path(args.out).with_suffix(".md"), f"Made by: `{command}`\n\n" + text)
    print(text)
    if others:
        print(f"wrote {heatmaps(rows, others, Path(args.out).with_suffix('.png'), command)}")
    print(f"wrote {path} and {Path(args.out).with_suffix('.md')}")
    return 0
