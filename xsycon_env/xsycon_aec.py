"""``xsycon_v0`` in the paper's own turn order: a native PettingZoo AEC env."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from pettingzoo import AECEnv

from xsycon_env import _core
from xsycon_env.config import resolve_config
from xsycon_env.xsycon_v0 import SwarmEnvBase, check_action, with_turns


class XSyconAECEnv(SwarmEnvBase, AECEnv):
    """``xsycon_v0`` with carriers acting one at a time, as in the reference model.

    Everything is as in :class:`xsycon_env.xsycon_v0.XSyconParallelEnv` (observation,
    actions, rewards, episode end, state) except the turn order.

    ## Turn order

    In every tick the carriers act in a fresh random order (SPEC 6.4, drawn from the
    run's own random stream exactly as in the simultaneous mode). ``agent_selection`` is
    the carrier whose turn it is; ``observe(agent)`` is written from the world as it is
    now, so the acting carrier sees the moves of the carriers before it. After the tick's
    last carrier the tick finishes (service, statistics, the next tick's field and
    environment updates).

    ## Rewards

    Per tick, as in the ParallelEnv. ``rewards`` changes only at the tick's last turn,
    when it holds every carrier's reward for the tick (on the other turns it is 0 for
    all); ``_cumulative_rewards`` follows PettingZoo's convention: an agent's entry is
    reset when it acts and accumulates every ``rewards`` given since, so ``last()`` at a
    carrier's turn returns its reward of the previous tick.

    ## Episode end

    At the end of the tick where the quota or max_ticks is reached every carrier is
    terminated or truncated, with the episode's SPEC metrics in its info; each is then
    stepped with ``None`` (PettingZoo's dead step) until ``agents`` is empty.

    Greedy through this env makes the decisions of the published controller: the same
    rule, at the same point of the tick, on the same world. Its random draws (the tie
    noise, the wander coin) come from the policy's own generator rather than the run's,
    so runs are the same process as the built-in controller's, not the same runs.

    ## Arguments

    ``XSyconAECEnv(config=None, render_mode=None, **overrides)``, or
    ``xsycon_env.env(config, turns="sequential")``.
    """

    metadata = {
        "name": "xsycon_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": False,
    }

    def __init__(
        self,
        config: _core.Config | str | os.PathLike[str] | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        super().__init__()
        self._init_swarm(with_turns(resolve_config(config, overrides), "sequential"), render_mode)
        self._turn_obs = np.zeros(self.config.observation_size, dtype=np.float32)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        self._reset_world(seed)
        self.agents = self.possible_agents[:]
        self.rewards = dict.fromkeys(self.agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(self.agents, 0.0)
        self.terminations = dict.fromkeys(self.agents, False)
        self.truncations = dict.fromkeys(self.agents, False)
        self.infos = {a: {} for a in self.agents}
        self.agent_selection = self.possible_agents[self._world.acting]
        if self.render_mode == "human":
            self.render()

    def observe(self, agent: str) -> np.ndarray:
        self._check_agent(agent)
        self._world.observe(self._index[agent], self._turn_obs)
        return self._turn_obs.copy()

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            self._was_dead_step(action)
            return
        a = check_action(agent, action, one=True)
        self._cumulative_rewards[agent] = 0.0
        tick_done, terminated, truncated = self._world.turn(a, self._rewards)
        if tick_done:
            self.rewards = dict(zip(self.agents, self._rewards.tolist()))
        else:
            self._clear_rewards()
        if terminated or truncated:
            metrics = self._world.summary()
            self.terminations = dict.fromkeys(self.agents, terminated)
            self.truncations = dict.fromkeys(self.agents, truncated)
            self.infos = {x: {"metrics": metrics} for x in self.agents}
            self.agent_selection = self.agents[0]
        else:
            self.agent_selection = self.possible_agents[self._world.acting]
        self._accumulate_rewards()
        if self.render_mode == "human":
            self.render()
