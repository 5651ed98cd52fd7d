"""The `xsycon` command line: run, sweep, validate, render, snapshot, train, eval, figures."""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path
from typing import Any

import tomllib


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """`--set key=value` items as nested overrides. Values are read as TOML values
    (`kappa=1.2`, `reward.team=true`); a bare word is a string (`diffusion=vonneumann4`)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise SystemExit(f"--set {item!r}: expected key=value")
        key, raw = (s.strip() for s in item.split("=", 1))
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        node = out
        *parents, last = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return out


def _config(path: str | None, sets: list[str] | None):
    from xsycon_env import load_config

    return load_config(path, **parse_set(sets))


def _print_metrics(summary: dict[str, Any]) -> None:
    width = max(len(k) for k in summary)
    for k, v in summary.items():
        print(f"{k:<{width}}  {v:.6g}" if isinstance(v, float) else f"{k:<{width}}  {v}")


def cmd_run(args: argparse.Namespace) -> int:
    from xsycon_env import Simulation

    cfg = _config(args.config, args.set)
    sim = Simulation(cfg, args.seed, record_events=args.events is not None)
    summary = sim.run()
    _print_metrics(summary)
    if args.events:
        ev = sim.events()
        cols = list(ev)
        Path(args.events).parent.mkdir(parents=True, exist_ok=True)
        with open(args.events, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for row in zip(*(ev[c].tolist() for c in cols)):
                w.writerow(row)
        print(f"per-demand log: {args.events} ({len(ev['id'])} demands)")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from xsycon_env import run_sweep

    report = run_sweep(args.config, args.out, jobs=args.jobs, resume=args.resume, seeds=args.seeds, progress=True)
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
        print(
            f"interrupted: every finished run is in {args.out}; rerun with --resume to finish",
            file=sys.stderr,
        )
        return 130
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

    cfg = _config(args.config, args.set)
    bar = tqdm(unit="run", desc="validate", mininterval=1.0)

    def progress(done: int, total: int) -> None:
        if bar.total != total:
            bar.total = total
            bar.refresh()
        bar.update(done - bar.n)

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
    from xsycon_env.render import render_episode

    path = render_episode(
        _config(args.config, args.set),
        args.policy,
        args.out,
        seed=args.seed,
        max_frames=args.frames,
        every=args.every,
        fps=args.fps,
    )
    print(f"wrote {path}")
    return 0


def cmd_snapshot(args: argparse.Namespace) -> int:
    from xsycon_env.figures import snapshot

    path = snapshot(_config(args.config, args.set), args.tick, args.out, seed=args.seed)
    print(f"wrote {path}")
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    from xsycon_env.figures import make_figures

    for p in make_figures(args.runs, args.out, reference=args.reference):
        print(f"wrote {p}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from baselines.train import train

    out = train(args.config, out_dir=args.out, total_timesteps=args.timesteps, seed=args.seed)
    print(f"model: {out}")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from baselines.evaluate import evaluate_cli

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
        raise SystemExit(f"xsycon bench: unknown benchmark(s) {sorted(unknown)}; expected env, vec")
    bench(args.which)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="xsycon", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    def config_args(sp: argparse.ArgumentParser, positional: bool = True) -> None:
        if positional:
            sp.add_argument("config", nargs="?", help="TOML config (overrides over configs/paper.toml); default: paper")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one key (repeatable)")

    sp = sub.add_parser("run", help="one run of the reference model; prints its metrics")
    config_args(sp)
    sp.add_argument("--seed", type=int, default=1)
    sp.add_argument("--events", metavar="FILE.csv", help="write the per-demand log")
    sp.set_defaults(func=cmd_run)

    sp = sub.add_parser("sweep", help="a grid of settings x seeds, in parallel, to CSV")
    sp.add_argument("config", help="sweep file, e.g. configs/paper_sweep.toml")
    sp.add_argument("--out", required=True, metavar="FILE.csv")
    sp.add_argument("--seeds", type=int, help="seeds per setting (default: the file's)")
    sp.add_argument("--jobs", type=int, default=2, help="worker threads (default 2)")
    sp.add_argument("--resume", action="store_true", help="keep rows already in --out and skip their runs")
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("validate", help="Welch's t against a BehaviorSpace reference table")
    sp.add_argument("--reference", required=True, metavar="FILE.csv")
    sp.add_argument("--config", help="base config (default: paper)")
    config_args(sp, positional=False)
    sp.add_argument("--seeds", type=int, default=10)
    sp.add_argument("--seed-start", type=int, default=1)
    sp.add_argument("--jobs", type=int, default=2)
    sp.add_argument("--markdown", metavar="FILE.md", help="also write the table as Markdown")
    sp.add_argument("--detail", metavar="FILE.csv", help="per-setting means and t statistics")
    sp.add_argument("--check", action="store_true", help="exit 1 if the fidelity criterion fails")
    sp.set_defaults(func=cmd_validate)

    sp = sub.add_parser("render", help="an animation of an episode (.gif or .mp4)")
    config_args(sp)
    sp.add_argument("--policy", default="greedy", help="greedy, random, or a model .zip from xsycon train")
    sp.add_argument("--out", required=True, metavar="FILE.gif")
    sp.add_argument("--seed", type=int, default=1)
    sp.add_argument("--frames", type=int, default=300, help="frames at most")
    sp.add_argument("--every", type=int, default=2, help="ticks per frame")
    sp.add_argument("--fps", type=int, default=15)
    sp.set_defaults(func=cmd_render)

    sp = sub.add_parser("snapshot", help="the world at a tick, as a PNG")
    config_args(sp)
    sp.add_argument("--tick", type=int, required=True)
    sp.add_argument("--out", required=True, metavar="FILE.png")
    sp.add_argument("--seed", type=int, default=1)
    sp.set_defaults(func=cmd_snapshot)

    sp = sub.add_parser("figures", help="the paper's figures from a sweep CSV")
    sp.add_argument("runs", metavar="RUNS.csv")
    sp.add_argument("--out", required=True, metavar="DIR")
    sp.add_argument("--reference", metavar="FILE.csv", help="BehaviorSpace table to overlay")
    sp.set_defaults(func=cmd_figures)

    sp = sub.add_parser("theory", help="the field's decay length vs sqrt(D / lambda), with a figure")
    sp.add_argument("--out", required=True, metavar="DIR")
    sp.set_defaults(func=cmd_theory)

    sp = sub.add_parser("report", help="the paper's findings (F1-F4, beaconing, bound) from a sweep CSV")
    sp.add_argument("runs", metavar="RUNS.csv")
    sp.add_argument("--reference", metavar="FILE.csv", help="BehaviorSpace table to compare with")
    sp.add_argument("--out", metavar="FILE.md")
    sp.set_defaults(func=cmd_report)

    sp = sub.add_parser("train", help="train a shared PPO policy over all carriers")
    sp.add_argument("config", help="training config, e.g. configs/train/ppo_baseline.toml")
    sp.add_argument("--out", help="output folder (default: the config's)")
    sp.add_argument("--timesteps", type=int, help="override the budget (agent-steps)")
    sp.add_argument("--seed", type=int)
    sp.set_defaults(func=cmd_train)

    sp = sub.add_parser("eval", help="compare policies on the same seeded episodes")
    sp.add_argument("configs", nargs="*", help="env configs (default: paper baseline)")
    sp.add_argument("--policy", action="append", required=True, help="greedy, random, or a model .zip (repeatable)")
    sp.add_argument("--episodes", type=int, default=10)
    sp.add_argument("--seed", type=int, default=1000, help="first episode seed")
    sp.add_argument("--out", default="eval", help="output prefix for .csv and .md")
    sp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one key in every config")
    sp.set_defaults(func=cmd_eval)

    sp = sub.add_parser("bench", help="throughput of the ParallelEnv and the VecEnv (prints numbers)")
    sp.add_argument("which", nargs="*", help="env, vec (default: both)")
    sp.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from xsycon_env import ConfigError, SetupError, TableError

    try:
        return int(args.func(args) or 0)
    except (ConfigError, SetupError, TableError, FileNotFoundError, OSError) as e:
        print(f"xsycon {args.command}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
