"""The X-SYCON swarm as a PettingZoo ParallelEnv (``xsycon_v0``)."""

from __future__ import annotations

import copy
import os
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from xsycon_env import _core
from xsycon_env.config import resolve_config, scenario_tables

ActionDict = dict[str, Any]


def observation_bounds(config: _core.Config) -> tuple[np.ndarray, np.ndarray]:
    """Per-feature (low, high) of a carrier's observation under ``config``.

    The fields are bounded: diffusion is a convex combination, so phi_hz never exceeds
    hz_source and, with a cap, phi_de never exceeds de_cap (no cap: unbounded). Sensor
    noise can push a sensed value past these, so with noise the fields are unbounded.
    """
    names = config.observation_names
    tables = scenario_tables(config)
    sensing = tables.get("sensing")
    placed = bool(tables.get("beacons", {}).get("placed"))
    low = np.zeros(len(names), dtype=np.float32)
    high = np.full(len(names), np.inf, dtype=np.float32)
    normalized = config.observation["scale"] == "normalized"
    de_scale = 1.0 / (config.s0 + config.alpha * config.u_max + config.beacon_bonus) if normalized else 1.0
    hz_scale = 1.0 / config.hz_source if normalized and config.hz_source > 0 else 1.0
    noisy = config.observation["field_noise"] > 0 or (sensing is not None and sensing["noise"] > 0)
    # Placed beacons ([beacons]) write phi_de uncapped.
    de_high = config.de_cap * de_scale if config.de_cap > 0 and not noisy and not placed else np.inf
    hz_high = config.hz_source * hz_scale if not noisy else np.inf
    count_high = float(config.num_carriers - 1) * (0.25 if normalized else 1.0)
    for i, name in enumerate(names):
        feature = name.split(".")[-1]
        if feature == "phi_de":
            high[i] = de_high
        elif feature == "phi_hz":
            high[i] = hz_high
        elif feature in ("blocked", "crowded"):
            high[i] = 1.0
        elif feature == "carriers":
            high[i] = count_high
        elif feature.startswith("heading_"):
            low[i], high[i] = -1.0, 1.0
        elif feature == "demands_nearby":
            high[i] = float(config.max_active_des)
        elif feature == "battery":
            high[i] = 1.0
    return low, high


def state_space(config: _core.Config) -> spaces.Box:
    """The space of ``state()``: STATE_CHANNELS x world_height x world_width."""
    shape = (len(_core.STATE_CHANNELS), int(config.world_height), int(config.world_width))
    high = np.full(shape, np.inf, dtype=np.float32)
    high[1] = config.hz_source
    high[2] = high[4] = high[5] = 1.0
    high[3] = config.num_carriers
    if config.de_cap > 0:
        high[0] = config.de_cap
    return spaces.Box(np.zeros(shape, np.float32), high, dtype=np.float32)


def check_action(agent: str, v: Any, one: bool = False) -> int:
    """``v`` as an action of ``agent``, or a TypeError / ValueError naming both: as
    ``actions['carrier_3']``, the entry of the dict a ParallelEnv's step takes, or with
    ``one``, as the action an AEC env's step takes for ``agent_selection``."""
    where = f"action of {agent!r} (the agent_selection)" if one else f"actions[{agent!r}]"
    if isinstance(v, np.ndarray) and v.shape == ():
        v = v.item()
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"{where}: expected {_core.ACTION_EXPECTED}, got {v!r}")
    if not 0 <= v < _core.NUM_ACTIONS:
        raise ValueError(f"{where}: action {v} is not {_core.ACTION_EXPECTED}")
    return int(v)


def with_turns(config: _core.Config, turns: str | None) -> _core.Config:
    """``config`` with ``env.turns`` set to ``turns`` (None: as it is)."""
    if turns is None or config.env["turns"] == turns:
        return config
    return config.replace(env={"turns": turns})


