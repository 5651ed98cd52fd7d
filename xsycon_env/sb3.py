"""Stable-Baselines3 face of the batched worlds: one sub-env per carrier, so a single
shared policy trains on every carrier of every world (parameter sharing)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv as SB3VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from xsycon_env import _core
from xsycon_env.settings import SettingsDistribution, SettingsVecEnv
from xsycon_env.vector import VecEnv, checked_seed


class XSyconVecEnv(SB3VecEnv):
    """An SB3 ``VecEnv`` of ``num_worlds x num_carriers`` sub-envs (agents).

    SB3 conventions: ``dones = terminated | truncated``; on an episode end every agent of
    that world gets ``terminal_observation`` and ``TimeLimit.truncated`` (True when the
    end was max_ticks, not the quota) in its info, plus ``episode`` (``r``: the agent's
    return, ``l``: the length) for SB3's logger and ``metrics`` (the episode's SPEC
    metrics). ``seed(s)`` makes the next ``reset`` seed world ``i`` with ``s + i``.

    With ``distribution`` (a ``[distribution]`` table, see :mod:`xsycon_env.settings`)
    every world draws its settings afresh for each episode, and its infos carry them.
    """

    def __init__(
        self,
        config: _core.Config | str | os.PathLike[str] | None = None,
        num_worlds: int = 1,
        seed: int = 0,
        threads: int = 0,
        render_mode: str | None = None,
        distribution: Mapping[str, Any] | SettingsDistribution | None = None,
        **overrides: Any,
    ) -> None:
        self.env: VecEnv | SettingsVecEnv
        if distribution is not None:
            self.env = SettingsVecEnv(config, distribution, num_worlds=num_worlds, seed=seed, **overrides)
        else:
            self.env = VecEnv(config, num_worlds=num_worlds, seed=seed, threads=threads, **overrides)
        if self.env.config.env["turns"] != "simultaneous":
            # One SB3 step is one tick of every carrier; turn-by-turn stepping does not fit
            # SB3's fixed set of sub-envs. Evaluate a trained model in turns with
            # `xsycon eval --turns sequential` instead.
            raise ValueError("env.turns: the SB3 face steps whole ticks (turns = 'simultaneous'); got 'sequential'")
        self.config = self.env.config
        self.render_mode = render_mode
        self._next_seed: int | None = seed
        self._actions = np.zeros(self.env.num_agents, dtype=np.int64)
        self._returns = np.zeros(self.env.num_agents, dtype=np.float64)
        self._lengths = np.zeros(self.env.num_worlds, dtype=np.int64)
        sizes = [self.env.agents_of(w).stop - self.env.agents_of(w).start for w in range(self.env.num_worlds)]
        self._world_of = np.repeat(np.arange(self.env.num_worlds), sizes)  # the world of each agent
        super().__init__(self.env.num_agents, self.env.observation_space, self.env.action_space)

    def reset(self) -> np.ndarray:
        obs = self.env.reset(seed=self._next_seed).copy()
        self._next_seed = None
        self._returns[:] = 0.0
        self._lengths[:] = 0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._next_seed = checked_seed(seed)  # now, not at the next reset
        return [seed + int(w) for w in self._world_of]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self.env._actions(np.asarray(actions).reshape(-1))

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, ended = self.env.step(self._actions)
        self._returns += rewards
        self._lengths += 1
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for e in ended:
            w = e["world"]
            rows = self.env.agents_of(w)
            for i, k in enumerate(range(rows.start, rows.stop)):
                infos[k] = {
                    "terminal_observation": e["final_observation"][i],
                    "TimeLimit.truncated": bool(e["truncated"] and not e["terminated"]),
                    "episode": {"r": float(self._returns[k]), "l": int(self._lengths[w])},
                    "metrics": e["metrics"],
                }
            self._returns[rows] = 0.0
            self._lengths[w] = 0
        return obs.copy(), rewards.astype(np.float32, copy=True), dones.copy(), infos

    def close(self) -> None:
        self.env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        # One picture per world (not per carrier: the carriers of a world share it).
        return [self.env.render(w) for w in range(self.env.num_worlds)]

    def render(self, mode: str | None = None) -> np.ndarray | None:
        return self.env.render(0)

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any):
        method = getattr(self.env, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """True for SB3's ``Monitor`` only: every sub-env already reports ``episode``
        infos (return and length) as a Monitor would, so ``evaluate_policy`` need not warn;
        no other wrapper is applied."""
        from stable_baselines3.common.monitor import Monitor

        return [wrapper_class is Monitor for _ in self._indices(indices)]
