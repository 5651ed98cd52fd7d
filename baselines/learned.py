"""A saved Stable-Baselines3 model as a policy over the carrier observation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from xsycon_env.files import refuse_special_file


def _policy_module(path: Path) -> str:
    """The module of the policy class an SB3 model.zip was saved with ('' if unreadable)."""
    import json
    import zipfile

    try:
        data = json.loads(zipfile.ZipFile(path).read("data"))
        return str(data.get("policy_class", {}).get("__module__", ""))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return ""


class LearnedPolicy:
    """Load ``path`` (a model.zip from ``xsycon train``: SB3 PPO, A2C or DQN; or the
    checkpoint folder of an RLlib run of ``xsycon train``) and act on a batch of
    observations. ``observation`` is the env's [observation] table the model was trained
    with (from the ``env.toml`` beside it), which evaluation must reuse."""

    def __init__(self, path: str | Path, seed: int | None = None, deterministic: bool = True) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"policy {self.path}: no such model file or checkpoint folder")
        refuse_special_file(self.path, f"policy {self.path}", "a model.zip from `xsycon train` or an RLlib run folder")
        self.model = None
        self.module = None
        if self.path.is_dir():
            from baselines.rllib_train import load_rllib_policy

            self.module = load_rllib_policy(self.path)
        else:
            from stable_baselines3 import A2C, DQN, PPO

            algos: list[Any] = [PPO, A2C, DQN]
            if _policy_module(self.path).startswith("sb3_contrib.common.recurrent"):
                try:
                    from sb3_contrib import RecurrentPPO
                except ImportError as e:
                    raise ImportError(f"policy {self.path}: a RecurrentPPO model needs sb3-contrib") from e
                # PPO.load would accept it too, and then act without its memory.
                algos = [RecurrentPPO]
            last: Exception | None = None
            for algo in algos:
                try:
                    self.model = algo.load(self.path, device="cpu")
                    break
                except Exception as e:  # noqa: BLE001 - try the next algorithm's format
                    last = e
            else:
                raise ValueError(f"policy {self.path}: not a PPO, RecurrentPPO, A2C or DQN model ({last})")
            if seed is not None:
                self.model.set_random_seed(seed)
        self.deterministic = deterministic
        # A recurrent policy's memory, one row per agent of the batch it acts on; a batch
        # of another size starts afresh (a new evaluation).
        self.recurrent = self.model is not None and type(self.model).__name__ == "RecurrentPPO"
        # A centralised-critic (MAPPO) model was trained on [observation | pooled state];
        # its actor reads the observation only, so the rest is padded with zeros.
        self.padding = 0
        if self.model is not None and _policy_module(self.path) == "baselines.central_critic":
            self.padding = int(self.model.observation_space.shape[0]) - int(self.model.policy.local_size)
        self._state: Any = None
        self.observation: dict[str, Any] | None = None
        # The env config saved by `xsycon train`: beside the model, or one level up for
        # a checkpoint in checkpoints/.
        for env_toml in (self.path / "env.toml", self.path.parent / "env.toml", self.path.parent.parent / "env.toml"):
            if env_toml.exists():
                from xsycon_env import Config

                self.observation = Config.from_toml(env_toml.read_text()).observation
                break

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.module is not None:
            import torch

            with torch.no_grad():
                out = self.module.forward_inference({"obs": torch.as_tensor(np.asarray(obs, dtype=np.float32))})
            return out["action_dist_inputs"].argmax(dim=-1).numpy().astype(np.int64).reshape(-1)
        obs = np.asarray(obs)
        if self.padding:
            obs = np.concatenate([obs, np.zeros((len(obs), self.padding), obs.dtype)], axis=1)
        if self.recurrent:
            start = self._state is None or self._state[0].shape[1] != len(obs)
            actions, state = self.model.predict(
                obs,
                state=None if start else self._state,
                episode_start=np.full(len(obs), start),
                deterministic=self.deterministic,
            )
            self._state = state
            return np.asarray(actions, dtype=np.int64).reshape(-1)
        actions, _ = self.model.predict(obs, deterministic=self.deterministic)
        return np.asarray(actions, dtype=np.int64).reshape(-1)

    def reset(self) -> None:
        """Forget a recurrent policy's memory (a new set of episodes begins)."""
        self._state = None

    def act_dict(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        agents = list(observations)
        acts = self(np.stack([observations[a] for a in agents]))
        return {a: int(x) for a, x in zip(agents, acts)}
