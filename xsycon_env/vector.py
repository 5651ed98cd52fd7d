"""Batched worlds: N worlds x C carriers stepped in Rust as one flat batch of agents."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from xsycon_env import _core
from xsycon_env.config import resolve_config
from xsycon_env.xsycon_v0 import observation_bounds


def checked_seed(seed: Any) -> int:
    """``seed`` as the core takes it, an integer from 0 to 2^64 - 1, or the core's
    TypeError / ValueError: for the faces that keep a seed for later (``int()`` would
    turn 1.5 into 1)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed: expected an integer, got {type(seed).__name__} {seed!r}")
    if not 0 <= seed <= 2**64 - 1:
        raise ValueError(f"seed: expected an integer from 0 to {2**64 - 1}, got {seed}")
    return int(seed)


def checked_actions(actions: Any, num_agents: int, whose: Callable[[int], str]) -> np.ndarray:
    """``actions`` as a contiguous int64 array of ``num_agents`` actions in 0..6, or a
    TypeError / ValueError naming the first bad agent (``whose(k)`` says where it is)."""
    a = np.asarray(actions)
    if a.dtype.kind not in "iu":
        raise TypeError(f"actions: expected an integer array (dtype int64), got dtype {a.dtype}")
    if a.shape != (num_agents,):
        raise ValueError(f"actions: expected shape ({num_agents},) (one per agent), got {a.shape}")
    # Checked before the cast to int64, so that a huge unsigned value is named as it is.
    bad = np.flatnonzero((a < 0) | (a >= _core.NUM_ACTIONS)) if a.size else ()
    if len(bad):
        k = int(bad[0])
        raise ValueError(f"agent {k} ({whose(k)}): action {a[k]} is not {_core.ACTION_EXPECTED}")
    return np.ascontiguousarray(a, dtype=np.int64)


