"""Train a shared policy over all carriers with Stable-Baselines3 (``xsycon train``)."""

from __future__ import annotations

import math
import shutil
import time
from pathlib import Path
from typing import Any, NamedTuple

from baselines.run_folder import training_folder
from xsycon_env.files import read_toml

PPO_KEYS = {
    "learning_rate",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
}


#: The PPO variants a training config may name (``[ppo] algorithm``): SB3's PPO;
#: sb3-contrib's RecurrentPPO (an LSTM policy: memory for a carrier that senses nothing);
#: MAPPO, PPO with a centralised critic that also sees the pooled global state while the
#: actor stays local (:mod:`baselines.central_critic`).
ALGORITHMS = ("PPO", "RecurrentPPO", "MAPPO")

#: Policy keyword arguments a training config may set in [ppo], besides net_arch.
POLICY_KEYS = {"lstm_hidden_size"}


class NumberRule(NamedTuple):
    """What a number of a config must be: a whole number or any, from ``lo`` (itself
    allowed unless ``above``) to ``hi``."""

    integer: bool
    lo: float
    hi: float = math.inf
    above: bool = False


def whole(lo: int, hi: float = math.inf) -> NumberRule:
    return NumberRule(True, lo, hi)


def number(lo: float, hi: float = math.inf, above: bool = False) -> NumberRule:
    return NumberRule(False, lo, hi, above)


#: What each number of a training config must be, checked as the file is read, so that a
#: bad one is named in one line before any folder is made (SB3 and torch would fail later
#: with an assertion or a message that names no key, or train on, as with gamma = 1.5).
NUMBER_RULES: dict[tuple[str, str], NumberRule] = {
    ("ppo", "learning_rate"): number(0, above=True),
    ("ppo", "n_steps"): whole(1),
    ("ppo", "batch_size"): whole(2),  # SB3: "must be greater than 1"
    ("ppo", "n_epochs"): whole(1),
    ("ppo", "gamma"): number(0, 1),
    ("ppo", "gae_lambda"): number(0, 1),
    ("ppo", "clip_range"): number(0, above=True),
    ("ppo", "ent_coef"): number(0),
    ("ppo", "vf_coef"): number(0),
    ("ppo", "max_grad_norm"): number(0, above=True),
    ("ppo", "lstm_hidden_size"): whole(1),
    ("vec", "num_worlds"): whole(1, 2**32 - 1),
    ("vec", "threads"): whole(0, 4096),
    ("vec", "seed"): whole(0, 2**64 - 1),
    ("train", "total_timesteps"): whole(1),
    ("train", "checkpoint_every"): whole(0),  # 0: no checkpoints
    ("train", "seed"): whole(0, 2**32 - 1),  # SB3 and RLlib seed numpy with it
    ("train", "torch_threads"): whole(1),
}


def number_error(value: Any, rule: NumberRule) -> str | None:
    """What is wrong with ``value`` under ``rule``, or None."""
    integer, lo, hi, above = rule
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    # A bool is an int to Python, and a TOML nan or inf is a float.
    if not isinstance(value, bool) and ok_type and math.isfinite(value):
        if (lo < value if above else lo <= value) and value <= hi:
            return None
    low = f"> {lo}" if above else f">= {lo}"
    bound = low if math.isinf(hi) else (f"{low} and <= {hi}" if above else f"from {lo} to {hi}")
    return f"expected {'a whole number' if integer else 'a number'} {bound}, got {value!r}"


def check_numbers(path: Path, cfg: dict[str, Any], rules: dict[tuple[str, str], NumberRule]) -> None:
    """Every number of ``cfg`` that ``rules`` names, checked (ValueError naming the key)."""
    for (table, key), rule in rules.items():
        if key in cfg.get(table, {}):
            problem = number_error(cfg[table][key], rule)
            if problem:
                raise ValueError(f"{path}: [{table}] {key}: {problem}")


def check_net_arch(path: Path, cfg: dict[str, Any], table: str) -> None:
    """``[table] net_arch``, if set: the hidden layers' widths (ValueError naming it)."""
    arch = cfg.get(table, {}).get("net_arch", [])
    if not isinstance(arch, list) or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in arch):
        raise ValueError(
            f"{path}: [{table}] net_arch: expected a list of layer widths, whole numbers >= 1, got {arch!r}"
        )


