"""A centralised dispatcher with full information: the ceiling for local policies.

``OraclePolicy`` sees every demand (place, remaining work, age), every carrier and the
obstructed patches (hazard-blocked, and walls in a map scenario), and moves carriers with
the env's own actions, so it plays the same game as a local policy, with the one
constraint lifted: that a carrier knows only its von Neumann field sample.

The plan. Work on a demand is additive (every carrier within ``service_radius`` removes
``service_rate`` per tick), so a demand with remaining work ``R`` reached by carriers at
times ``t_1 <= t_2 <= ...`` is done at the water level ``T`` where
``sum_i max(0, T - t_i) * rate = R``, which equals ``min_k (R / rate + t_1 + ... + t_k) / k``.
Carriers are assigned one at a time, each time to the (carrier, demand) pair that lowers
the sum of the demands' completion times the most (a demand with no carrier counts as
never done, so every demand gets a carrier first, the nearest in travel time); the
travel times are breadth-first distances on the grid around obstructed patches, to the
patches from which a carrier surely serves (the whole patch within service_radius). A
demand older than ``miss_cutoff`` minus its completion time would be missed anyway, so
completion times count double past the cut-off. A demand whose sure patches are all
blocked is served from the free patches whose centre is within the radius. The plan is remade whenever the world
changes (a demand appears or ends, a patch is blocked or freed); in between, carriers
follow their distance fields, and a carrier within service_radius of its demand stays.
Carriers the plan leaves free (nothing for them to speed up) stay where they are.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from xsycon_env import _core

STAY = 0
SIDESTEP = 5
#: Env actions 1..4 move to the N, E, S, W neighbour patch (SPEC 7 moves).
MOVES = np.array([1, 2, 3, 4])
#: A demand with no carrier: its completion time for the plan (larger than any real one).
NEVER = 1e7


def completion_times(remaining: float, arrivals: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """The water level of a demand with ``remaining`` work (in carrier-ticks) served by the
    carriers arriving at ``arrivals`` (sorted) plus one more arriving at each of
    ``candidates``: ``min`` over the first ``j`` of ``arrivals`` plus the candidate of
    ``(remaining + their sum) / (j + 1)``, and over the first ``k`` alone (exact: the
    minimum over every subset is reached by a prefix of the merged order)."""
    prefix = np.concatenate([[0.0], np.cumsum(arrivals)])
    j = np.arange(len(prefix))
    with_candidate = ((remaining + prefix[None, :] + candidates[:, None]) / (j + 1)[None, :]).min(axis=1)
    if len(arrivals):
        return np.minimum(with_candidate, water_level(remaining, arrivals))
    return with_candidate


def water_level(remaining: float, arrivals: np.ndarray) -> float:
    """The completion time of a demand with ``remaining`` work served by carriers
    arriving at ``arrivals`` (sorted, at least one): min over k of the first k's level."""
    return float(((remaining + np.cumsum(arrivals)) / np.arange(1, len(arrivals) + 1)).min())


class OraclePolicy:
    """The full-information dispatcher (see the module docstring) for the worlds of a
    :class:`xsycon_env.vector.VecEnv`; ``policy.act_worlds(venv)`` returns one action per
    agent. ``needs_worlds`` tells the evaluation loop to call it that way."""

    needs_worlds = True

    def __init__(self, config: _core.Config | None = None, seed: int | None = None) -> None:
        self._plans: dict[int, _Plan] = {}

    def seed(self, seed: int | None) -> None:
        self._plans.clear()

    def act_worlds(self, venv: Any) -> np.ndarray:
        actions = np.zeros(venv.num_agents, dtype=np.int64)
        for w in range(venv.num_worlds):
            world = venv.world(w)
            plan = self._plans.get(w)
            if plan is None or plan.episode != world.episode_seed:
                plan = self._plans[w] = _Plan(world)
            actions[venv.agents_of(w)] = plan.act(world)
        return actions

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        raise TypeError("the oracle acts on the worlds' full state, not on observations: call act_worlds(venv)")


