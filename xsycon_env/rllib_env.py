"""RLlib's own multi-agent env type over the Rust world: no PettingZoo layer in between.

``XSyconMultiAgentEnv`` is an ``ray.rllib.env.multi_agent_env.MultiAgentEnv`` whose
agents are the carriers ``carrier_0 .. carrier_{C-1}`` of one world, stepped by the
Rust VecEnv (one world, its buffers written in place, no per-step checks beyond the
action range). Observations, rewards and episode ends are those of ``xsycon_v0``; at an
episode's end every carrier's info holds the episode's SPEC ``metrics``, as in the
ParallelEnv. RLlib builds it from an env config dict ``{"config": TOML text, "seed": int}``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from xsycon_env import _core
from xsycon_env.vector import VecEnv


class XSyconMultiAgentEnv(MultiAgentEnv):
    """The carriers of one world as RLlib agents (see the module docstring)."""

    def __init__(self, config: dict[str, Any] | None = None) -> None:
        super().__init__()
        config = dict(config or {})
        # RLlib hands the env_config dict over as it was written: a misspelt key ("sed")
        # would be ignored without a word.
        unknown = sorted(set(config) - {"config", "seed"})
        if unknown:
            raise ValueError(f"env_config: unknown keys {unknown}; expected 'config' (a TOML text) and 'seed'")
        cfg = _core.Config.from_toml(config["config"]) if "config" in config else _core.Config.load(None, None)
        # The seed as given: the VecEnv names a bad one (int() turned 1.5 into 1).
        self._env = VecEnv(cfg, num_worlds=1, seed=config.get("seed", 0), threads=1)
        self.possible_agents = [f"carrier_{i}" for i in range(self._env.num_carriers)]
        self.agents = list(self.possible_agents)
        self.observation_spaces = {a: self._env.observation_space for a in self.possible_agents}
        self.action_spaces = {a: self._env.action_space for a in self.possible_agents}
        self._actions = np.zeros(len(self.possible_agents), dtype=np.int64)
        self._next: np.ndarray | None = None  # the next episode's first observations, once begun

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        # The first reset without a seed starts the constructor's seed. After an episode's
        # end the VecEnv has already begun the next one of its seed chain (as the
        # ParallelEnv's reset() without a seed would): that episode is the reset's.
        if seed is None and self._next is not None:
            obs, self._next = self._next, None
        else:
            obs, self._next = self._env.reset(seed=seed).copy(), None
        self.agents = list(self.possible_agents)
        return dict(zip(self.agents, obs)), {}

    def step(self, action_dict: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        for i, a in enumerate(self.possible_agents):
            self._actions[i] = action_dict.get(a, 0)
        obs, rewards, terminated, truncated, ended = self._env.step(self._actions)
        agents = self.possible_agents
        if ended:
            # The VecEnv has already begun the next episode: report the one that ended.
            e = ended[0]
            final = e["final_observation"]
            self._next = obs.copy()
            done = {"__all__": True, **dict.fromkeys(agents, True)}
            flags_te = done if e["terminated"] else {"__all__": False, **dict.fromkeys(agents, False)}
            flags_tr = (
                done if e["truncated"] and not e["terminated"] else {"__all__": False, **dict.fromkeys(agents, False)}
            )
            infos = {a: {"metrics": e["metrics"]} for a in agents}
            return dict(zip(agents, final)), dict(zip(agents, rewards.tolist())), flags_te, flags_tr, infos
        no = {"__all__": False, **dict.fromkeys(agents, False)}
        return dict(zip(agents, obs.copy())), dict(zip(agents, rewards.tolist())), no, dict(no), {}
