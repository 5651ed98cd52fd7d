"""A training study: several algorithms ("arms") x several seeds at one budget, with
learning curves measured in the paper's terms (``xsycon study``).

A study file::

    [study]
    budget = 4_000_000            # agent-steps per run, the same for every arm
    seeds = [0, 1, 2]
    eval_every = 1_000_000        # checkpoints evaluated for the learning curves
    eval_episodes = 10            # seeded episodes per checkpoint (the same for every run)
    eval_seed = 1000
    out_dir = "runs/study"        # relative to the working directory

    [[arm]]
    name = "PPO"
    config = "../train/ppo_baseline.toml"   # a training config, relative to this file

    [[arm]]
    name = "MAPPO"
    config = "../train/ppo_baseline.toml"
    ppo = { algorithm = "MAPPO" }           # tables laid over the training config

Every run is ``out_dir/<arm>/seed<k>`` (an ``xsycon train`` folder); a finished run
(its model.zip exists) is not trained again, and evaluated checkpoints are kept in
``curves.csv``, so an interrupted study resumes where it stopped. Each checkpoint is
evaluated on the run's own env config (``env.toml``) over the same seeded episodes as
greedy and the oracle, whose values are the reference lines.
"""

from __future__ import annotations

import csv
import json
import re
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from baselines.run_folder import held
from baselines.saving import write_csv
from baselines.train import (
    NUMBER_RULES,
    check_ppo_memory,
    env_config,
    load_training_config,
    number_error,
    read_tables,
    whole,
)
from xsycon_env.files import write_text

STUDY_KEYS = {"budget", "seeds", "eval_every", "eval_episodes", "eval_seed", "out_dir"}
ARM_KEYS = {"name", "config", "env", "vec", "ppo", "train", "distribution"}
CURVE_COLUMNS = ["arm", "seed", "agent_steps", "wall_seconds", "miss_rate", "mean_latency", "mean_ttfr"]
#: The reference policies every study measures on its first arm's env config.
REFERENCES = ("greedy", "oracle")


#: The [study] numbers, as :data:`baselines.train.NUMBER_RULES` (the budget and the seeds
#: are a training run's).
STUDY_RULES = {
    "budget": NUMBER_RULES[("train", "total_timesteps")],
    "eval_every": whole(1),
    "eval_episodes": whole(1),
    "eval_seed": NUMBER_RULES[("vec", "seed")],
    "seeds": NUMBER_RULES[("train", "seed")],
}


def _whole(path: Path, key: str, value: Any) -> int:
    problem = number_error(value, STUDY_RULES[key])
    if problem:
        raise ValueError(f"{path}: [study] {key}: {problem}")
    return value


