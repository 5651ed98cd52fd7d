"""The `xsycon` command line: every command the package offers, one subcommand each (the
list under `xsycon --help`); the commands themselves are in `commands.py`."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from xsycon_env.commands import (
    cmd_bench,
    cmd_distill,
    cmd_eval,
    cmd_figures,
    cmd_render,
    cmd_report,
    cmd_run,
    cmd_snapshot,
    cmd_study,
    cmd_sweep,
    cmd_theory,
    cmd_train,
    cmd_validate,
    cmd_view,
)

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

    p = Parser(
        prog="xsycon",
        description="The X-SYCON swarm model: runs, sweeps and their validation, the paper's "
        "figures and findings, rendering and the live view, training, evaluation and studies "
        "of learned policies.",
    )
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
    sp.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override one config key in every setting (repeatable; not a key the grid sweeps)",
    )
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
    sp.add_argument(
        "--set",
        action="append",
        metavar="TABLE.KEY=VALUE",
        help="override one key of the training config, e.g. env.kappa=1.6 or ppo.learning_rate=1e-4 (repeatable)",
    )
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


# The options naming a file each command writes. Naming with one of them a file the same
# command reads destroyed that input (`xsycon report runs.csv --out runs.csv` replaced the
# sweep's rows with the report), so that is refused before anything runs.
WRITTEN = {
    "run": ("events",),
    "sweep": ("out",),
    "validate": ("markdown", "detail"),
    "report": ("out",),
    "distill": ("out",),
    "snapshot": ("out",),
    "render": ("out",),
    "eval": ("out",),
}


def refuse_overwritten_inputs(args: argparse.Namespace) -> None:
    """Raise ``ValueError`` if an output option names a file the command also reads
    (:func:`xsycon_env.files.refuse_overwriting`)."""
    from xsycon_env.files import refuse_overwriting

    written = WRITTEN.get(args.command, ())
    outputs = [(f"--{d}", str(getattr(args, d))) for d in written if getattr(args, d, None)]
    if args.command == "eval":  # --out is a prefix: it writes PREFIX.csv and PREFIX.md
        outputs = [("--out", str(Path(out).with_suffix(s))) for _, out in outputs for s in (".csv", ".md")]
    inputs = [
        (key, given)
        for key, value in vars(args).items()
        if key not in written
        for given in (value if isinstance(value, list) else [value])
        if isinstance(given, str)
    ]
    for option, out in outputs:
        refuse_overwriting(out, option, inputs)


def main(argv: list[str] | None = None) -> int:
    """The command line. Every expected failure is one line on stderr and exit 2;
    Ctrl-C is one line saying what was kept, and exit 130."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # named with the command they were given to (argparse names only `xsycon`)
        parser.exit(
            2,
            f"xsycon {args.command}: unrecognized arguments: {' '.join(unknown)} (see xsycon {args.command} --help)\n",
        )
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
        refuse_overwritten_inputs(args)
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
        if isinstance(e, OSError) and e.strerror:
            # "[Errno 28] No space left on device" reads as "No space left on device".
            message = f"{e.filename}: {e.strerror}" if e.filename else e.strerror
        if isinstance(e, ImportError):
            message = missing_extra(e) or message
        print(f"{prefix}: {message.splitlines()[0] if message else message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
