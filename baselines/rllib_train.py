"""Train a shared policy over all carriers with RLlib's multi-agent PPO (``xsycon train``
on a config with an ``[rllib]`` table), on a Ray instance started on 127.0.0.1 or on a
cluster (``[rllib] address``).

The env is the PettingZoo ParallelEnv (``xsycon_v0``) through RLlib's own
``ParallelPettingZooEnv`` (``[rllib] env = "pettingzoo"``, the default) or RLlib's
``MultiAgentEnv`` directly over the Rust world (``xsycon_env.rllib_env``, ``env =
"native"``): measured at the same speed (docs/distributed.md: RLlib's per-agent episode
bookkeeping, not the env, sets the pace), so RLlib's own route is the default; every
carrier maps to one policy, ``shared``. The output
folder holds ``checkpoint/`` (``Algorithm.save``), ``env.toml`` (the exact env config),
``train.toml``, ``progress.csv`` (per update: agent-steps, wall time, mean episode
return and the SPEC metrics of the episodes that ended) and ``learning_curve.png``.
``baselines.learned.LearnedPolicy`` loads the checkpoint for ``xsycon eval``.
"""

from __future__ import annotations

import csv
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from baselines.train import NET_ARCH, NUMBER_RULES, check_net_arch, check_numbers, number, read_tables, whole

RLLIB_KEYS = {
    "address",
    "num_env_runners",
    "num_envs_per_env_runner",
    "rollout_fragment_length",
    "train_batch_size",
    "minibatch_size",
    "num_epochs",
    "lr",
    "gamma",
    "lambda_",
    "entropy_coeff",
    "net_arch",
    "env",
}
#: What each number of [rllib] must be, as :data:`baselines.train.NUMBER_RULES`.
RLLIB_NUMBER_RULES = {
    ("rllib", "num_env_runners"): whole(0, 4096),
    ("rllib", "num_envs_per_env_runner"): whole(1, 4096),
    ("rllib", "rollout_fragment_length"): whole(1),
    ("rllib", "train_batch_size"): whole(1),
    ("rllib", "minibatch_size"): whole(1),
    ("rllib", "num_epochs"): whole(1),
    ("rllib", "lr"): number(0, above=True),
    ("rllib", "gamma"): number(0, 1),
    ("rllib", "lambda_"): number(0, 1),
    ("rllib", "entropy_coeff"): number(0),
}

#: How RLlib reaches the env: ``native`` (xsycon_env.rllib_env, RLlib's MultiAgentEnv over the
#: Rust world) or ``pettingzoo`` (the ParallelEnv through RLlib's ParallelPettingZooEnv).
ENVS = ("native", "pettingzoo")

#: The batch sizes where `[rllib]` is silent, in agent-steps (the trainer and the memory
#: check before it).
TRAIN_BATCH_SIZE = 25_600
MINIBATCH_SIZE = 6_400
POLICY = "shared"
#: The SPEC metrics logged per ended episode (``episode/NAME`` in RLlib's results).
EPISODE_METRICS = ("miss_rate", "mean_latency", "mean_ttfr", "service_throughput")
#: Metrics that SPEC 10 sets to -1 when undefined (no demand ended / none reached).
UNDEFINED_AS_MINUS_ONE = ("mean_latency", "mean_ttfr")


def log_spec_metrics(*, episode: Any, metrics_logger: Any = None, **_: Any) -> None:
    """RLlib's ``on_episode_end``: log the ended episode's SPEC metrics (the ``metrics``
    info every carrier gets at an episode's end)."""
    if metrics_logger is None:
        return
    for info in episode.get_infos(-1).values():
        m = info.get("metrics") if isinstance(info, dict) else None
        if m:
            for k in EPISODE_METRICS:
                # SPEC 10: mean_latency and mean_ttfr are -1 when no demand ended or was
                # reached; such an episode has no value to average in.
                if k in UNDEFINED_AS_MINUS_ONE and float(m[k]) < 0:
                    continue
                metrics_logger.log_value(f"episode/{k}", float(m[k]))
            return


