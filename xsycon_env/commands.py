"""The `xsycon` commands, one function each (``cmd_run`` ... ``cmd_bench``), called by
:func:`xsycon_env.cli.main` with the parsed arguments; an expected failure is an
exception, which the command line turns into one line."""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import shlex
import sys
from pathlib import Path
from typing import Any

from xsycon_env.config import parse_set
from xsycon_env.files import remove_written, write_csv_rows, write_text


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
                # log is left behind (and a device named as the log stays).
                remove_written(args.events)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from xsycon_env import find_config, run_sweep

    path = find_config(args.config)
    # The same sweep either way: Ray or threads only decide where its runs are made.
    same = {"resume": args.resume, "force": args.force, "seeds": args.seeds, "overrides": parse_set(args.set)}
    if args.ray:
        from xsycon_env.ray_sweep import run_sweep_on_ray

        report = run_sweep_on_ray(path, args.out, args.ray, num_cpus=args.jobs, **same)
    else:
        report = run_sweep(path, args.out, jobs=args.jobs, progress=True, **same)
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
        sets = "".join(f" --set {shlex.quote(item)}" for item in args.set or [])
        raise KeyboardInterrupt(
            f"{kept} of {report['total']} runs are in {args.out}; to finish: "
            f"xsycon sweep {args.config} --out {args.out}{seeds}{sets} --resume"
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
        write_text(args.markdown, text + "\n")
    if args.detail:
        metrics = list(rows[0]["metrics"])
        write_csv_rows(
            args.detail,
            ["num_carriers", "p_new_de", "hazard", "kappa"]
            + [f"{m}_{k}" for m in metrics for k in ("ours", "reference", "t")],
            (
                [r["num_carriers"], r["p_new_de"], r["hazard"], r["kappa"]]
                + [v for m in metrics for v in r["metrics"][m]]
                for r in rows
            ),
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
    from xsycon_env.figures import command_line
    from xsycon_env.snapshot import snapshot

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
    # What both trainers take from the command line.
    run = {
        "out_dir": args.out,
        "total_timesteps": args.timesteps,
        "seed": args.seed,
        "force": args.force,
        "overrides": parse_set(args.set),
    }
    if rllib:  # RLlib's multi-agent PPO (on a local Ray or a cluster)
        from baselines.rllib_train import train_rllib

        out = train_rllib(path, address=args.ray, **run)
    else:  # Stable-Baselines3 over the Rust VecEnv
        from baselines.train import train

        if args.ray:
            raise ValueError(
                f"--ray: {path} trains with Stable-Baselines3 on this machine; --ray is for [rllib] configs"
            )
        out = train(path, **run)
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
        write_text(args.out, text)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from xsycon_env.benchmark import main as bench

    unknown = set(args.which) - {"env", "vec"}
    if unknown:
        raise ValueError(f"unknown benchmark(s) {sorted(unknown)}; expected env, vec")
    bench(args.which)
    return 0