#: Defaults where a training config is silent, shared by the trainers and the memory
#: check before them: the hidden layers, and the worlds of the SB3 vector env.
NET_ARCH = [64, 64]
NUM_WORLDS = 8


def check_policy_memory(
    where: str, arch: list[int], observation: int, actions: int, minibatch: int, rollout: int = 0
) -> None:
    """Refuse, as a ``MemoryError`` naming ``where``, networks and rollouts whose training
    would not fit in this machine's memory (``net_arch = [100000000]`` was killed by the
    kernel, and took the machine's memory with it): an actor to the ``actions`` logits and a
    critic to one value, each an MLP of ``arch`` on an ``observation``-wide input (SB3's
    ``MlpPolicy`` and RLlib's default model), their weights with gradients and Adam's two
    moments (16 bytes a weight), a minibatch's activations forward and back, and a rollout
    buffer of ``rollout`` agent-steps (each its observation and seven more float32s: SB3's
    action, reward, return, start flag, value, log-probability and advantage)."""
    from xsycon_env import _core

    layers = [observation, *arch]
    hidden = sum(a * b + b for a, b in zip(layers, layers[1:]))
    last = arch[-1] if arch else observation
    weights = 2 * hidden + last * (actions + 1) + actions + 1
    activations = 2 * 2 * minibatch * sum(arch) * 4
    buffer = rollout * (observation + 7) * 4
    what = f"{where} training: net_arch = {arch} ({weights:.3g} weights), minibatches of {minibatch}"
    what += f", rollouts of {rollout} agent-steps (n_steps x agents)" if rollout else ""
    what += ","
    _core.check_memory(16 * weights + activations + buffer, what)


def check_ppo_memory(cfg: dict[str, Any], env_cfg: Any) -> None:
    """:func:`check_policy_memory` for a training config's ``[ppo]`` networks, before any
    folder is made: one sub-env per carrier of each world, SB3's defaults where unset, and
    MAPPO's critic also reading the pooled state (:class:`CentralStateVecEnv`)."""
    from xsycon_env import _core
    from xsycon_env.central_state import CELLS, pooled_shape

    ppo = cfg.get("ppo", {})
    observation = len(env_cfg.observation_names)
    if ppo.get("algorithm") == "MAPPO":
        _, ph, pw = pooled_shape(env_cfg.world_height, env_cfg.world_width, CELLS)
        observation += len(_core.STATE_CHANNELS) * ph * pw
    worlds = int(cfg.get("vec", {}).get("num_worlds", NUM_WORLDS))
    rollout = int(ppo.get("n_steps", 2048)) * worlds * env_cfg.num_carriers
    arch = list(ppo.get("net_arch", NET_ARCH))
    minibatch = min(int(ppo.get("batch_size", 64)), rollout)
    check_policy_memory(f"{cfg['_path']}: [ppo]", arch, observation, _core.NUM_ACTIONS, minibatch, rollout)


def check_budget_and_seed(path: Path, total_timesteps: Any, seed: Any) -> None:
    """A run's ``total_timesteps`` and ``seed`` given to :func:`train` (or the CLI) instead
    of the config's, checked as the config's are."""
    for name, value in (("total_timesteps", total_timesteps), ("seed", seed)):
        problem = None if value is None else number_error(value, NUMBER_RULES[("train", name)])
        if problem:
            raise ValueError(f"{path}: {name}: {problem}")


