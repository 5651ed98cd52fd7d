"""One carrier as a single-agent Gymnasium env, among teammates driven by a policy.

``gymnasium.make("xsycon/Carrier-v0", ...)`` after ``import xsycon_env`` (which
registers the id), ``gymnasium.make("xsycon_env:xsycon/Carrier-v0")`` without it, or
:func:`xsycon_env.single_agent_env`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from xsycon_env import _core
from xsycon_env.config import resolve_config
from xsycon_env.xsycon_v0 import observation_bounds

#: A teammates' policy: from the (C, observation_size) observations of all carriers to
#: C actions (the learner's entry is ignored), e.g. a baselines policy object.
Teammates = Callable[[np.ndarray], np.ndarray]


class CarrierEnv(gymnasium.Env):
    """One carrier of ``xsycon_v0`` as a Gymnasium env.

    ## Description

    Carrier ``agent`` of the swarm is the agent; its ``num_carriers - 1`` teammates act by
    ``others``: ``"greedy"`` (default) is the built-in X-SYCON controller of the core,
    which decides at each teammate's turn in the tick's random order, seeing the moves
    before it (the published controller); a callable gets every carrier's observation of
    the tick and returns their actions (carried out in the tick's random order, as in the
    ParallelEnv).

    ## Observation Space, Action Space, Rewards

    Those of ``xsycon_v0`` for one carrier: ``Box`` of the von Neumann sample (21 values
    by default), ``Discrete(7)``, and that carrier's reward (``reward.team = true`` makes
    it the team's).

    ## Starting State, Episode End

    As ``xsycon_v0``: terminated when ``served + missed >= de_quota``, truncated at
    ``max_ticks``; the last step's info holds the episode's SPEC ``metrics``.

    ## Arguments

    ``CarrierEnv(config=None, others="greedy", agent=0, render_mode=None, **overrides)``.

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        config: _core.Config | str | os.PathLike[str] | None = None,
        others: str | Teammates = "greedy",
        agent: int = 0,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        self.config = resolve_config(config, overrides)
        c = int(self.config.num_carriers)
        if isinstance(agent, bool) or not isinstance(agent, (int, np.integer)) or not 0 <= agent < c:
            raise ValueError(f"agent: expected a carrier index from 0 to {c - 1}, got {agent!r}")
        if not (others == "greedy" or callable(others)):
            raise ValueError(f'others: expected "greedy" or a callable from observations to actions, got {others!r}')
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: expected one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.agent, self.others, self.render_mode = int(agent), others, render_mode
        low, high = observation_bounds(self.config)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(_core.NUM_ACTIONS)
        self._world = _core.World(self.config, 0)
        self._obs = np.zeros((c, self.config.observation_size), dtype=np.float32)
        self._rewards = np.zeros(c, dtype=np.float32)
        self._actions = np.zeros(c, dtype=np.int64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**63))
        self._world.reset(self._obs, seed)
        return self._obs[self.agent].copy(), {}

    def step(self, action: Any):
        a = int(action) if np.ndim(action) == 0 else action
        if isinstance(a, (bool, np.bool_)) or not isinstance(a, (int, np.integer)) or not 0 <= a < _core.NUM_ACTIONS:
            raise ValueError(f"action: {action!r} is not {_core.ACTION_EXPECTED}")
        if self.others == "greedy":
            terminated, truncated = self._world.step_among_greedy(self.agent, int(a), self._obs, self._rewards)
        else:
            acts = np.asarray(self.others(self._obs), dtype=np.int64)
            if acts.shape != self._actions.shape:
                raise ValueError(f"others: returned actions of shape {acts.shape}, expected {self._actions.shape}")
            self._actions[:] = acts
            self._actions[self.agent] = a
            terminated, truncated = self._world.step(self._actions, self._obs, self._rewards)
        info = {"metrics": self._world.summary()} if terminated or truncated else {}
        return self._obs[self.agent].copy(), float(self._rewards[self.agent]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from xsycon_env import render

        return render.frame(self._world)

    @property
    def world(self) -> _core.World:
        return self._world
