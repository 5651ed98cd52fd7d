"""The `xsycon` command line: run, sweep, validate, render, snapshot, view, train, eval, study, figures."""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import os
import sys
from pathlib import Path
from typing import Any

import tomllib


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """`--set key=value` items as nested overrides. Values are read as TOML values
    (`kappa=1.2`, `reward.team=true`); a bare word is a string (`diffusion=vonneumann4`).
    Raises ValueError naming the item when one is malformed or contradicts another."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected key=value, e.g. --set kappa=1.2")
        key, raw = (s.strip() for s in item.split("=", 1))
        if not key or any(not part for part in key.split(".")):
            raise ValueError(f"--set {item!r}: expected a key before '=', e.g. --set kappa=1.2")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        node = out
        *parents, last = key.split(".")
        for i, p in enumerate(parents):
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"--set {item!r}: {'.'.join(parents[: i + 1])} was set to a value, it has no keys")
        if isinstance(node.get(last), dict):
            raise ValueError(f"--set {item!r}: {key} is a table of keys (set {key}.KEY=VALUE)")
        node[last] = value
    return out


def _config(path: str | None, sets: list[str] | None):
    from xsycon_env import find_config, load_config

    return load_config(find_config(path) if path else None, **parse_set(sets))


def _print_metrics(summary: dict[str, Any]) -> None:
    width = max(len(k) for k in summary)
    for k, v in summary.items():
        print(f"{k:<{width}}  {v:.6g}" if isinstance(v, float) else f"{k:<{width}}  {v}")


def cmd_run(args: argparse.Namespace) -> int:
    from xsycon_env import Simulation
    from xsycon_env.progress import step_with_bar

    cfg = _config(args.config, args.set)
    events, logged = None, False
    if args.events:
        # Opened before the run, so that a path that cannot be written fails at once.
        Path(args.events).parent.mkdir(parents=True, exist_ok=True)
        events = open(args.events, "w", newline="")  # noqa: SIM115 (closed below)
    try:
        sim = Simulation(cfg, args.seed, record_events=events is not None)
        step_with_bar(sim, cfg.max_ticks, desc="run")
        summary = sim.summary()
        _print_metrics(summary)
        if events is not None:
            ev = sim.events()
            cols = list(ev)
            try:
                w = csv.writer(events)
                w.writerow(cols)
                for row in zip(*(ev[c].tolist() for c in cols)):
                    w.writerow(row)
                events.close()
                logged = True
            except OSError as e:
                # A full disk: the error names the file.
                raise OSError(e.errno, e.strerror, args.events) from e
            print(f"per-demand log: {args.events} ({len(ev['id'])} demands)")
    finally:
        if events is not None:
            with contextlib.suppress(OSError):  # closed above, or failed and reported
                events.close()
            if not logged:
                # Stopped (Ctrl-C, a full disk) before the log was whole: no empty or half
                # log is left behind.
                Path(args.events).unlink(missing_ok=True)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from xsycon_env import find_config, run_sweep

    path = find_config(args.config)
    if args.ray:
        from xsycon_env.ray_sweep import run_sweep_on_ray

        report = run_sweep_on_ray(
            path, args.out, args.ray, resume=args.resume, force=args.force, seeds=args.seeds, num_cpus=args.jobs
        )
    else:
        report = run_sweep(
            path, args.out, jobs=args.jobs, resume=args.resume, force=args.force, seeds=args.seeds, progress=True
        )
    if report.get("torn_rows_dropped"):
        print(f"dropped {report['torn_rows_dropped']} last row cut short by an earlier interruption; it is run again")
    print(
        f"{report['written']} runs written, {report['skipped']} kept from before, "
        f"{report['total']} in the sweep -> {args.out}"
    )
    if report["failures"]:
        print(
            f"{len(report['failures'])} runs failed (their rows are missing; the rest are kept):",
            file=sys.stderr,
        )
        for f in report["failures"][:20]:
            print(f"  {f}", file=sys.stderr)
        return 1
    if report["interrupted"]:
        kept = report["written"] + report["skipped"]
        seeds = f" --seeds {args.seeds}" if args.seeds else ""
        raise KeyboardInterrupt(
            f"{kept} of {report['total']} runs are in {args.out}; to finish: "
            f"xsycon sweep {args.config} --out {args.out}{seeds} --resume"
        )
    return 0


def validation_table(rows: list[dict[str, Any]], threshold: float = 3.0) -> list[dict[str, Any]]:
    """Per metric: number of settings, count and share with |t| > threshold, mean t, worst."""
    metrics = list(rows[0]["metrics"])
    table = []
    for m in metrics:
        ts = [r["metrics"][m][2] for r in rows]
        finite = [t for t in ts if math.isfinite(t)]
        worst = max(rows, key=lambda r: abs(r["metrics"][m][2]))
        wt = worst["metrics"][m]
        table.append(
            {
                "metric": m,
                "settings": len(ts),
                "over": sum(abs(t) > threshold for t in ts),
                "mean_t": sum(finite) / len(finite) if finite else float("nan"),
                "worst": (
                    f"t={wt[2]:+.2f} at C={worst['num_carriers']}, p_new_de={worst['p_new_de']}, "
                    f"hazard={worst['hazard']}, kappa={worst['kappa']} (ours {wt[0]:.4g}, reference {wt[1]:.4g})"
                ),
            }
        )
    return table


def cmd_validate(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from xsycon_env import validate
    from xsycon_env.progress import advance

    cfg = _config(args.config, args.set)
    bar = None

    def progress(done: int, total: int) -> None:
        # Opened on the first report, so that an error before any run prints no bar.
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, unit="run", desc="validate", mininterval=1.0)
        advance(bar, done)

    try:
        rows = validate(
            Path(args.reference),
            cfg,
            seeds=args.seeds,
            seed_start=args.seed_start,
            jobs=args.jobs,
            progress=progress,
        )
    finally:
        if bar is not None:
            bar.close()
    table = validation_table(rows)
    pairs = sum(t["settings"] for t in table)
    over = sum(t["over"] for t in table)
    lines = [
        f"reference: {args.reference}; {len(rows)} settings x {args.seeds} seeds (ours, seeds "
        f"{args.seed_start}..{args.seed_start + args.seeds - 1}) vs the reference's runs; "
        "Welch's t per (setting, metric)",
        "",
        "| metric | settings | abs(t) > 3 | mean t | worst setting |",
        "|---|---|---|---|---|",
    ]
    for t in table:
        lines.append(f"| {t['metric']} | {t['settings']} | {t['over']} | {t['mean_t']:+.3f} | {t['worst']} |")
    lines.append("")
    lines.append(f"all pairs: {over} of {pairs} ({100 * over / pairs:.2f}%) with abs(t) > 3")
    ok = over <= 0.03 * pairs and all(abs(t["mean_t"]) <= 0.4 for t in table)
    lines.append(
        f"criterion (<= 3% of pairs with abs(t) > 3 and abs(mean t) <= 0.4 per metric): {'PASS' if ok else 'FAIL'}"
    )
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text + "\n")
    if args.detail:
        with open(args.detail, "w", newline="") as f:
            w = csv.writer(f)
            metrics = list(rows[0]["metrics"])
            w.writerow(
                ["num_carriers", "p_new_de", "hazard", "kappa"]
                + [f"{m}_{k}" for m in metrics for k in ("ours", "reference", "t")]
            )
            for r in rows:
                w.writerow(
                    [r["num_carriers"], r["p_new_de"], r["hazard"], r["kappa"]]
                    + [v for m in metrics for v in r["metrics"][m]]
                )
    return 0 if ok or not args.check else 1


def cmd_render(args: argparse.Namespace) -> int:
    from baselines import make_policy
    from baselines.evaluate import policy_label
    from xsycon_env.render import check_animation_path, render_episode

    check_animation_path(args.out)  # before any work: a bad name or a missing ffmpeg
    config = _config(args.config, args.set)
    policy = make_policy(args.policy, config, seed=args.seed)
    if getattr(policy, "needs_worlds", False):
        raise ValueError(
            f"--policy {args.policy}: acts on the whole world's state, not on each carrier's observation, "
            "so it runs in xsycon eval, not in render"
        )
    observation = getattr(policy, "observation", None)
    if observation is not None:
        config = config.replace(observation=observation)  # a learned model's own inputs
    path, frames, interrupted = render_episode(
        config,
        policy.act_dict,
        args.out,
        seed=args.seed,
        max_frames=args.frames,
        every=args.every,
        fps=args.fps,
        label=policy_label(args.policy),
    )
    if interrupted:
        raise KeyboardInterrupt(f"wrote the {frames} frames drawn so far to {path}")
    print(f"wrote {path} ({frames} frames)")
    return 0


def view_policies(models: str | None) -> dict:
    """The view's policy picker: the built-in greedy controller, random, and every
    model.zip under ``models`` (named by its folder). A folder named must exist; the
    default, ``results/``, may not (a plain install run elsewhere)."""
    from baselines import make_policy

    policies: dict = {"greedy": None, "random": lambda cfg, seed: make_policy("random", cfg, seed)}
    root = Path(models or "results")
    if models is not None and not root.is_dir():
        raise ValueError(f"--models {models}: no such folder (expected the folder searched for model.zip files)")
    for path in sorted(root.glob("**/model.zip")) if root.is_dir() else []:
        name = str(path.parent.relative_to(root)) if path.parent != root else path.stem
        policies[name] = lambda cfg, seed, p=str(path): make_policy(p, cfg, seed)
    return policies


def cmd_view(args: argparse.Namespace) -> int:
    from xsycon_env.view import serve

    serve(
        _config(args.config, args.set),
        view_policies(args.models),
        host=args.host,
        port=args.port,
        open_browser=not args.no_browser,
        seed=args.seed,
    )
    return 0


def cmd_snapshot(args: argparse.Namespace) -> int:
    from xsycon_env.figures import command_line, snapshot

    title = Path(args.config).stem if args.config else "paper defaults"
    cfg = _config(args.config, args.set)
    path = snapshot(cfg, args.tick, args.out, seed=args.seed, title=f"{title}:", made_by=command_line())
    print(f"wrote {path}")
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    from xsycon_env.figures import make_figures

    for p in make_figures(args.runs, args.out, reference=args.reference):
        print(f"wrote {p}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from xsycon_env import find_config
    from xsycon_env.files import read_toml

    path = find_config(args.config)
    rllib = "rllib" in read_toml(path)
    if rllib:  # RLlib's multi-agent PPO (on a local Ray or a cluster)
        from baselines.rllib_train import train_rllib

        out = train_rllib(
            path, out_dir=args.out, total_timesteps=args.timesteps, seed=args.seed, address=args.ray, force=args.force
        )
    else:  # Stable-Baselines3 over the Rust VecEnv
        from baselines.train import train

        if args.ray:
            raise ValueError(
                f"--ray: {path} trains with Stable-Baselines3 on this machine; --ray is for [rllib] configs"
            )
        out = train(path, out_dir=args.out, total_timesteps=args.timesteps, seed=args.seed, force=args.force)
    print(f"model: {out}")
    return 0


def cmd_study(args: argparse.Namespace) -> int:
    from baselines.study import run_study
    from xsycon_env import find_config

    out = run_study(find_config(args.config))
    print((out / "study.md").read_text(), end="")
    print(f"wrote {out / 'study.md'}, {out / 'learning_curves.png'}, {out / 'curves.csv'}")
    return 0


def cmd_distill(args: argparse.Namespace) -> int:
    from baselines.distill import distill, rule_text
    from baselines.grid_eval import GREEDY_ONLY, grid_settings
    from xsycon_env import config_path, find_config

    config, _, settings = grid_settings(find_config(args.grid) if args.grid else config_path("paper_sweep.toml"))
    # A learned policy never reads greedy's keys: watch it once per setting of the others.
    distinct = list({tuple((k, v) for k, v in s.items() if k not in GREEDY_ONLY): None for s in settings})
    doc = distill(args.model, args.out, [dict(s) for s in distinct], config, max_leaves=args.leaves, ticks=args.ticks)
    print(rule_text(doc))
    print(f"agreement with the model's behaviours: {doc['agreement']:.3f} over {doc['samples']:,} carrier-ticks")
    print(f"wrote {args.out}")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from baselines.evaluate import evaluate_cli
    from xsycon_env import find_config

    # As in every other subcommand: `configs/NAME` is the shipped config when there is no
    # such file here (a plain install, run from another folder).
    args.configs = [str(find_config(c)) for c in args.configs]
    if args.grid:
        args.grid = str(find_config(args.grid))
    return evaluate_cli(args)


def cmd_theory(args: argparse.Namespace) -> int:
    from xsycon_env.theory import profile_report

    path, table = profile_report(args.out)
    print(table)
    print(f"wrote {path}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from xsycon_env.paper import report

    text = report(args.runs, args.reference)
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from xsycon_env.benchmark import main as bench

    unknown = set(args.which) - {"env", "vec"}
    if unknown:
        raise ValueError(f"unknown benchmark(s) {sorted(unknown)}; expected env, vec")
    bench(args.which)
    return 0


SEED_MAX = 2**64 - 1


def whole(minimum: int = 0, maximum: int | None = None, note: str = ""):
    """An argparse type: a whole number in [minimum, maximum], with a plain-words error."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < minimum or (maximum is not None and v > maximum):
            bound = f"from {minimum} to {maximum}" if maximum is not None else f">= {minimum}"
            raise argparse.ArgumentTypeError(f"expected a whole number {bound}{note}, got {v}")
        return v

    return parse


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``xsycon run: argument --seed: expected ...``."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from xsycon_env import __version__

    p = Parser(prog="xsycon", description=__doc__)
    p.add_argument("--version", action="version", version=f"xsycon {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    seed = whole(0, SEED_MAX)
    jobs_help = "worker threads (default 2; 0 = one per core)"

    def config_args(sp: argparse.ArgumentParser, positional: bool = True) -> None:
        if positional:
            sp.add_argument("config", nargs="?", help="TOML config (overrides over configs/paper.toml); default: paper")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one config key (repeatable)")

    sp = sub.add_parser("run", help="one run of the reference model; prints its metrics")
    config_args(sp)
    sp.add_argument("--seed", type=seed, default=1, help="run seed (default 1)")
    sp.add_argument("--events", metavar="FILE.csv", help="write the per-demand log to this CSV")
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("sweep", help="a grid of settings x seeds, in parallel, to CSV")
    sp.add_argument("config", help="sweep file, e.g. configs/paper_sweep.toml")
    sp.add_argument("--out", required=True, metavar="FILE.csv", help="the CSV to write (one row per run)")
    sp.add_argument("--seeds", type=whole(1), help="seeds per setting (default: the file's)")
    sp.add_argument("--jobs", type=whole(0), default=2, help=jobs_help)
    sp.add_argument("--resume", action="store_true", help="keep the rows already in --out and run only the rest")
    sp.add_argument("--force", action="store_true", help="overwrite --out even if it already holds rows")
    sp.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run on Ray: 'local' (start an instance here, --jobs CPUs), 'auto' (the cluster this machine joined) "
        "or a cluster address; needs pip install 'xsycon[ray]'",
    )
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("validate", help="Welch's t against a BehaviorSpace reference table")
    sp.add_argument("--reference", required=True, metavar="FILE.csv", help="the reference model's BehaviorSpace table")
    sp.add_argument("--config", help="base config (default: paper)")
    config_args(sp, positional=False)
    sp.add_argument(
        "--seeds",
        type=whole(2, note=" (Welch's t needs a variance)"),
        default=10,
        help="our seeds per setting (default 10)",
    )
    sp.add_argument("--seed-start", type=seed, default=1, help="first of our seeds (default 1)")
    sp.add_argument("--jobs", type=whole(0), default=2, help=jobs_help)
    sp.add_argument("--markdown", metavar="FILE.md", help="also write the table as Markdown")
    sp.add_argument("--detail", metavar="FILE.csv", help="per-setting means and t statistics")
    sp.add_argument("--check", action="store_true", help="exit 1 if the fidelity criterion fails")
    sp.set_defaults(func=cmd_validate)

    sp = sub.add_parser("render", help="an animation of an episode (.gif or .mp4)")
    config_args(sp)
    sp.add_argument("--policy", default="greedy", help="greedy, random, or a model .zip from xsycon train")
    sp.add_argument(
        "--out", required=True, metavar="FILE.gif", help="the animation to write: .gif, or .mp4 (needs ffmpeg)"
    )
    sp.add_argument("--seed", type=seed, default=1, help="episode seed (default 1)")
    sp.add_argument("--frames", type=whole(1), default=300, help="frames at most (default 300)")
    sp.add_argument("--every", type=whole(1), default=2, help="ticks per frame (default 2)")
    sp.add_argument("--fps", type=whole(1, 1000), default=15, help="frames per second of the animation (default 15)")
    sp.set_defaults(func=cmd_render)

    sp = sub.add_parser("view", help="the interactive view in the browser (NetLogo's interface, live)")
    config_args(sp)
    sp.add_argument("--port", type=whole(1, 65535), default=8000, help="port to serve on (default 8000)")
    sp.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    sp.add_argument("--no-browser", action="store_true", help="do not open the page in a browser")
    sp.add_argument("--models", help="folder searched for model.zip files (default results/, if there)")
    sp.add_argument("--seed", type=seed, default=1, help="the seed of every setup (default 1)")
    sp.set_defaults(func=cmd_view)

    sp = sub.add_parser("snapshot", help="the world at a tick, as a PNG")
    config_args(sp)
    sp.add_argument("--tick", type=whole(0), required=True, help="draw the world after this many ticks")
    sp.add_argument("--out", required=True, metavar="FILE.png", help="the PNG to write")
    sp.add_argument("--seed", type=seed, default=1, help="run seed (default 1)")
    sp.set_defaults(func=cmd_snapshot)

    sp = sub.add_parser("figures", help="the paper's figures from a sweep CSV")
    sp.add_argument("runs", metavar="RUNS.csv", help="a sweep CSV from xsycon sweep")
    sp.add_argument("--out", required=True, metavar="DIR", help="folder for the PNGs and their data CSVs")
    sp.add_argument("--reference", metavar="FILE.csv", help="BehaviorSpace table to overlay")
    sp.set_defaults(func=cmd_figures)

    sp = sub.add_parser("theory", help="the field's decay length vs sqrt(D / lambda), with a figure")
    sp.add_argument("--out", required=True, metavar="DIR", help="folder for the figure and its data")
    sp.set_defaults(func=cmd_theory)

    sp = sub.add_parser("report", help="the paper's findings (F1-F4, beaconing, bound) from a sweep CSV")
    sp.add_argument("runs", metavar="RUNS.csv", help="a sweep CSV from xsycon sweep")
    sp.add_argument("--reference", metavar="FILE.csv", help="BehaviorSpace table to compare with")
    sp.add_argument("--out", metavar="FILE.md", help="also write the report to this file")
    sp.set_defaults(func=cmd_report)

    sp = sub.add_parser("train", help="train a shared PPO policy over all carriers")
    sp.add_argument("config", help="training config, e.g. configs/train/ppo_baseline.toml")
    sp.add_argument("--out", help="output folder (default: the config's)")
    sp.add_argument("--timesteps", type=whole(1), help="override the budget (agent-steps)")
    sp.add_argument("--seed", type=seed, help="training seed (default: the config's)")
    sp.add_argument("--force", action="store_true", help="train over a finished run in the output folder")
    sp.add_argument(
        "--ray", metavar="ADDRESS", help="RLlib configs: local (default), auto or HOST:PORT of a Ray cluster"
    )
    sp.set_defaults(func=cmd_train)

    sp = sub.add_parser("eval", help="compare policies on the same seeded episodes")
    sp.add_argument("configs", nargs="*", help="env configs (default: the paper baseline, configs/baseline.toml)")
    sp.add_argument(
        "--policy",
        action="append",
        required=True,
        help="greedy, random, oracle, a model .zip or RLlib run, or a distilled rule .json (repeatable)",
    )
    sp.add_argument("--episodes", type=whole(1), default=10, help="episodes per policy and config (default 10)")
    sp.add_argument("--seed", type=seed, default=1000, help="seed of the first episode; episode i uses seed + i")
    sp.add_argument("--out", default="eval", help="output prefix for .csv and .md (default: eval)")
    sp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one key in every config")
    sp.add_argument(
        "--grid",
        metavar="SWEEP",
        help="evaluate on every setting of this sweep file's grid (e.g. configs/paper_sweep.toml), paired with "
        "greedy; writes OUT.csv, OUT.md and heat maps OUT.png",
    )
    sp.add_argument(
        "--turns",
        choices=["simultaneous", "sequential"],
        help="carriers decide from one snapshot per tick (simultaneous) or one at a time in the tick's random "
        "order, seeing the moves before them (sequential: the paper's controller); default: the config's env.turns",
    )
    sp.set_defaults(func=cmd_eval)

    sp = sub.add_parser("study", help="arms x seeds of training at one budget, with learning curves (resumes)")
    sp.add_argument("config", help="study file, e.g. configs/study/algorithms.toml")
    sp.set_defaults(func=cmd_study)

    sp = sub.add_parser("distill", help="fit a small readable rule (a decision tree) to a learned policy")
    sp.add_argument("model", help="a model .zip from xsycon train")
    sp.add_argument("--out", required=True, help="the rule's JSON, e.g. results/ppo_grid/distilled.json")
    sp.add_argument("--leaves", type=whole(2), default=16, help="at most this many leaves (default 16)")
    sp.add_argument(
        "--grid",
        default=None,
        help="sweep file whose settings the model is watched on (default: the paper's grid, configs/paper_sweep.toml)",
    )
    sp.add_argument("--ticks", type=whole(1), default=1500, help="ticks watched per setting (default 1500)")
    sp.set_defaults(func=cmd_distill)

    sp = sub.add_parser("bench", help="throughput of the ParallelEnv and the VecEnv (prints numbers)")
    sp.add_argument("which", nargs="*", help="env, vec (default: both)")
    sp.set_defaults(func=cmd_bench)
    return p