def load_rllib_config(path: str | Path, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Read an RLlib training TOML: [env] (base config + overrides), [rllib], [train];
    ``overrides`` as :func:`baselines.train.read_tables` takes them."""
    path = Path(path)
    cfg = read_tables(path, {"env", "rllib", "train"}, overrides)
    bad = set(cfg.get("rllib", {})) - RLLIB_KEYS
    if bad:
        raise ValueError(f"{path}: unknown [rllib] keys {sorted(bad)}; expected {sorted(RLLIB_KEYS)}")
    bad = set(cfg.get("train", {})) - {"total_timesteps", "out_dir", "seed"}
    if bad:
        raise ValueError(f"{path}: unknown [train] keys {sorted(bad)}; expected out_dir, seed, total_timesteps")
    check_numbers(path, cfg, {k: r for k, r in NUMBER_RULES.items() if k[0] == "train"} | RLLIB_NUMBER_RULES)
    check_net_arch(path, cfg, "rllib")
    cfg["_path"] = path
    return cfg


def train_rllib(
    config_path: str | Path,
    out_dir: str | Path | None = None,
    total_timesteps: int | None = None,
    seed: int | None = None,
    address: str | None = None,
    force: bool = False,
    overrides: dict[str, Any] | None = None,
) -> Path:
    """Train as the config says; returns the checkpoint folder. ``total_timesteps`` counts
    agent-steps (one carrier's step), as for the SB3 trainer; ``address`` (``local``,
    ``auto`` or HOST:PORT) overrides the config's ``[rllib] address``. A folder that holds
    a finished run (``checkpoint``) is refused unless ``force``, and so is one another
    training run is writing into."""
    from baselines.run_folder import training_folder
    from baselines.train import check_budget_and_seed, check_policy_memory, env_config, output_folder
    from xsycon_env import _core

    try:
        import ray.rllib  # noqa: F401  (missing: said before anything is written)
    except ImportError as e:
        raise ImportError("an [rllib] training config needs RLlib: pip install 'xsycon[rllib]'") from e
    cfg = load_rllib_config(config_path, overrides)
    check_budget_and_seed(cfg["_path"], total_timesteps, seed)
    env_cfg = env_config(cfg)
    rl = cfg.get("rllib", {})
    check_policy_memory(
        f"{cfg['_path']}: [rllib]",
        list(rl.get("net_arch", NET_ARCH)),
        len(env_cfg.observation_names),
        _core.NUM_ACTIONS,
        int(rl.get("minibatch_size", MINIBATCH_SIZE)),
        int(rl.get("train_batch_size", TRAIN_BATCH_SIZE)),
    )
    with training_folder(output_folder(cfg, out_dir, "runs/rllib"), "checkpoint", force) as out:
        return _train_rllib(cfg, out, env_cfg, total_timesteps, seed, address)


def _train_rllib(cfg: dict[str, Any], out: Path, env_cfg: Any, total_timesteps, seed, address) -> Path:
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env
    from tqdm.auto import tqdm

    from baselines.saving import interrupts_deferred
    from baselines.train import prepare_run
    from xsycon_env.progress import advance
    from xsycon_env.ray_sweep import connect
    from xsycon_env.xsycon_v0 import parallel_env

    rl = dict(cfg.get("rllib", {}))
    seed, total = prepare_run(cfg, out, env_cfg, total_timesteps, seed)
    carriers = env_cfg.num_carriers
    toml_text = env_cfg.to_toml()

    route = rl.pop("env", "pettingzoo")
    if route not in ENVS:
        raise ValueError(f"{cfg['_path']}: [rllib] env = {route!r}: expected one of {', '.join(ENVS)}")

    def make_env(ctx: Any) -> Any:
        if route == "native":
            from xsycon_env.rllib_env import XSyconMultiAgentEnv

            # Each env of each runner its own seed chain.
            index = getattr(ctx, "worker_index", 0) * 1000 + getattr(ctx, "vector_index", 0)
            return XSyconMultiAgentEnv({"config": toml_text, "seed": seed * 1_000_003 + index})
        from xsycon_env import Config

        return ParallelPettingZooEnv(parallel_env(Config.from_toml(toml_text)))

    # Ray's socket files live under its temp dir, whose path must stay short (AF_UNIX).
    os.environ.setdefault("RAY_TMPDIR", tempfile.gettempdir())
    configured = rl.pop("address", "local")
    started = connect(str(address or configured))
    try:
        register_env("xsycon_v0", make_env)
        hidden = list(rl.pop("net_arch", NET_ARCH))
        runners = int(rl.pop("num_env_runners", 1))
        envs_per_runner = int(rl.pop("num_envs_per_env_runner", 1))
        fragment = int(rl.pop("rollout_fragment_length", 64))
        # RLlib counts a multi-agent batch in env steps (ticks): one tick = C agent-steps.
        batch_ticks = max(1, int(rl.pop("train_batch_size", TRAIN_BATCH_SIZE)) // carriers)
        minibatch_ticks = max(1, int(rl.pop("minibatch_size", MINIBATCH_SIZE)) // carriers)
        config = (
            PPOConfig()
            .environment("xsycon_v0")
            .env_runners(
                num_env_runners=runners, num_envs_per_env_runner=envs_per_runner, rollout_fragment_length=fragment
            )
            .multi_agent(policies={POLICY}, policy_mapping_fn=lambda aid, *a, **k: POLICY)
            .rl_module(
                rl_module_spec=MultiRLModuleSpec(
                    rl_module_specs={POLICY: RLModuleSpec(model_config={"fcnet_hiddens": hidden})}
                )
            )
            .training(train_batch_size_per_learner=batch_ticks, minibatch_size=minibatch_ticks, **rl)
            .callbacks(on_episode_end=log_spec_metrics)
            .debugging(seed=seed)
        )
        algo = config.build_algo()
        rows, start, steps = [], time.time(), 0
        with tqdm(total=total, unit="step", unit_scale=True, desc="train (rllib)", mininterval=1.0) as bar:
            try:
                while steps < total:
                    result = algo.train()
                    steps = int(result["env_runners"]["num_env_steps_sampled_lifetime"]) * carriers
                    runners_result = result["env_runners"]
                    row = {
                        "agent_steps": steps,
                        "seconds": round(time.time() - start, 2),
                        "episode_return_mean": runners_result.get("episode_return_mean", float("nan")),
                    }
                    row.update({k: runners_result.get(f"episode/{k}", float("nan")) for k in EPISODE_METRICS})
                    rows.append(row)
                    advance(bar, min(steps, total))
            except KeyboardInterrupt:
                try:
                    with interrupts_deferred():
                        algo.save(str((out / "checkpoint_interrupted").resolve()))
                except KeyboardInterrupt:
                    pass  # a second Ctrl-C while saving: held back until the checkpoint was whole
                raise KeyboardInterrupt(f"saved the policy so far to {out / 'checkpoint_interrupted'}") from None
        checkpoint = out / "checkpoint"
        with interrupts_deferred():
            algo.save(str(checkpoint.resolve()))
        algo.stop()
    finally:
        if started:
            import ray

            ray.shutdown()
    with open(out / "progress.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["agent_steps", "seconds", "episode_return_mean", *EPISODE_METRICS])
        w.writeheader()
        w.writerows(rows)
    learning_curve(out)
    return checkpoint


def learning_curve(run_dir: Path) -> Path:
    """``learning_curve.png`` of an RLlib run: mean episode return (summed over carriers)
    against agent-steps, from its progress.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from xsycon_env.figures import save_figure

    with open(run_dir / "progress.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["episode_return_mean"] not in ("", "nan")]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(
        [int(r["agent_steps"]) for r in rows], [float(r["episode_return_mean"]) for r in rows], "o-", label="RLlib PPO"
    )
    ax.set(
        xlabel="agent-steps",
        ylabel="mean episode return (all carriers)",
        title="RLlib multi-agent PPO, shared policy",
        xlim=(0, None),
    )
    if not rows:
        ax.text(
            0.5, 0.5, "no episode has ended yet (an episode is up to 5,000 ticks)", ha="center", transform=ax.transAxes
        )
    ax.legend(loc="lower right")
    fig.text(0.01, 0.01, f"xsycon train {run_dir / 'train.toml'}", fontsize=6, color="gray")
    path = run_dir / "learning_curve.png"
    save_figure(fig, path, dpi=120, bbox_inches="tight")
    return path


def load_rllib_policy(path: Path) -> Any:
    """The shared RLModule of an RLlib checkpoint folder (from :func:`train_rllib`), or of
    a training's output folder (its final checkpoint, else the interrupted one)."""
    from ray.rllib.core.rl_module.rl_module import RLModule

    path = Path(path).resolve()  # RLlib reads a checkpoint by URI: a relative path has no scheme
    for inner in ("checkpoint", "checkpoint_interrupted"):
        if (path / inner).is_dir() and not (path / "learner_group").is_dir():
            path = path / inner
            break
    module_dir = path / "learner_group" / "learner" / "rl_module" / POLICY
    if not module_dir.is_dir():
        raise ValueError(f"policy {path}: not an RLlib checkpoint of xsycon train (no {module_dir})")
    return RLModule.from_checkpoint(module_dir)
