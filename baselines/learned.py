"""A saved Stable-Baselines3 model as a policy over the carrier observation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


class LearnedPolicy:
    """Load ``path`` (a model.zip from ``xsycon train``: SB3 PPO, A2C or DQN; or the
    checkpoint folder of an RLlib run of ``xsycon train``) and act on a batch of
    observations. ``observation`` is the env's [observation] table the model was trained
    with (from the ``env.toml`` beside it), which evaluation must reuse."""

    def __init__(self, path: str | Path, seed: int | None = None, deterministic: bool = True) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"policy {self.path}: no such model file or checkpoint folder")
        self.model = None
        self.module = None
        if self.path.is_dir():
            from baselines.rllib_train import load_rllib_policy

            self.module = load_rllib_policy(self.path)
        else:
            from stable_baselines3 import A2C, DQN, PPO

            last: Exception | None = None
            for algo in (PPO, A2C, DQN):
                try:
                    self.model = algo.load(self.path, device="cpu")
                    break
                except Exception as e:  # noqa: BLE001 - try the next algorithm's format
                    last = e
            else:
                raise ValueError(f"policy {self.path}: not a PPO, A2C or DQN model ({last})")
            if seed is not None:
                self.model.set_random_seed(seed)
        self.deterministic = deterministic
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
        actions, _ = self.model.predict(np.asarray(obs), deterministic=self.deterministic)
        return np.asarray(actions, dtype=np.int64).reshape(-1)

    def act_dict(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        agents = list(observations)
        acts = self(np.stack([observations[a] for a in agents]))
        return {a: int(x) for a, x in zip(agents, acts)}