def load_study(path: str | Path) -> dict[str, Any]:
    """Read and check a study file (see the module doc)."""
    path = Path(path)
    doc = read_tables(path, {"study", "arm"})
    study = dict(doc.get("study", {}))
    bad = set(study) - STUDY_KEYS
    if bad:
        raise ValueError(f"{path}: unknown [study] keys {sorted(bad)}; expected {sorted(STUDY_KEYS)}")
    out = {
        "budget": _whole(path, "budget", study.get("budget", 4_000_000)),
        "eval_every": _whole(path, "eval_every", study.get("eval_every", 1_000_000)),
        "eval_episodes": _whole(path, "eval_episodes", study.get("eval_episodes", 10)),
        "eval_seed": _whole(path, "eval_seed", study.get("eval_seed", 1000)),
        "out_dir": Path(study.get("out_dir", "runs/study")),
        "path": path,
    }
    seeds = study.get("seeds", [0, 1, 2])
    if not isinstance(seeds, list) or not seeds:
        raise ValueError(f"{path}: [study] seeds: expected a list of training seeds, got {seeds!r}")
    out["seeds"] = [_whole(path, "seeds", s) for s in seeds]
    arms = doc.get("arm", [])
    if not isinstance(arms, list) or not arms:
        raise ValueError(f"{path}: expected at least one [[arm]] table")
    names = set()
    for i, arm in enumerate(arms):
        bad = set(arm) - ARM_KEYS
        if bad:
            raise ValueError(f"{path}: [[arm]] {i + 1}: unknown keys {sorted(bad)}; expected {sorted(ARM_KEYS)}")
        for key in ("name", "config"):
            if not isinstance(arm.get(key), str) or not arm[key]:
                raise ValueError(f'{path}: [[arm]] {i + 1}: expected {key} = "..."')
        if arm["name"] in names:
            raise ValueError(f"{path}: [[arm]] {i + 1}: name {arm['name']!r} is used twice")
        names.add(arm["name"])
        config = path.parent / arm["config"]
        if not config.is_file():
            raise ValueError(f"{path}: [[arm]] {arm['name']!r}: config {arm['config']!r}: no such file ({config})")
        arm["config"] = config
    out["arms"] = arms
    for arm in arms:
        # Each arm's training config with its tables laid over it, checked now rather
        # than when its first run starts, after the arms before it have trained.
        try:
            cfg = load_training_config(arm["config"], arm_overrides(out, arm))
            check_ppo_memory(cfg, env_config(cfg))
        except (ValueError, MemoryError) as e:
            raise type(e)(f"{path}: [[arm]] {arm['name']!r}: {e}") from None
    return out


def slug(name: str) -> str:
    """A folder name for an arm."""
    return re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").lower()


def run_dir(study: dict[str, Any], arm: dict[str, Any], seed: int) -> Path:
    return study["out_dir"] / slug(arm["name"]) / f"seed{seed}"


def arm_overrides(study: dict[str, Any], arm: dict[str, Any]) -> dict[str, Any]:
    """The tables an arm lays over its training config, plus the study's checkpoints."""
    over = {k: v for k, v in arm.items() if k not in ("name", "config")}
    train = dict(over.get("train", {}), checkpoint_every=study["eval_every"])
    return {**over, "train": train}


def run_spec(study: dict[str, Any], arm: dict[str, Any], seed: int) -> dict[str, Any]:
    """What makes a run: recorded in its folder, so that a changed study is not mixed
    with runs of the old one."""
    return {
        "arm": arm["name"],
        "config": arm["config"].read_text(),  # the training file's text: the same wherever it is
        "overrides": arm_overrides(study, arm),
        "budget": study["budget"],
        "seed": seed,
    }


def checkpoints(run: Path) -> list[tuple[int, Path]]:
    """A finished run's evaluated points: (agent-steps, model) for each checkpoint and the end."""
    points = {int(p.stem.split("_")[1]): p for p in (run / "checkpoints").glob("model_*_steps.zip")}
    points[int(_timing(run)["agent_steps"])] = run / "model.zip"  # the end (a checkpoint there is the same model)
    return sorted(points.items())


def _timing(run: Path) -> dict[str, Any]:
    """A finished run's timing.toml (agent_steps, wall_seconds)."""
    return tomllib.loads((run / "timing.toml").read_text())