#: The optional extra (pyproject.toml) that installs each module a command may need.
MODULE_EXTRAS = {
    "stable_baselines3": "rl",
    "sb3_contrib": "rl",
    "tensorboard": "rl",
    "sklearn": "rl",
    "filelock": "rl",
    "torch": "rl",
    "ray": "ray",
    "pygame": "human",
    "starlette": "view",
    "uvicorn": "view",
    "websockets": "view",
}


def missing_extra(e: ImportError) -> str | None:
    """What to install for a module a command needs and this install lacks, or None."""
    # Only a missing package itself (`import sklearn.tree` without sklearn names
    # `sklearn`); a module missing inside an installed one is another problem.
    if isinstance(e, ModuleNotFoundError) and e.name in MODULE_EXTRAS:
        extra = MODULE_EXTRAS[e.name]
        return f"this needs {e.name}, from the {extra!r} extra: pip install 'xsycon[{extra}]'"
    return None


def main(argv: list[str] | None = None) -> int:
    """The command line. Every expected failure is one line on stderr and exit 2;
    Ctrl-C is one line saying what was kept, and exit 130."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "jobs", None) == 0:
        args.jobs = os.cpu_count() or 1
    if getattr(args, "seed", None) is not None and getattr(args, "episodes", None):
        if args.seed + args.episodes - 1 > SEED_MAX:
            parser.exit(
                2,
                f"xsycon {args.command}: --seed {args.seed} with --episodes {args.episodes} "
                f"would need seeds beyond {SEED_MAX}\n",
            )
    from xsycon_env import ConfigError, SetupError, TableError

    prefix = f"xsycon {args.command}"
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt as e:
        print(f"{prefix}: interrupted" + (f"; {e}" if str(e) else ""), file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`xsycon run | head -1`): stop quietly, as Unix tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except (
        ConfigError,
        SetupError,
        TableError,
        ValueError,
        TypeError,
        OSError,
        RuntimeError,
        MemoryError,
        ImportError,
        ConnectionError,
    ) as e:
        if os.environ.get("XSYCON_DEBUG"):
            raise
        message = str(e) or type(e).__name__
        if isinstance(e, OSError) and e.filename and e.strerror:
            message = f"{e.filename}: {e.strerror}"
        if isinstance(e, ImportError):
            message = missing_extra(e) or message
        print(f"{prefix}: {message.splitlines()[0] if message else message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
