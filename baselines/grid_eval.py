"""Every policy on every setting of a sweep grid (the paper's 256), on the same seeded
episodes, stepped together (``xsycon eval --grid configs/paper_sweep.toml``).

All the settings' worlds advance in lockstep, so a learned policy acts on the
observations of every world of every setting in one batched forward pass. A policy other
than greedy never reads kappa (greedy's hazard weight: nothing else in the env uses it),
so such a policy is run once per setting of the other keys and its episodes stand for
every kappa (tests/test_grid_eval.py checks that the env does not depend on kappa).
"""

from __future__ import annotations

import csv
import itertools
from pathlib import Path
from typing import Any

import numpy as np

from baselines.saving import write_csv
from xsycon_env.files import read_toml
from xsycon_env.stats import mean_ci

#: The metrics written per episode.
METRICS = ("miss_rate", "mean_latency", "mean_ttfr", "service_throughput", "energy_per_task", "ticks")
#: The keys the env ignores when a policy chooses the actions (only greedy reads them).
GREEDY_ONLY = ("kappa",)


def grid_settings(sweep: str | Path) -> tuple[Any, list[str], list[dict[str, Any]]]:
    """The base Config, the grid's keys and every setting (dicts, in the sweep's order)
    of a sweep file: its ``[sweep]`` base, its top-level keys over it, ``[sweep.grid]``.
    (The sweep's seeds are not used: the evaluation has its own episodes.)"""
    from xsycon_env import load_config

    sweep = Path(sweep)
    doc = read_toml(sweep)
    table = doc.get("sweep")
    if not isinstance(table, dict) or not isinstance(table.get("grid"), dict) or not table["grid"]:
        raise ValueError(f"{sweep}: expected a [sweep.grid] table of keys and value lists")
    base = table.get("base")
    overrides = {k: v for k, v in doc.items() if k != "sweep"}
    config = load_config(sweep.parent / base if base else None, **overrides)
    grid = table["grid"]
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{sweep}: [sweep.grid] {key}: expected a non-empty list of values")
    keys = list(grid)
    settings = [dict(zip(keys, combo)) for combo in itertools.product(*grid.values())]
    for s in settings[:1]:
        config.replace(**s)  # a bad key or value is named here, before any work
    return config, keys, settings