class _Plan:
    """One world's dispatch plan, remade when its demands or obstructed patches change."""

    def __init__(self, world: _core.World) -> None:
        cfg = world.config
        self.episode = world.episode_seed
        self.height, self.width = world.blocked.shape
        self.min_px, self.min_py = -(self.width // 2), -(self.height // 2)
        self.radius = float(cfg.service_radius)
        self.rate = float(cfg.service_rate)
        self.cutoff = float(cfg.miss_cutoff)
        walls = world.scenario.get("walls")
        self.walls = np.asarray(walls, dtype=bool) if walls is not None else None
        # The N, E, S, W neighbour of every patch (flat index, row = pycor - min_pycor).
        iy, ix = np.divmod(np.arange(self.height * self.width), self.width)
        h, wd = self.height, self.width
        self.neighbours = np.stack(
            [((iy + 1) % h) * wd + ix, iy * wd + (ix + 1) % wd, ((iy - 1) % h) * wd + ix, iy * wd + (ix - 1) % wd],
            axis=1,
        )
        # Where to send a carrier, best first: offsets whose whole patch lies within the
        # service radius (there it serves wherever in the patch it stands), then those
        # whose centre does (a demand walled in by blocked patches can still be served
        # from beyond them), then the ring just outside (to wait for a way in).
        r = int(np.ceil(self.radius)) + 1
        offsets = [(dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1)]
        self.rings = [
            [o for o in offsets if np.hypot(abs(o[0]) + 0.5, abs(o[1]) + 0.5) <= self.radius] or [(0, 0)],
            [o for o in offsets if np.hypot(*o) <= self.radius],
            [o for o in offsets if np.hypot(*o) <= self.radius + 1],
        ]
        self.key: tuple[Any, ...] | None = None

    def _patches(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        px = np.floor(x + 0.5).astype(np.int64) - self.min_px
        py = np.floor(y + 0.5).astype(np.int64) - self.min_py
        return (py % self.height) * self.width + px % self.width

    def _replan(self, world: _core.World, obstructed: np.ndarray, demands: dict[str, np.ndarray]) -> None:
        self.ids = demands["id"].copy()
        n = len(self.ids)
        self.fields = np.empty((n, self.height * self.width), dtype=np.float64)
        free = ~obstructed.reshape(-1)
        here = self._patches(world.carriers[:, 0], world.carriers[:, 1])
        self.walled = np.zeros(n, dtype=bool)
        for d in range(n):
            for ring in self.rings:
                targets = [
                    ((demands["pycor"][d] + dy - self.min_py) % self.height) * self.width
                    + (demands["pxcor"][d] + dx - self.min_px) % self.width
                    for dx, dy in ring
                ]
                reachable = [t for t in targets if free[t]]
                if reachable:
                    break
            else:
                reachable = targets  # boxed in entirely: no free patch near it
            dist = _core.grid_distances(obstructed, reachable).reshape(-1).astype(np.float64)
            dist[dist < 0] = np.inf
            self.walled[d] = not np.isfinite(dist[here]).any()
            if self.walled[d]:
                # No compass path from any carrier (a pocket of free patches inside blocked
                # ones): head straight for it and slip through diagonal gaps by sidestepping,
                # as carriers with continuous positions can.
                dist = _core.grid_distances(np.zeros_like(obstructed), reachable).reshape(-1).astype(np.float64)
            self.fields[d] = dist
        self.assign = np.full(len(world.carriers), -1, dtype=np.int64)
        if n:
            self._dispatch(world, demands, free)

    def _travel(self, carriers: np.ndarray, free: np.ndarray) -> np.ndarray:
        """Ticks for each carrier (rows) to reach each demand's sure patches (columns)."""
        here = self._patches(carriers[:, 0], carriers[:, 1])
        t = self.fields[:, here].T  # (C, n): from the carrier's own patch
        # A carrier on a blocked patch leaves through its best free neighbour.
        stuck = ~free[here]
        if stuck.any():
            nb = self.neighbours[here[stuck]]  # (s, 4)
            via = np.where(free[nb][:, None, :], self.fields[:, nb].transpose(1, 0, 2), np.inf).min(axis=2)
            t[stuck] = via + 1
        return t

    def _dispatch(self, world: _core.World, demands: dict[str, np.ndarray], free: np.ndarray) -> None:
        carriers = world.carriers
        travel = self._travel(carriers, free)  # (C, n)
        c, n = travel.shape
        age = world.ticks - demands["t_create"].astype(np.float64)
        work = demands["remaining"].astype(np.float64) / self.rate  # carrier-ticks
        arrivals: list[list[float]] = [[] for _ in range(n)]
        current = np.full(n, NEVER)
        gains = np.empty((c, n))
        for d in range(n):
            gains[:, d] = self._gain(d, current[d], work[d], age[d], [], travel[:, d])
        free_carriers = np.ones(c, dtype=bool)
        for _ in range(c):
            masked = np.where(free_carriers[:, None], gains, -np.inf)
            k, d = np.unravel_index(int(np.argmax(masked)), masked.shape)
            if not masked[k, d] > 0:
                break
            self.assign[k] = d
            free_carriers[k] = False
            arrivals[d].append(float(travel[k, d]))
            arrivals[d].sort()
            current[d] = water_level(work[d], np.array(arrivals[d]))
            gains[:, d] = self._gain(d, current[d], work[d], age[d], arrivals[d], travel[:, d])

    def _cost(self, level: np.ndarray, age: float) -> np.ndarray:
        # Time in system from now; past the miss cut-off the demand is lost: count it double.
        late = np.maximum(0.0, age + level - self.cutoff)
        return level + late

    def _gain(
        self, d: int, level: float, work: float, age: float, arrivals: list[float], travel: np.ndarray
    ) -> np.ndarray:
        finite = np.isfinite(travel)
        new = np.full(len(travel), np.inf)
        if finite.any():
            new[finite] = completion_times(work, np.array(arrivals), travel[finite])
        before = NEVER if level >= NEVER else self._cost(np.array([level]), age)[0]
        return np.where(finite, before - self._cost(new, age), -np.inf)

    def act(self, world: _core.World) -> np.ndarray:
        blocked = world.blocked
        obstructed = blocked | self.walls if self.walls is not None else blocked
        demands = world.demands
        key = (demands["id"].tobytes(), obstructed.tobytes())
        if key != self.key:
            self._replan(world, obstructed, demands)
            self.key = key
        carriers = world.carriers
        actions = np.full(len(carriers), STAY, dtype=np.int64)
        mine = np.flatnonzero(self.assign >= 0)
        if not len(mine):
            return actions
        d = self.assign[mine]
        # Already within the service radius of its demand: stay and work.
        dx = _wrapped(carriers[mine, 0] - demands["pxcor"][d], self.width)
        dy = _wrapped(carriers[mine, 1] - demands["pycor"][d], self.height)
        moving = np.hypot(dx, dy) > self.radius
        k, d = mine[moving], d[moving]
        here = self._patches(carriers[k, 0], carriers[k, 1])
        nb = self.neighbours[here]  # (m, 4)
        free = ~obstructed.reshape(-1)
        dist = np.where(free[nb], self.fields[d[:, None], nb], np.inf)
        best = dist.argmin(axis=1)
        ok = np.isfinite(dist[np.arange(len(k)), best])
        actions[k[ok]] = MOVES[best[ok]]
        walled = self.walled[d]
        if walled.any():
            # Toward a walled-in demand: the straight way; where it is blocked, sidestep.
            straight = self.fields[d[walled][:, None], nb[walled]].argmin(axis=1)
            open_ahead = free[nb[walled][np.arange(walled.sum()), straight]]
            actions[k[walled]] = np.where(open_ahead, MOVES[straight], SIDESTEP)
        return actions


def _wrapped(delta: np.ndarray, size: int) -> np.ndarray:
    """The shortest wrapped displacement on a torus axis of ``size`` patches."""
    return (delta + size / 2) % size - size / 2
