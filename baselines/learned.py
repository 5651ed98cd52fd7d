"""A saved Stable-Baselines3 model as a policy over the carrier observation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


class LearnedPolicy:
    """Load ``path`` (a model.zip from ``xsycon train``; PPO, A2C or DQN) and act on a
    batch of observations. ``observation`` is the env's [observation] table the model
    was trained with (from the ``env.toml`` beside it), which evaluation must reuse."""

    def __init__(self, path: str | Path, seed: int | None = None, deterministic: bool = True) -> None:
        from stable_baselines3 import A2C, DQN, PPO

        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"policy {self.path}: no such model file")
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
        for env_toml in (self.path.parent / "env.toml", self.path.parent.parent / "env.toml"):
            if env_toml.exists():
                from xsycon_env import Config

                self.observation = Config.from_toml(env_toml.read_text()).observation
                break

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        actions, _ = self.model.predict(np.asarray(obs), deterministic=self.deterministic)
        return np.asarray(actions, dtype=np.int64).reshape(-1)

    def act_dict(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        agents = list(observations)
        acts = self(np.stack([observations[a] for a in agents]))
        return {a: int(x) for a, x in zip(agents, acts)}