class SwarmEnvBase:
    """What the ParallelEnv and the AEC env share: construction from a config (agents,
    world, reward buffer, spaces, state), the cached per-agent spaces, the seeded reset
    of the world, and what they show of it (state, world, rendering, closing)."""

    metadata: dict[str, Any]

    def _init_swarm(self, config: _core.Config, render_mode: str | None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: expected one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.config = config
        self.render_mode = render_mode
        n = int(config.num_carriers)
        self.possible_agents = [f"carrier_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._world = _core.World(config, 0)
        self._obs = np.zeros((n, config.observation_size), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float32)
        self._seeded = False
        low, high = observation_bounds(config)
        self._observation_space = spaces.Box(low, high, dtype=np.float32)
        self._action_space = spaces.Discrete(_core.NUM_ACTIONS)
        self.state_space = state_space(config)
        self._state = np.zeros(self.state_space.shape, dtype=np.float32)
        self._viewer: Any = None

    # Spaces: one object each, returned for every agent.
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Discrete:
        self._check_agent(agent)
        return self._action_space

    def _check_agent(self, agent: str) -> None:
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; agents are carrier_0 .. carrier_{len(self._index) - 1}")

    def _reset_world(self, seed: int | None) -> None:
        """Reset the world into ``_obs``: with ``seed``, or a fresh random one the first
        time, then the next seed of the chain (the binding checks seeds, named errors)."""
        if seed is None and not self._seeded:
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0])
        if seed is not None:
            self._world.reset(self._obs, seed)
            self._seeded = True
        else:
            self._world.reset(self._obs)

    def state(self) -> np.ndarray:
        """Global view: channels phi_de, phi_hz, blocked, carriers, demand_remaining,
        demand_beacon, each (world_height, world_width), row 0 = min_pycor."""
        self._world.state(self._state)
        return self._state.copy()

    @property
    def world(self) -> _core.World:
        """The underlying world (read-only views of fields, carriers and demands)."""
        return self._world

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """A frame of the world (``rgb_array``) or a window (``human``), as
        ``render_mode`` says. ``mode`` is accepted for old callers (RLlib passes one) and
        ignored: the render mode is fixed at construction, as Gymnasium prescribes."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from xsycon_env import render

        frame = render.frame(self._world)
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            self._viewer = render.Window(frame.shape, fps=self.metadata["render_fps"])
        self._viewer.show(frame)
        return None

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


class XSyconParallelEnv(SwarmEnvBase, ParallelEnv):
    """Communication-free swarm response: carriers climb diffusing demand and hazard fields.

    ## Description

    The X-SYCON model (Baek & Martin, 2025) on a ``world_width`` x ``world_height`` torus
    (33 x 33 by default). Demands (incidents) appear at random, emit a demand field
    ``phi_de`` that diffuses and decays, and need ``required_time`` units of work from
    carriers within ``service_radius``; blocked cells emit a hazard field ``phi_hz``.
    Every carrier is an agent that sees only its own cell and its four von Neumann
    neighbours. The rules are those of ``shared/SPEC.md``; the reference controller is
    ``baselines.GreedyPolicy``.

    ## Observation Space

    ``Box(float32, (21,))`` per carrier (more with the optional features below). For each
    cell ``k`` of [here, north, east, south, west], four values at ``4k .. 4k+3``:

    | index  | meaning                                             | range (raw)      |
    |--------|-----------------------------------------------------|------------------|
    | 4k + 0 | phi_de of the cell                                  | [0, de_cap]      |
    | 4k + 1 | phi_hz of the cell                                  | [0, hz_source]   |
    | 4k + 2 | blocked (1) or free (0)                             | {0, 1}           |
    | 4k + 3 | number of other carriers on the cell                | [0, C - 1]       |
    | 20     | crowded: another carrier within separation_radius   | {0, 1}           |
    | 21, 22 | sin, cos of heading (``observation.heading``)       | [-1, 1]          |
    | last   | demands within service_radius (``observation.demands_nearby``) | [0, max_active_des] |

    Raw values by default, so the greedy rule applies to them literally. With
    ``observation.scale = "normalized"``, phi_de is divided by
    ``s0 + alpha u_max + beacon_bonus``, phi_hz by ``hz_source`` and counts by 4.
    ``observation.field_noise`` adds Gaussian sensor noise to the sensed fields (clipped
    at 0), from a stream of its own so it never changes the dynamics.

    ## Action Space

    ``Discrete(7)`` per carrier:

    | action | meaning                                                                 |
    |--------|-------------------------------------------------------------------------|
    | 0      | stay                                                                    |
    | 1-4    | north / east / south / west: face that neighbour's centre, advance 1 unit if free (SPEC 7.4) |
    | 5      | sidestep: turn +-sidestep_deg at random, advance if free (SPEC 7.2)     |
    | 6      | wander: turn one of -90/-45/45/90 at random, advance if free (SPEC 7.5) |

    All carriers decide from the observations taken before this tick's moves; the moves
    are then carried out one carrier at a time in a fresh random order.

    ## Rewards

    Per carrier and tick (weights in the ``[reward]`` config table, defaults in brackets):
    ``work`` [0.1] x the service work it did, + ``completion`` [10] x its share of each
    demand completed (split over the carriers serving it), - ``miss`` [20] x missed
    demands / C (a miss is everyone's fault), - ``energy`` [0.01] per unit move. The
    work term is a dense signal toward demands; the completion and miss terms carry the
    paper's objectives (misses and time in system); the energy term is small so it
    only breaks ties against pointless moves. ``reward.team = true`` gives every
    carrier the team's sum.

    ## Starting State

    SPEC section 3: ``round(initial_hazard_share * hazard * N)`` random blocked patches,
    ``initial_des`` demands, carriers at random free points at least 1.0 apart with
    random headings; then the first tick's urgency, field and environment updates.

    ## Episode End

    Termination (all agents): ``served + missed >= de_quota``. Truncation (all agents):
    ``ticks >= max_ticks``. After either, ``agents`` is empty and every agent's info
    holds ``"metrics"``: the episode's SPEC metrics (miss_rate, mean_latency, ...).

    ## Arguments

    ``parallel_env(config=None, render_mode=None, **overrides)``: ``config`` is a
    :class:`xsycon_env.Config`, a path to a TOML config, or None (the paper defaults);
    ``overrides`` change single keys (``kappa=1.2``, ``reward={"team": True}``).

    ## Version History

    * v0: initial release.
    """

    metadata = {
        "name": "xsycon_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        config: _core.Config | str | os.PathLike[str] | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        cfg = resolve_config(config, overrides)
        if cfg.env["turns"] != "simultaneous":
            raise ValueError(
                'env.turns: the ParallelEnv decides for every carrier at once (turns = "simultaneous"); '
                'for the paper\'s turn order use the AEC env: xsycon_env.env(turns="sequential")'
            )
        self._init_swarm(cfg, render_mode)
        self._actions = np.zeros(len(self.possible_agents), dtype=np.int64)

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Begin an episode: ``seed``'s world, or without one the next seed of the chain
        (a fresh random seed the first time). ``options`` are accepted and ignored, as
        PettingZoo's API test expects (it passes some): a world's parameters are its
        config's, given at construction."""
        self._reset_world(seed)
        self.agents = self.possible_agents[:]
        obs = self._obs.copy()
        observations = {a: obs[i] for i, a in enumerate(self.agents)}
        infos: dict[str, dict[str, Any]] = {a: {} for a in self.agents}
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def _action_array(self, actions: ActionDict) -> np.ndarray:
        if not self.agents:
            raise RuntimeError(
                "step() called on an env whose episode has ended (or that was never reset); call reset()"
            )
        if len(actions) != len(self.agents) or any(a not in actions for a in self.agents):
            missing = [a for a in self.agents if a not in actions]
            unknown = [a for a in actions if a not in self._index]
            parts = []
            if missing:
                parts.append(f"missing actions for {missing[:5]}{' ...' if len(missing) > 5 else ''}")
            if unknown:
                parts.append(f"unknown agents {unknown[:5]}")
            raise KeyError(
                "actions: " + "; ".join(parts) + f"; expected one action for each of {len(self.agents)} agents"
            )
        out = self._actions
        for a, v in actions.items():
            out[self._index[a]] = check_action(a, v)
        return out

    def step(self, actions: ActionDict) -> tuple[dict, dict, dict, dict, dict]:
        acts = self._action_array(actions)
        terminated, truncated = self._world.step(acts, self._obs, self._rewards)
        agents = self.agents
        obs = self._obs.copy()
        observations = {a: obs[i] for i, a in enumerate(agents)}
        rewards = dict(zip(agents, self._rewards.tolist()))
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        if terminated or truncated:
            metrics = self._world.summary()
            infos = {a: {"metrics": metrics} for a in agents}
            self.agents = []
        else:
            infos = {a: {} for a in agents}
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def __deepcopy__(self, memo: dict[int, Any]) -> XSyconParallelEnv:
        """A full copy mid-episode: world state, RNG streams, agents and buffers, so the
        copy continues exactly as the original would (a viewer window is not copied)."""
        other = XSyconParallelEnv.__new__(XSyconParallelEnv)
        memo[id(self)] = other
        for k, v in self.__dict__.items():
            if k == "_world":
                other._world = v.copy()
            elif k == "_viewer":
                other._viewer = None
            elif isinstance(v, (np.ndarray, list, dict)):
                other.__dict__[k] = copy.deepcopy(v, memo)
            else:
                other.__dict__[k] = v  # config, spaces, flags: immutable or shared on purpose
        return other

    # Pickling (SuperSuit, multiprocessing): the config and render mode travel; the
    # unpickled env starts unreset, like a freshly constructed one.
    def __getstate__(self) -> dict[str, Any]:
        return {"config": self.config.to_toml(), "render_mode": self.render_mode}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(_core.Config.from_toml(state["config"]), state["render_mode"])


def _max_cycles(overrides: dict[str, Any], max_cycles: int | None) -> dict[str, Any]:
    """PettingZoo's ``max_cycles`` convention: the episode's length in cycles (ticks), the
    config's ``max_ticks``."""
    if max_cycles is None:
        return overrides
    if isinstance(max_cycles, bool) or not isinstance(max_cycles, (int, np.integer)) or max_cycles < 1:
        raise ValueError(f"max_cycles: expected a whole number >= 1 (it sets max_ticks), got {max_cycles!r}")
    if "max_ticks" in overrides:
        raise ValueError("max_cycles and max_ticks: give one of them (max_cycles is PettingZoo's name for max_ticks)")
    return {**overrides, "max_ticks": int(max_cycles)}


def parallel_env(
    config: _core.Config | str | os.PathLike[str] | None = None,
    render_mode: str | None = None,
    max_cycles: int | None = None,
    **overrides: Any,
) -> XSyconParallelEnv:
    """The PettingZoo ParallelEnv ``xsycon_v0``. ``max_cycles`` (PettingZoo's convention)
    sets ``max_ticks``."""
    return XSyconParallelEnv(config, render_mode=render_mode, **_max_cycles(overrides, max_cycles))


def raw_env(
    config: _core.Config | str | os.PathLike[str] | None = None,
    render_mode: str | None = None,
    turns: str | None = None,
    max_cycles: int | None = None,
    **overrides: Any,
):
    """The AEC version of ``xsycon_v0``, unwrapped. ``turns`` (or the config's
    ``env.turns``): ``"simultaneous"`` is the ParallelEnv seen through PettingZoo's
    ``parallel_to_aec_wrapper`` (every carrier decides from the tick's snapshot);
    ``"sequential"`` is the native AEC env in the paper's turn order
    (:class:`xsycon_env.xsycon_aec.XSyconAECEnv`). ``max_cycles`` sets ``max_ticks``."""
    cfg = with_turns(resolve_config(config, _max_cycles(overrides, max_cycles)), turns)
    if cfg.env["turns"] == "sequential":
        from xsycon_env.xsycon_aec import XSyconAECEnv

        return XSyconAECEnv(cfg, render_mode=render_mode)
    return parallel_to_aec_wrapper(XSyconParallelEnv(cfg, render_mode=render_mode))


def env(
    config: _core.Config | str | os.PathLike[str] | None = None,
    render_mode: str | None = None,
    turns: str | None = None,
    max_cycles: int | None = None,
    **overrides: Any,
):
    """The AEC version of ``xsycon_v0`` with PettingZoo's standard wrappers
    (AssertOutOfBounds, then OrderEnforcing), as PettingZoo's ``env()`` constructors give
    it; see :func:`raw_env` for ``turns`` and ``max_cycles``. A bad action is refused at
    its own step (:class:`CheckedActions`)."""
    aec = raw_env(config, render_mode=render_mode, turns=turns, max_cycles=max_cycles, **overrides)
    return wrappers.OrderEnforcingWrapper(CheckedActions(aec))


class CheckedActions(wrappers.AssertOutOfBoundsWrapper):
    """PettingZoo's AssertOutOfBounds with the ParallelEnv's check of an action
    (:func:`check_action`): a bad one is a TypeError or ValueError naming the agent and
    the space, also under ``python -O``, where the original raises a bare
    ``AssertionError`` (and checks nothing under ``-O``). In the simultaneous mode the
    actions are only applied once every agent has given one, so without this check a bad
    action would surface at the last agent's step."""

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        done = self.terminations.get(agent, False) or self.truncations.get(agent, False)
        if not (action is None and done):
            action = check_action(agent, action, one=True)
        wrappers.BaseWrapper.step(self, action)