class VecEnv:
    """``num_worlds`` copies of ``xsycon_v0`` stepped together, in parallel in Rust.

    Agent ``k`` is carrier ``k % C`` of world ``k // C``. Observations, actions, rewards
    and episode ends are those of the ParallelEnv. World ``i`` of a VecEnv seeded ``s``
    is the ParallelEnv reset with seed ``s + i``, and it continues that env's seed chain
    when it resets itself (so the two give identical rollouts for identical actions).

    The arrays returned by :meth:`reset` and :meth:`step` are buffers owned by this
    object and rewritten in place by the next call (Rust writes into them, no copies);
    copy what you keep.

    Worlds reset themselves when their episode ends. ``step`` then returns, in
    ``infos``, one dict per ended world: ``{"world", "metrics", "final_observation",
    "terminated", "truncated"}``; the observations returned for that world are already
    those of its new episode.
    """

    def __init__(
        self,
        config: _core.Config | str | os.PathLike[str] | None = None,
        num_worlds: int = 1,
        seed: int = 0,
        threads: int = 0,
        **overrides: Any,
    ) -> None:
        self.config = resolve_config(config, overrides)
        # The binding checks num_worlds, seed and threads (integers only, named errors).
        self._worlds = _core.VecWorlds(self.config, num_worlds, seed, threads)
        self._seed = int(seed)
        self.num_worlds = self._worlds.num_worlds
        self.num_carriers = self._worlds.num_carriers
        self.num_agents = self._worlds.num_agents
        d = self._worlds.observation_size
        low, high = observation_bounds(self.config)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(_core.NUM_ACTIONS)
        self.observations = np.zeros((self.num_agents, d), dtype=np.float32)
        self.rewards = np.zeros(self.num_agents, dtype=np.float32)
        self.terminated = np.zeros(self.num_agents, dtype=bool)
        self.truncated = np.zeros(self.num_agents, dtype=bool)
        self._final = np.zeros((self.num_carriers, d), dtype=np.float32)
        self._seeded_once = False

    def __repr__(self) -> str:
        return f"<VecEnv {self.num_worlds} worlds x {self.num_carriers} carriers: {self.config!r}, seed {self._seed}>"

    def agents_of(self, w: int) -> slice:
        """The agents (rows of the buffers) of world ``w``."""
        c = self.num_carriers
        return slice(w * c, (w + 1) * c)

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Reset every world (world ``i`` with ``seed + i``; None = the constructor's seed
        the first time, then each world's next seed) and return the observations."""
        if seed is None and not self._seeded_once:
            seed = self._seed
        self._seeded_once = True
        self._worlds.reset(self.observations, seed)
        self.terminated[:] = False
        self.truncated[:] = False
        return self.observations

    def _actions(self, actions: Any) -> np.ndarray:
        c = self.num_carriers
        return checked_actions(actions, self.num_agents, lambda k: f"world {k // c}, carrier {k % c}")

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One tick in every world. ``actions``: integers in 0..6, shape (num_agents,)."""
        if self.config.env["turns"] == "sequential":
            raise RuntimeError("this VecEnv takes turns (env.turns = 'sequential'): use reset_turns() and step_turn()")
        ended = self._worlds.step(
            self._actions(actions), self.observations, self.rewards, self.terminated, self.truncated
        )
        return self.observations, self.rewards, self.terminated, self.truncated, self._infos(ended)

    # ---- sequential turns (env.turns = "sequential") -------------------------------

    def reset_turns(self, seed: int | None = None) -> np.ndarray:
        """Sequential mode: reset every world (seeds as :meth:`reset`) and return the
        first turn's observations, one row per world: the observation of the carrier
        whose turn it is in that world (``self.acting``, shape (num_worlds,))."""
        if seed is None and not self._seeded_once:
            seed = self._seed
        self._seeded_once = True
        self._turn_buffers()
        self._worlds.reset_turns(self.turn_observations, self.acting, seed)
        return self.turn_observations

    def step_turn(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]], bool]:
        """Sequential mode: one turn in every world; ``actions`` has one action per world
        (for its acting carrier). Every world has the same carriers, so all finish their
        tick at the same turn (``tick_done``); ``rewards``, ``terminated`` and
        ``truncated`` (one per agent, as in :meth:`step`) are set on that turn and zero /
        False on the others; ``infos`` lists the worlds whose episode ended (they are
        reset). Returns the next turn's observations (one row per world), rewards,
        terminated, truncated, infos, tick_done."""
        a = np.asarray(actions)
        if a.dtype.kind not in "iu" or a.shape != (self.num_worlds,):
            raise ValueError(
                f"actions: expected {self.num_worlds} integers (one per world, for its acting carrier), "
                f"got dtype {a.dtype} shape {a.shape}"
            )
        bad = np.flatnonzero((a < 0) | (a >= _core.NUM_ACTIONS))
        if len(bad):
            w = int(bad[0])
            raise ValueError(f"world {w} (carrier {self.acting[w]}): action {a[w]} is not {_core.ACTION_EXPECTED}")
        tick_done, ended = self._worlds.turn_step(
            np.ascontiguousarray(a, dtype=np.int64),
            self.turn_observations,
            self.acting,
            self.rewards,
            self.terminated,
            self.truncated,
        )
        return self.turn_observations, self.rewards, self.terminated, self.truncated, self._infos(ended), tick_done

    def _turn_buffers(self) -> None:
        if not hasattr(self, "turn_observations"):
            self.turn_observations = np.zeros((self.num_worlds, self.observations.shape[1]), dtype=np.float32)
            self.acting = np.zeros(self.num_worlds, dtype=np.int64)

    def _infos(self, ended: list[int]) -> list[dict[str, Any]]:
        infos = []
        for w in ended:
            metrics, terminated, truncated = self._worlds.finished(w, self._final)
            infos.append(
                {
                    "world": w,
                    "metrics": metrics,
                    "final_observation": self._final.copy(),
                    "terminated": terminated,
                    "truncated": truncated,
                }
            )
        return infos

    def world(self, i: int) -> _core.World:
        """A copy of world ``i`` as it is now (for rendering or inspection)."""
        return self._worlds.snapshot(i)

    def state(self, i: int, out: np.ndarray | None = None) -> np.ndarray:
        """World ``i``'s global view, as the ParallelEnv's ``state()`` (channels
        ``_core.STATE_CHANNELS`` x height x width), written into ``out`` if given."""
        if out is None:
            out = np.zeros((len(_core.STATE_CHANNELS), self.config.world_height, self.config.world_width), np.float32)
        self._worlds.state(i, out)
        return out

    def render(self, world: int = 0) -> np.ndarray:
        """An RGB frame of world ``world``."""
        from xsycon_env import render

        return render.frame(self.world(world))

    def close(self) -> None:
        pass