def run_grid(
    config: Any,
    settings: list[dict[str, Any]],
    policy: str,
    episodes: int,
    seed: int,
    threads: int = 1,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """One policy on every setting: episode ``i`` of each setting is seeded ``seed + i``
    (the same episodes for every policy). Returns one row per (setting, episode).
    ``threads`` per setting's batch: 1 (the default) steps them on this thread, which is
    fastest for many small batches (measured: 16 settings x 10 episodes of greedy in
    13.8 s on 1 thread, 15.4 s on 2)."""
    from tqdm.auto import tqdm

    from baselines import make_policy
    from baselines.evaluate import policy_label
    from xsycon_env.progress import advance
    from xsycon_env.vector import VecEnv

    greedy = policy == "greedy"
    shared = None if greedy else make_policy(policy, config, seed=seed)
    observation = getattr(shared, "observation", None)
    if observation is not None:
        config = config.replace(observation=observation)  # the learned model's own inputs
    # Settings that differ only in greedy's keys give the same episodes for other policies.
    runs: dict[tuple, dict[str, Any]] = {}
    for s in settings:
        key = tuple(sorted((k, v) for k, v in s.items() if greedy or k not in GREEDY_ONLY))
        runs.setdefault(key, dict(key))
    groups = []
    for setting in runs.values():
        cfg = config.replace(**setting)
        venv = VecEnv(cfg, num_worlds=episodes, seed=seed, threads=threads)
        pol = make_policy("greedy", cfg, seed=seed) if greedy else shared
        groups.append({"setting": setting, "venv": venv, "policy": pol, "metrics": [None] * episodes})
    for g in groups:
        g["obs"] = g["venv"].reset()
    by_world = getattr(shared, "needs_worlds", False)
    label = policy_label(policy)
    active = list(groups)
    with tqdm(
        total=int(config.max_ticks), unit="tick", desc=f"{label}: {len(groups)} settings", disable=not progress
    ) as bar:
        while active:
            if by_world:
                actions = [shared.act_worlds(g["venv"]) for g in active]
            elif greedy:
                actions = [g["policy"](g["obs"]) for g in active]
            else:
                # One forward pass over every world of every setting.
                stacked = shared(np.concatenate([g["obs"] for g in active]))
                actions = np.split(stacked, np.cumsum([len(g["obs"]) for g in active])[:-1])
            still = []
            for g, a in zip(active, actions):
                g["obs"], _, _, _, infos = g["venv"].step(a)
                for e in infos:
                    if g["metrics"][e["world"]] is None:
                        g["metrics"][e["world"]] = e["metrics"]
                if any(m is None for m in g["metrics"]):
                    still.append(g)
            active = still
            advance(bar, bar.n + 1)
        bar.total = bar.n
    rows = []
    by_key = dict(zip(runs, groups))
    for s in settings:
        g = by_key[tuple(sorted((k, v) for k, v in s.items() if greedy or k not in GREEDY_ONLY))]
        for i, m in enumerate(g["metrics"]):
            rows.append({**s, "episode": i, "seed": seed + i, **{k: m[k] for k in METRICS}})
    return rows


def evaluate_grid(
    sweep: str | Path,
    policies: list[str],
    episodes: int = 10,
    seed: int = 1000,
    out: str | Path = "grid",
    progress: bool = True,
) -> Path:
    """Every policy on every setting of ``sweep``'s grid; writes ``{out}.csv`` (one row
    per policy, setting and episode, the policy's short name in ``policy``), appending
    to the rows of other policies already there (so that a long evaluation can be made
    one policy at a time). Returns the CSV's path."""
    from baselines.evaluate import check_policies, policy_label

    config, keys, settings = grid_settings(sweep)
    check_policies(policies, config)  # a bad policy is named before hours of the others
    path = Path(out).with_suffix(".csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    kept: list[dict[str, Any]] = []
    names = [policy_label(p) for p in policies]
    if path.exists():
        with open(path, newline="") as f:
            kept = [r for r in csv.DictReader(f) if r["policy"] not in names]
    rows = list(kept)
    done: list[str] = []
    for pol, name in zip(policies, names):
        try:
            found = run_grid(config, settings, pol, episodes, seed, progress=progress)
        except KeyboardInterrupt:
            kept_note = f"the rows of {', '.join(done)} are in {path}" if done else f"{path} is unchanged"
            raise KeyboardInterrupt(f"{name} was not finished; {kept_note}") from None
        rows.extend({"policy": name, **r} for r in found)
        done.append(name)
        # Written after each policy: an interrupted evaluation keeps the finished ones.
        write_csv(path, ["policy", *keys, "episode", "seed", *METRICS], rows)
    return path


def read_grid(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a grid CSV, numbers as floats."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no rows")
    return [{k: (v if k == "policy" else float(v)) for k, v in r.items()} for r in rows]


def paired(rows: list[dict[str, Any]], policy: str, reference: str = "greedy") -> list[dict[str, Any]]:
    """Per setting: the policy's and the reference's mean miss rate and time in system,
    and the paired difference (policy minus reference, 95% CI) and ratio of the means."""
    setting_keys = [k for k in rows[0] if k not in ("policy", "episode", "seed", *METRICS)]
    index: dict[tuple, dict[str, dict[float, dict[str, Any]]]] = {}
    for r in rows:
        index.setdefault(tuple(r[k] for k in setting_keys), {}).setdefault(r["policy"], {})[r["seed"]] = r
    out = []
    for key, by_policy in index.items():
        if policy not in by_policy or reference not in by_policy:
            continue
        mine, ref = by_policy[policy], by_policy[reference]
        seeds = sorted(set(mine) & set(ref))
        s: dict[str, Any] = dict(zip(setting_keys, key))
        s["episodes"] = len(seeds)
        for m in ("miss_rate", "mean_latency"):
            a = np.array([mine[x][m] for x in seeds])
            b = np.array([ref[x][m] for x in seeds])
            s[m] = float(a.mean())
            s[f"{m}_{reference}"] = float(b.mean())
            s[f"{m}_diff"] = mean_ci(list(a - b))
            s[f"{m}_ratio"] = float(a.mean() / b.mean()) if b.mean() > 0 else float("nan")
        out.append(s)
    return out


def heatmaps(rows: list[dict[str, Any]], policies: list[str], out: str | Path, command: str = "") -> Path:
    """The paired difference to greedy over the whole grid, in the paper's layout: one
    16 x 16 map per policy and metric, blocks of (C rows x p_new_de columns) for every
    (kappa, hazard), kappa growing upward and hazard rightward. Left: time in system as
    the ratio of the policy's mean to greedy's; right: the miss-rate difference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    from xsycon_env.figures import save_figure

    table = {p: paired(rows, p) for p in policies}
    any_rows = next(iter(table.values()))
    # A key the grid does not vary is one row or column of blocks.
    values = {k: sorted({s.get(k, np.nan) for s in any_rows}) for k in ("num_carriers", "p_new_de", "hazard", "kappa")}
    cs, ps, hs, ks = (values[k] for k in ("num_carriers", "p_new_de", "hazard", "kappa"))
    fig, axes = plt.subplots(len(policies), 2, figsize=(13, 4.8 * len(policies) + 0.6), squeeze=False)
    for r, pol in enumerate(policies):
        grids = {m: np.full((len(ks) * len(cs), len(hs) * len(ps)), np.nan) for m in ("ratio", "miss")}
        for s in table[pol]:
            at = {k: v.index(s.get(k, np.nan)) if k in s else 0 for k, v in values.items()}
            i = at["kappa"] * len(cs) + at["num_carriers"]
            j = at["hazard"] * len(ps) + at["p_new_de"]
            grids["ratio"][i, j] = s["mean_latency_ratio"]
            grids["miss"][i, j] = s["miss_rate_diff"][0]
        for c, (m, label) in enumerate(
            [("ratio", "time in system: policy / greedy"), ("miss", "miss rate: policy - greedy")]
        ):
            ax = axes[r, c]
            z = grids[m]
            if m == "ratio":
                # log2 of the ratio, white at 1 (as good as greedy), blue better, red worse.
                lz = np.log2(np.clip(z, 1 / 32, 4))
                norm = TwoSlopeNorm(vcenter=0.0, vmin=-5.0, vmax=2.0)
                im = ax.imshow(lz, origin="lower", cmap="RdBu_r", norm=norm, aspect="auto")
            else:
                lim = max(0.01, float(np.nanmax(np.abs(z))))
                norm = TwoSlopeNorm(vcenter=0.0, vmin=-lim, vmax=lim)
                im = ax.imshow(z, origin="lower", cmap="RdBu_r", norm=norm, aspect="auto")
            for b in range(1, len(hs)):
                ax.axvline(b * len(ps) - 0.5, color="k", lw=1.2)
            for b in range(1, len(ks)):
                ax.axhline(b * len(cs) - 0.5, color="k", lw=1.2)
            ax.set_xticks(range(len(hs) * len(ps)), [f"{p:g}" for _ in hs for p in ps], fontsize=6, rotation=90)
            ax.set_yticks(range(len(ks) * len(cs)), [f"{c:g}" for _ in ks for c in cs], fontsize=6)
            ax.set_xlabel("p_new_de (per tick) within blocks of hazard " + ", ".join(f"{h:g}" for h in hs))
            ax.set_ylabel("C (carriers) within blocks of kappa " + ", ".join(f"{k:g}" for k in ks))
            ax.set_title(f"{pol}: {label}", fontsize=10)
            bar = fig.colorbar(im, ax=ax, label=label)
            if m == "ratio":
                ticks = [-5, -4, -3, -2, -1, 0, 1, 2]
                bar.set_ticks(ticks, labels=[f"{2.0**t:g}" for t in ticks])
    fig.suptitle(
        "Paired difference to greedy on the same seeded episodes, every setting of the grid"
        + (f"\nmade by: {command}" if command else ""),
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.5 / fig.get_figheight()))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, out, dpi=110)
    return out


def summary_markdown(rows: list[dict[str, Any]], policies: list[str], baseline: dict[str, float] | None = None) -> str:
    """Per policy over the grid: how often it is at most half of greedy's time in
    system, never worse on misses, and the spread of the ratio."""
    lines = [
        "| policy | settings | TiS ratio to greedy: median (min - max) | settings with TiS <= 0.5 greedy "
        "| settings with miss rate > greedy's (paired 95% CI above 0) | mean miss rate (greedy) |",
        "|---|---|---|---|---|---|",
    ]
    for pol in policies:
        t = paired(rows, pol)
        ratio = np.array([s["mean_latency_ratio"] for s in t])
        worse = sum(1 for s in t if s["miss_rate_diff"][0] - s["miss_rate_diff"][1] > 0)
        miss = np.mean([s["miss_rate"] for s in t])
        miss_g = np.mean([s["miss_rate_greedy"] for s in t])
        lines.append(
            f"| {pol} | {len(t)} | {np.median(ratio):.3f} ({ratio.min():.3f} - {ratio.max():.3f}) "
            f"| {int((ratio <= 0.5).sum())} | {worse} | {miss:.4f} ({miss_g:.4f}) |"
        )
    return "\n".join(lines) + "\n"


def gap_markdown(rows: list[dict[str, Any]], policies: list[str], reference: str = "oracle") -> str:
    """What the local policies lose to ``reference`` (the oracle): per policy and swarm
    size, the median ratio of time in system over the settings (paired episodes)."""
    sizes = sorted({r["num_carriers"] for r in rows if "num_carriers" in r})
    head = " | ".join(f"C {c:g}" for c in sizes)
    lines = [
        f"| policy | TiS / {reference}'s: median (max) over all settings | {head} |",
        "|---|---|" + "---|" * len(sizes),
    ]
    for pol in policies:
        t = paired(rows, pol, reference=reference)
        if not t:
            continue
        ratio = np.array([s["mean_latency_ratio"] for s in t])
        by_c = [np.median([s["mean_latency_ratio"] for s in t if s.get("num_carriers") == c]) for c in sizes]
        lines.append(
            f"| {pol} | {np.median(ratio):.2f} ({ratio.max():.2f}) | " + " | ".join(f"{v:.2f}" for v in by_c) + " |"
        )
    return "\n".join(lines) + "\n"
