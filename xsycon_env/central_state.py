"""The critic's view of the world for centralised training (MAPPO-style): each agent's
own observation followed by its world's global state, pooled.

The global state is ``state()`` of the ParallelEnv (``_core.STATE_CHANNELS``: phi_de,
phi_hz, blocked, carriers, demand_remaining, demand_beacon), each channel averaged over
square blocks to at most ``cells x cells`` values (33 x 33 -> 11 x 11 blocks of 3 x 3)
and passed through log1p (fields and remaining work span orders of magnitude; the
pooled values stay O(1)). At 33 x 33 that is 6 x 121 = 726 values per agent: the whole
state (6,534) would make a rollout buffer of 25,600 samples 670 MB.

Only training reads the extra values: the actor of a centralised-critic policy sees the
first ``local_size`` values, the agent's own observation, so the trained policy acts on
the env's observation alone (``baselines.central_critic``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from xsycon_env import _core

#: The pooled state's side, in blocks, by default (33 x 33 -> 11 x 11 blocks of 3 x 3).
CELLS = 11


def pooled_shape(height: int, width: int, cells: int) -> tuple[int, int, int]:
    """(block side, pooled height, pooled width) of a ``height x width`` world."""
    block = math.ceil(max(height, width) / cells)
    return block, math.ceil(height / block), math.ceil(width / block)


def pool_state(state: np.ndarray, cells: int = CELLS) -> np.ndarray:
    """``state`` (channels, height, width) as log1p of its block means, flattened. Edge
    blocks of a world whose side is not a multiple of the block are padded with zeros."""
    c, h, w = state.shape
    block, ph, pw = pooled_shape(h, w, cells)
    padded = np.zeros((c, ph * block, pw * block), np.float32)
    padded[:, :h, :w] = state
    means = padded.reshape(c, ph, block, pw, block).mean(axis=(2, 4))
    return np.log1p(np.maximum(means, 0.0)).reshape(-1).astype(np.float32)


class CentralStateVecEnv(VecEnvWrapper):
    """An :class:`xsycon_env.sb3.XSyconVecEnv` whose observations are
    ``[own observation | pooled state of the agent's world]`` (see the module doc).

    ``local_size`` is the own observation's length, for the actor. A truncated episode's
    ``terminal_observation`` carries the pooled state of the tick before the last (the
    world has reset by the time the step returns): the critic bootstraps that one value
    from a state one tick old.
    """

    def __init__(self, venv: Any, cells: int = CELLS) -> None:
        self.inner = venv.env  # the VecEnv or SettingsVecEnv under the SB3 face
        cfg = self.inner.config
        self.cells = cells
        _, ph, pw = pooled_shape(cfg.world_height, cfg.world_width, cells)
        local = venv.observation_space
        self.local_size = int(local.shape[0])
        self.state_size = len(_core.STATE_CHANNELS) * ph * pw
        space = spaces.Box(
            np.concatenate([local.low, np.zeros(self.state_size, np.float32)]),
            np.concatenate([local.high, np.full(self.state_size, np.inf, np.float32)]),
            dtype=np.float32,
        )
        super().__init__(venv, observation_space=space)
        self._state = np.zeros((len(_core.STATE_CHANNELS), cfg.world_height, cfg.world_width), np.float32)
        self._pooled = np.zeros((self.inner.num_worlds, self.state_size), np.float32)
        self._out = np.zeros((venv.num_envs, self.local_size + self.state_size), np.float32)

    def _extend(self, obs: np.ndarray) -> np.ndarray:
        self._out[:, : self.local_size] = obs
        for w in range(self.inner.num_worlds):
            self._pooled[w] = pool_state(self.inner.state(w, self._state), self.cells)
            self._out[self.inner.agents_of(w), self.local_size :] = self._pooled[w]
        return self._out.copy()

    def reset(self) -> np.ndarray:
        return self._extend(self.venv.reset())

    def step_wait(self) -> VecEnvStepReturn:
        before = self._pooled.copy()  # the states of the tick before this step
        obs, rewards, dones, infos = self.venv.step_wait()
        for w in range(self.inner.num_worlds):
            for k in range(*self.inner.agents_of(w).indices(self.num_envs)):
                final = infos[k].get("terminal_observation")
                if final is not None:
                    infos[k]["terminal_observation"] = np.concatenate([final, before[w]])
        return self._extend(obs), rewards, dones, infos