def _read_csv(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _append(path: Path, columns: list[str], row: dict[str, Any]) -> None:
    new = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        if new:
            w.writeheader()
        w.writerow(row)


def _evaluate(config: Any, policy: str, study: dict[str, Any]) -> dict[str, float]:
    from baselines.evaluate import run_episodes

    rows = run_episodes(config, policy, study["eval_episodes"], study["eval_seed"], progress=False)
    return {m: float(np.mean([r[m] for r in rows])) for m in ("miss_rate", "mean_latency", "mean_ttfr")}


def run_study(path: str | Path, progress: bool = True) -> Path:
    """Train every arm at every seed (skipping finished runs), evaluate every checkpoint
    (skipping evaluated ones), and write ``curves.csv``, ``references.csv``,
    ``study.md`` and ``learning_curves.png`` into the study's folder; returns the folder.
    A study another process is running in the same folder is refused."""
    study = load_study(path)
    with held(study["out_dir"], "study", lock_name="study.lock") as out:
        return _run_study(study, out, progress)


def _run_study(study: dict[str, Any], out: Path, progress: bool) -> Path:
    from tqdm.auto import tqdm

    from baselines.train import train
    from xsycon_env import Config

    runs = [(arm, seed) for arm in study["arms"] for seed in study["seeds"]]
    trained = set()
    for i, (arm, seed) in enumerate(runs):
        d = run_dir(study, arm, seed)
        spec = run_spec(study, arm, seed)
        made = d / "study_run.json"
        if made.exists() and json.loads(made.read_text()) != spec:
            raise ValueError(
                f"{d}: made by another version of arm {arm['name']!r} (its study_run.json differs from "
                f"{study['path']}: budget, config or tables); remove the folder or choose another out_dir"
            )
        if made.exists() and (d / "model.zip").exists():
            continue  # finished: study_run.json is written after the run's last file
        trained.add((arm["name"], str(seed)))
        print(f"study: run {i + 1}/{len(runs)}: {arm['name']}, seed {seed}, {study['budget']:,} agent-steps")
        try:
            train(
                arm["config"],
                out_dir=d,
                total_timesteps=study["budget"],
                seed=seed,
                overrides=arm_overrides(study, arm),
                progress=progress,
                # Unfinished by the study's own mark (study_run.json), whatever is in it.
                force=True,
            )
        except KeyboardInterrupt as e:
            raise KeyboardInterrupt(
                f"{e}; the finished runs are kept in {out} (run the study again to go on)"
            ) from None
        made.write_text(json.dumps(spec, indent=1) + "\n")
    curves_csv = out / "curves.csv"
    if trained and curves_csv.exists():  # a run trained afresh: its earlier model's points are not its own
        kept = [r for r in _read_csv(curves_csv) if (r["arm"], r["seed"]) not in trained]
        write_csv(curves_csv, CURVE_COLUMNS, kept)  # the other runs' points, never half of them
    done = {(r["arm"], int(r["seed"]), int(r["agent_steps"])) for r in _read_csv(curves_csv)}
    todo = [
        (arm, seed, steps, model)
        for arm, seed in runs
        for steps, model in checkpoints(run_dir(study, arm, seed))
        if (arm["name"], seed, steps) not in done
    ]
    for i, (arm, seed, steps, model) in enumerate(
        tqdm(todo, desc="study: checkpoints", unit="model", disable=not progress)
    ):
        d = run_dir(study, arm, seed)
        timing = _timing(d)
        config = Config.from_toml((d / "env.toml").read_text())
        row = {
            "arm": arm["name"],
            "seed": seed,
            "agent_steps": steps,
            # wall time to this point, at the run's mean speed
            "wall_seconds": round(float(timing["wall_seconds"]) * steps / int(timing["agent_steps"]), 1),
        }
        try:
            values = _evaluate(config, str(model), study)
        except KeyboardInterrupt:
            raise KeyboardInterrupt(
                f"{i} of {len(todo)} checkpoints evaluated this time are kept in {curves_csv} "
                "(run the study again to go on)"
            ) from None
        _append(curves_csv, CURVE_COLUMNS, {**row, **values})
    refs_csv = out / "references.csv"
    have = {r["policy"] for r in _read_csv(refs_csv)}
    first = Config.from_toml((run_dir(study, study["arms"][0], study["seeds"][0]) / "env.toml").read_text())
    for policy in REFERENCES:
        if policy not in have:
            t0 = time.perf_counter()
            values = _evaluate(first, policy, study)
            _append(
                refs_csv,
                ["policy", "miss_rate", "mean_latency", "mean_ttfr", "seconds"],
                {"policy": policy, **values, "seconds": round(time.perf_counter() - t0, 1)},
            )
    curves, refs = _read_csv(curves_csv), {r["policy"]: r for r in _read_csv(refs_csv)}
    write_text(out / "study.md", study_markdown(study, curves, refs))
    learning_curves(study, curves, refs, out / "learning_curves.png")
    return out


def _final(study: dict[str, Any], curves: list[dict[str, Any]], arm: str) -> list[dict[str, Any]]:
    """Each seed's last evaluated point of an arm."""
    last: dict[int, dict[str, Any]] = {}
    for r in curves:
        if r["arm"] == arm and (
            int(r["seed"]) not in last or int(r["agent_steps"]) > int(last[int(r["seed"])]["agent_steps"])
        ):
            last[int(r["seed"])] = r
    return [last[s] for s in sorted(last)]


def study_markdown(study: dict[str, Any], curves: list[dict[str, Any]], refs: dict[str, Any]) -> str:
    """The study's table: per arm, the final time in system and miss rate (mean over
    seeds, 95% t interval across seeds, and every seed's value), and the training speed."""
    from xsycon_env.stats import mean_ci

    lines = [
        f"Budget {study['budget']:,} agent-steps per run; seeds {study['seeds']}; each model evaluated on "
        f"{study['eval_episodes']} seeded episodes (seeds {study['eval_seed']}+). "
        f"Intervals: 95% t over the seeds (n = {len(study['seeds'])}).",
        "",
        "| arm | time in system (ticks) | per seed | miss rate | wall minutes per run | agent-steps/s |",
        "|---|---|---|---|---|---|",
    ]
    for arm in study["arms"]:
        rows = _final(study, curves, arm["name"])
        if not rows:
            continue
        lat = [float(r["mean_latency"]) for r in rows]
        miss = [float(r["miss_rate"]) for r in rows]
        wall = [float(r["wall_seconds"]) for r in rows]
        steps = [int(r["agent_steps"]) for r in rows]
        lm, lh = mean_ci(lat)
        mm, mh = mean_ci(miss)
        lines.append(
            f"| {arm['name']} | {lm:.1f} ± {lh:.1f} | {', '.join(f'{x:.1f}' for x in lat)} | {mm:.3f} ± {mh:.3f} | "
            f"{np.mean(wall) / 60:.1f} | {np.sum(steps) / np.sum(wall):,.0f} |"
        )
    for name, r in refs.items():
        lines.append(f"| {name} (reference) | {float(r['mean_latency']):.1f} | | {float(r['miss_rate']):.3f} | | |")
    return "\n".join(lines) + "\n"


def learning_curves(study: dict[str, Any], curves: list[dict[str, Any]], refs: dict[str, Any], out: Path) -> Path:
    """Time in system and miss rate against agent-steps: each arm's mean over seeds with
    the range of the seeds shaded, greedy's and the oracle's values as dashed lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from xsycon_env.figures import save_figure

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for key, ax, label in (
        ("mean_latency", axes[0], "time in system (ticks)"),
        ("miss_rate", axes[1], "miss rate (missed / spawned)"),
    ):
        for arm in study["arms"]:
            rows = [r for r in curves if r["arm"] == arm["name"]]
            if not rows:
                continue
            steps = sorted({int(r["agent_steps"]) for r in rows})
            values = [[float(r[key]) for r in rows if int(r["agent_steps"]) == s] for s in steps]
            x = np.array(steps) / 1e6
            ax.plot(x, [np.mean(v) for v in values], "o-", label=f"{arm['name']} (mean of {len(study['seeds'])})")
            ax.fill_between(x, [min(v) for v in values], [max(v) for v in values], alpha=0.2)
        for (name, r), style in zip(refs.items(), ("--", ":")):
            ax.axhline(float(r[key]), color="k", ls=style, label=f"{name} ({float(r[key]):.3g})")
        ax.set(xlabel="agent-steps (millions)", ylabel=label)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(
        f"Learning curves at one budget ({study['budget'] / 1e6:g}M agent-steps), shaded: range over seeds "
        f"{study['seeds']}; {study['eval_episodes']} evaluation episodes per point\n"
        f"made by: xsycon study {study['path']}"
    )
    fig.tight_layout()
    save_figure(fig, out, dpi=120)
    return out