def read_tables(path: Path, tables: set[str], overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """A training TOML as a dict, with only the given top-level tables allowed, and
    ``overrides`` (tables of keys, as in the file: the CLI's ``--set env.kappa=1.6``) laid
    over it, kept as ``_overrides`` (:func:`prepare_run` records them)."""
    cfg = read_toml(path)
    expected = ", ".join(f"[{t}]" for t in sorted(tables))
    # A table is a dict; an array of tables ([[arm]]) a list of them.
    keys = sorted(
        k
        for k, v in cfg.items()
        if not isinstance(v, dict) and not (isinstance(v, list) and v and all(isinstance(t, dict) for t in v))
    )
    if keys:
        # Top-level keys: most likely a model config (configs/paper.toml) given here.
        shown = ", ".join(keys[:5]) + (f" and {len(keys) - 5} more" if len(keys) > 5 else "")
        where = " (model keys go under [env])" if "env" in tables else ""
        raise ValueError(f"{path}: keys outside a table ({shown}); expected only the tables {expected}{where}")
    unknown = set(cfg) - tables
    if unknown:
        raise ValueError(f"{path}: unknown tables {sorted(unknown)}; expected {expected}")
    if overrides:
        example = "env" if "env" in tables else min(tables)
        for k, v in overrides.items():
            if k in tables and not isinstance(v, dict):
                raise ValueError(f"overrides of {path}: `{k}` is a table; set one of its keys, as {k}.KEY=VALUE")
            if k not in tables:
                raise ValueError(
                    f"overrides of {path}: `{k}` is not a table of it; expected a key of one of {expected}, "
                    f"as TABLE.KEY (e.g. {example}.{k})"
                )
        cfg = merge(cfg, overrides)
        cfg["_overrides"] = overrides
    return cfg


def merge(into: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """``into`` with ``changes`` laid over it, table by table (nested tables merge)."""
    out = dict(into)
    for k, v in changes.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_training_config(path: str | Path, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Read a training TOML: [env] (base config + overrides), [vec], [ppo], [train], and
    optionally [distribution] (settings drawn per episode: :mod:`xsycon_env.settings`).
    ``overrides`` (tables of keys, as in the file) are laid over it before it is checked."""
    path = Path(path)
    cfg = read_tables(path, {"env", "vec", "ppo", "train", "distribution"}, overrides)
    ppo = dict(cfg.get("ppo", {}))
    extra = {"policy", "net_arch", "algorithm"} | POLICY_KEYS
    bad = set(ppo) - PPO_KEYS - extra
    if bad:
        raise ValueError(f"{path}: unknown [ppo] keys {sorted(bad)}; expected {sorted(PPO_KEYS | extra)}")
    if ppo.get("algorithm", "PPO") not in ALGORITHMS:
        raise ValueError(f"{path}: [ppo] algorithm = {ppo['algorithm']!r}: expected one of {', '.join(ALGORITHMS)}")
    # "MlpPolicy" names the MLP body every variant has (RecurrentPPO puts an LSTM before
    # it, MAPPO splits it into a local actor and a central critic), so that an arm of a
    # study can switch the algorithm of a training config that names it.
    policies = {"PPO": {"MlpPolicy"}, "RecurrentPPO": {"MlpPolicy", "MlpLstmPolicy"}, "MAPPO": {"MlpPolicy"}}
    algorithm = ppo.get("algorithm", "PPO")
    if "policy" in ppo and ppo["policy"] not in policies[algorithm]:
        raise ValueError(
            f"{path}: [ppo] policy = {ppo['policy']!r}: expected {' or '.join(sorted(policies[algorithm]))} "
            f"for algorithm = {algorithm!r}"
        )
    if "lstm_hidden_size" in ppo and ppo.get("algorithm") != "RecurrentPPO":
        raise ValueError(f"{path}: [ppo] lstm_hidden_size: only for algorithm = 'RecurrentPPO'")
    for section, keys in {
        "vec": {"num_worlds", "threads", "seed"},
        "train": {"total_timesteps", "checkpoint_every", "out_dir", "seed", "init", "torch_threads"},
    }.items():
        bad = set(cfg.get(section, {})) - keys
        if bad:
            raise ValueError(f"{path}: unknown [{section}] keys {sorted(bad)}; expected {sorted(keys)}")
    check_numbers(path, cfg, NUMBER_RULES)
    check_net_arch(path, cfg, "ppo")
    cfg["_path"] = path
    return cfg


def output_folder(cfg: dict[str, Any], out_dir, default_out: str) -> Path:
    """A training run's output folder: ``out_dir``, else the config's ``[train] out_dir``."""
    return Path(out_dir or cfg.get("train", {}).get("out_dir", default_out))


def prepare_run(cfg: dict[str, Any], out: Path, env_cfg: Any, total_timesteps, seed):
    """The seed and budget of a training run, with its exact env config (``env_cfg``,
    :func:`env_config`, resolved before the folder is taken, so that a bad one leaves no
    folder) and the training file saved in its folder ``out``."""
    tr = cfg.get("train", {})
    seed = int(seed if seed is not None else tr.get("seed", 0))
    total = int(total_timesteps or tr.get("total_timesteps", 1_000_000))
    (out / "env.toml").write_text(env_cfg.to_toml())
    shutil.copyfile(cfg["_path"], out / "train.toml")
    if cfg.get("_overrides"):  # what was laid over train.toml
        import json

        (out / "overrides.json").write_text(json.dumps(cfg["_overrides"], indent=1) + "\n")
    return seed, total


def env_config(cfg: dict[str, Any]):
    """The env Config of a training config: its [env] base file, then its keys."""
    from xsycon_env import ConfigError, load_config

    env = dict(cfg.get("env", {}))
    base = env.pop("base", None)
    base_path = (cfg["_path"].parent / base) if base else None
    if base_path is not None and not base_path.exists():
        raise FileNotFoundError(
            f"{cfg['_path']}: [env] base = {base!r}: no such file ({base_path}); "
            "expected an env config TOML, relative to the training file"
        )
    try:
        return load_config(base_path, **env)
    except ConfigError as e:  # a key of [env] (or of its base, which the message names)
        raise ConfigError(f"{cfg['_path']}: [env] {e}") from None


def progress_callback(total: int, show: bool = True):
    """An SB3 callback: a tqdm bar over agent-steps, and each finished episode's SPEC
    metrics logged as ``episode/*`` (so the learning curves are in the paper's terms).
    Built by a function so that importing this module does not import SB3."""
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm.auto import tqdm

    from xsycon_env.progress import advance

    class Progress(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, unit="step", unit_scale=True, desc="train", mininterval=1.0, disable=not show)

        def _on_step(self) -> bool:
            advance(self.bar, self.num_timesteps)
            seen = set()
            for info in self.locals["infos"]:
                m = info.get("metrics")
                if m is not None and id(m) not in seen:
                    seen.add(id(m))
                    for k in ("miss_rate", "mean_latency", "mean_ttfr", "service_throughput"):
                        # -1 = undefined (SPEC 10: no demand ended or was reached): not averaged in.
                        if not (k in ("mean_latency", "mean_ttfr") and m[k] < 0):
                            self.logger.record_mean(f"episode/{k}", m[k])
            return True

        def _on_training_end(self) -> None:
            self.close()

        def close(self) -> None:
            """End the bar (also on Ctrl-C, so that it is not redrawn after the message)."""
            if hasattr(self, "bar"):
                self.bar.close()

    return Progress()


def train(
    config_path: str | Path,
    out_dir: str | Path | None = None,
    total_timesteps: int | None = None,
    seed: int | None = None,
    overrides: dict[str, Any] | None = None,
    progress: bool = True,
    force: bool = False,
) -> Path:
    """Train PPO as the config says; returns the saved model's path. Writes into the
    output folder: ``model.zip``, ``env.toml`` (the exact env config), ``train.toml`` (the
    training config; with ``overrides``, laid over it, also ``overrides.json``),
    ``progress.csv`` and TensorBoard logs, and checkpoints. A folder that holds a
    finished run (``model.zip``) is refused unless ``force``, and so is one another
    training run is writing into."""
    import stable_baselines3  # noqa: F401  (missing: said before anything is written)

    try:
        import tensorboard  # noqa: F401  (the logger writes TensorBoard logs)
    except ImportError:
        # Said before anything is built; SB3 would only assert when the logger is made.
        raise ImportError(
            "training writes TensorBoard logs: pip install 'xsycon[rl]' (tensorboard is missing)"
        ) from None

    cfg = load_training_config(config_path, overrides)
    check_budget_and_seed(cfg["_path"], total_timesteps, seed)
    env_cfg = env_config(cfg)
    check_ppo_memory(cfg, env_cfg)
    with training_folder(output_folder(cfg, out_dir, "runs/train"), "model.zip", force) as out:
        return _train(cfg, out, env_cfg, total_timesteps, seed, progress)


def _train(cfg: dict[str, Any], out: Path, env_cfg: Any, total_timesteps, seed, progress: bool) -> Path:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure

    from baselines.saving import checkpoint_callback, save_model
    from xsycon_env.sb3 import XSyconVecEnv
    from xsycon_env.settings import SettingsDistribution

    vec, ppo, tr = cfg.get("vec", {}), dict(cfg.get("ppo", {})), cfg.get("train", {})
    seed, total = prepare_run(cfg, out, env_cfg, total_timesteps, seed)

    try:
        distribution = None
        if "distribution" in cfg:
            # Scenario paths in the table are relative to the training file, as [env] base.
            distribution = SettingsDistribution(cfg["distribution"], env_cfg, base_dir=cfg["_path"].parent)
        venv = XSyconVecEnv(
            env_cfg,
            num_worlds=int(vec.get("num_worlds", NUM_WORLDS)),
            seed=int(vec.get("seed", seed)),
            threads=int(vec.get("threads", 0)),
            distribution=distribution,
        )
    except ValueError as e:
        raise ValueError(f"{cfg['_path']}: {e}") from None
    algorithm = ppo.pop("algorithm", "PPO")
    policy_kwargs: dict[str, Any] = {"net_arch": list(ppo.pop("net_arch", NET_ARCH))}
    policy_kwargs.update({k: ppo.pop(k) for k in POLICY_KEYS if k in ppo})
    # torch's own thread pool next to the env's: an LSTM's many small kernels then spend
    # their time waiting on each other (RecurrentPPO: 120 agent-steps/s with 2 threads, 9,300
    # with 1; PPO's MLP: 68,600 vs 60,300, docs/benchmarks.md), so RecurrentPPO defaults to 1.
    import torch

    threads = tr.get("torch_threads", 1 if algorithm == "RecurrentPPO" else None)
    if threads is not None:
        torch.set_num_threads(int(threads))
    ppo.pop("policy", None)  # checked above: each algorithm has its one policy class
    if algorithm == "RecurrentPPO":
        try:
            from sb3_contrib import RecurrentPPO as Algo
        except ImportError as e:
            raise ImportError("[ppo] algorithm = 'RecurrentPPO' needs sb3-contrib: pip install 'xsycon[rl]'") from e
        policy: Any = "MlpLstmPolicy"
    elif algorithm == "MAPPO":
        from baselines.central_critic import CentralCriticPolicy
        from xsycon_env.central_state import CentralStateVecEnv

        venv = CentralStateVecEnv(venv)
        Algo, policy = PPO, CentralCriticPolicy
        policy_kwargs["local_size"] = venv.local_size
    else:
        Algo, policy = PPO, "MlpPolicy"
    model = Algo(policy, venv, seed=seed, verbose=0, policy_kwargs=policy_kwargs, **ppo)
    if tr.get("init"):
        # Start from a trained model's weights (same network), e.g. a curriculum's first stage.
        # Relative to the working directory, like out_dir (a config may be packaged data).
        init = Path(tr["init"])
        if not init.exists():
            raise FileNotFoundError(f"{cfg['_path']}: [train] init = {tr['init']!r}: no such model file ({init})")
        try:
            model.set_parameters(str(init), exact_match=True, device="cpu")
        except (RuntimeError, ValueError, KeyError) as e:
            raise ValueError(
                f"{cfg['_path']}: [train] init = {tr['init']!r}: not a model of this network ({e})"
            ) from None
    model.set_logger(configure(str(out), ["csv", "tensorboard"]))
    # SB3 learns in whole rollouts, so it runs the budget rounded up to one: the bar's end.
    rollout = model.n_steps * venv.num_envs
    bar = progress_callback(-(-total // rollout) * rollout, progress)
    callbacks = [bar]
    every = int(tr.get("checkpoint_every", 0))
    if every > 0:
        callbacks.append(checkpoint_callback(max(1, every // venv.num_envs), out / "checkpoints"))
    t0 = time.perf_counter()
    interrupted = False
    try:
        model.learn(total_timesteps=total, callback=CallbackList(callbacks))
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        model.logger.close()  # flushes and closes progress.csv and the TensorBoard writer
    seconds = time.perf_counter() - t0
    path = out / ("model_interrupted.zip" if interrupted else "model.zip")
    try:
        save_model(model, path)
    except KeyboardInterrupt:
        interrupted = True  # a second Ctrl-C while saving: the file is whole all the same
    if interrupted:
        raise KeyboardInterrupt(
            f"stopped after {model.num_timesteps} agent-steps; the model so far is in {path}, "
            f"the curves in {out / 'progress.csv'}"
        )
    try:
        learning_curve(out)
    except ValueError:
        pass  # too short a run to have finished an episode
    (out / "timing.toml").write_text(
        f"agent_steps = {model.num_timesteps}\nwall_seconds = {seconds:.1f}\n"
        f"agent_steps_per_second = {model.num_timesteps / seconds:.0f}\n"
    )
    return path


def greedy_reference(run_dir: str | Path, episodes: int = 8, seed: int = 10_000) -> dict[str, float]:
    """Greedy's mean miss rate and time in system on the run's own env config (its
    ``env.toml``), over ``episodes`` seeded episodes; cached in ``greedy_reference.toml``."""
    import tomllib

    from baselines.evaluate import run_episodes
    from xsycon_env import Config

    run_dir = Path(run_dir)
    cache = run_dir / "greedy_reference.toml"
    if cache.exists():
        return tomllib.loads(cache.read_text())
    cfg = Config.from_toml((run_dir / "env.toml").read_text())
    rows = run_episodes(cfg, "greedy", episodes, seed, progress=False)
    ref = {m: sum(r[m] for r in rows) / len(rows) for m in ("miss_rate", "mean_latency")}
    cache.write_text(
        f"# greedy on this run's env.toml, {episodes} episodes from seed {seed}\n"
        + "".join(f"{k} = {v!r}\n" for k, v in ref.items())
    )
    return ref


def learning_curve(run_dir: str | Path, up_to: int | None = None, reference: dict[str, float] | None = None) -> Path:
    """Plot a run's progress.csv: the episodes' miss rate and time in system, and the mean
    episode return, against agent-steps from 0 (the title gives the wall time), with
    greedy's values on the same env as dashed reference lines (``reference``, or measured
    by :func:`greedy_reference` when the run folder has its ``env.toml``)."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from xsycon_env.figures import save_figure

    run_dir = Path(run_dir)
    with open(run_dir / "progress.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("episode/miss_rate")]
    if up_to is not None:
        rows = [r for r in rows if float(r["time/total_timesteps"]) <= up_to]
    if not rows:
        raise ValueError(f"{run_dir}/progress.csv: no finished episodes logged yet")
    steps = [float(r["time/total_timesteps"]) / 1e6 for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    series = [
        ("episode/miss_rate", "miss rate (missed / spawned)"),
        ("episode/mean_latency", "time in system (ticks)"),
        ("rollout/ep_rew_mean", "episode return per carrier"),
    ]
    if reference is None and (run_dir / "env.toml").exists():
        reference = greedy_reference(run_dir)
    for ax, (key, label) in zip(axes, series):
        ax.plot(steps, [float(r[key]) if r.get(key) else float("nan") for r in rows], "o-", label="PPO")
        metric = key.split("/")[1]
        if reference and metric in reference:
            ax.axhline(reference[metric], color="k", ls="--", label=f"greedy ({reference[metric]:.3g})")
            ax.legend(fontsize=8)
        ax.set(xlabel="agent-steps (millions)", ylabel=label)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
    minutes = float(rows[-1]["time/time_elapsed"]) / 60
    fig.suptitle(
        f"PPO learning curve ({run_dir.name}): {steps[-1]:.3g}M agent-steps in {minutes:.1f} min of training\n"
        f"made by: xsycon train {run_dir / 'train.toml'}"
    )
    fig.tight_layout()
    out = run_dir / "learning_curve.png"
    save_figure(fig, out, dpi=120)
    return out
