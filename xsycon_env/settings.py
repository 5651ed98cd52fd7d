"""Worlds whose settings are drawn from a distribution: one policy trained across a grid.

A ``[distribution]`` table names config keys and what each world draws for them::

    [distribution]
    num_carriers = [10, 25, 50, 100]        # a list: one of its values
    p_new_de = { low = 0.02, high = 0.06 }  # a range: uniform on [low, high]
    beacon_bonus = [4.0, 0.0]
    scenario = ["none", "../scenarios/wind.toml", "../scenarios/obstacle_map.toml"]

``scenario`` lists scenario configs (paths relative to the file the table is in, or
"none": the paper's model); an episode lays the scenario tables (``[map]``, ``[wind]``,
... of :data:`xsycon_env.config.SCENARIO_TABLES`) of the one it draws over its other
settings. Only the tables are taken: the file's top-level keys (its C, hazard, ...) are
not, so that the other keys of the distribution stay the only source of those.

Every key but ``num_carriers`` is drawn afresh for every episode of every world, from
that world's own seeded stream (so a run is reproducible and the worlds are
independent). ``num_carriers`` sets the number of agents, which a vector env keeps
fixed: world ``i`` takes the ``i % len``-th value of its list for all its episodes
(repeat a value in the list to weight it).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from xsycon_env import _core
from xsycon_env.config import SCENARIO_TABLES, resolve_config, scenario_tables
from xsycon_env.vector import VecEnv, checked_actions, checked_seed
from xsycon_env.xsycon_v0 import observation_bounds

#: The table a training config uses for the distribution of settings.
TABLE = "[distribution]"

#: The ``scenario`` entry that means the paper's model (no scenario table).
NO_SCENARIO = "none"


def load_scenario(entry: Any, base_dir: Path) -> dict[str, Any]:
    """The scenario tables of one ``scenario`` entry: "none" (no table) or a config file."""
    if entry == NO_SCENARIO:
        return {}
    if not isinstance(entry, str):
        raise ValueError(f"{TABLE} scenario: expected paths to scenario configs or {NO_SCENARIO!r}, got {entry!r}")
    path = base_dir / entry
    if not path.is_file():
        raise ValueError(f"{TABLE} scenario {entry!r}: no such config file ({path})")
    try:
        tables = scenario_tables(_core.Config.load(path))
    except _core.ConfigError as e:
        raise ValueError(f"{TABLE} scenario {entry!r}: {e}") from None
    if not tables:
        raise ValueError(
            f"{TABLE} scenario {entry!r}: has no scenario table (expected one of {', '.join(SCENARIO_TABLES)}); "
            f"write {NO_SCENARIO!r} for the paper's model"
        )
    return tables


class SettingsDistribution:
    """The validated ``[distribution]`` table: per config key, a list of choices or a
    ``{low, high}`` range. Checked against ``config``: every key must be a config key,
    and the extremes of every key must make a valid config. ``scenario`` paths are
    relative to ``base_dir`` (the folder of the training config; default: the working
    directory)."""

    def __init__(
        self, table: Mapping[str, Any], config: _core.Config, base_dir: str | os.PathLike[str] | None = None
    ) -> None:
        if not isinstance(table, Mapping) or not table:
            raise ValueError(f"{TABLE}: expected a table of config keys, got {table!r}")
        self.choices: dict[str, list[Any]] = {}
        self.ranges: dict[str, tuple[float, float]] = {}
        # The scenario names drawn (as written) and the tables each lays over a config.
        self.scenarios: dict[str, dict[str, Any]] = {}
        table = dict(table)
        if "scenario" in table:
            entries = table.pop("scenario")
            if not isinstance(entries, list) or not entries:
                raise ValueError(f"{TABLE} scenario: expected a list of scenario configs, got {entries!r}")
            base = Path(base_dir) if base_dir is not None else Path.cwd()
            self.scenarios = {e: load_scenario(e, base) for e in entries}
            self.choices["scenario"] = list(entries)
        for key, spec in table.items():
            if isinstance(spec, list):
                if not spec:
                    raise ValueError(f"{TABLE} {key}: expected at least one value, got []")
                self.choices[key] = list(spec)
            elif isinstance(spec, Mapping) and set(spec) == {"low", "high"}:
                low, high = spec["low"], spec["high"]
                if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (low, high)):
                    raise ValueError(f"{TABLE} {key}: low and high must be numbers, got {low!r} and {high!r}")
                if not low <= high:
                    raise ValueError(f"{TABLE} {key}: expected low <= high, got low = {low}, high = {high}")
                if key == "num_carriers":
                    raise ValueError(f"{TABLE} num_carriers: expected a list (one value per world), got a range")
                self.ranges[key] = (float(low), float(high))
            else:
                raise ValueError(
                    f"{TABLE} {key}: expected a list of values or {{ low = ..., high = ... }}, got {spec!r}"
                )
        known = set(config.to_dict())
        for key in table:
            if key not in known:
                raise ValueError(f"{TABLE} {key}: not a config key (see paper.toml for the keys)")
        # Every extreme must make a valid config, so that no draw fails mid-training.
        for key, values in self.choices.items():
            for v in values:
                self._check(config, key, v)
        for key, (low, high) in self.ranges.items():
            self._check(config, key, low)
            self._check(config, key, high)

    def apply(self, config: _core.Config, settings: Mapping[str, Any]) -> _core.Config:
        """``config`` with one draw's settings (a ``scenario`` name lays its tables)."""
        settings = dict(settings)
        name = settings.pop("scenario", None)
        tables = self.scenarios[name] if name is not None else {}
        return config.replace(**settings, **tables)

    def _check(self, config: _core.Config, key: str, value: Any) -> None:
        try:
            cfg = self.apply(config, {key: value})
        except (_core.ConfigError, TypeError) as e:
            raise ValueError(f"{TABLE} {key} = {value!r}: {e}") from None
        if cfg.observation_size != config.observation_size:
            raise ValueError(
                f"{TABLE} {key} = {value!r}: changes the observation size "
                f"({config.observation_size} -> {cfg.observation_size}); every world must share one"
            )

    @property
    def carriers(self) -> list[int] | None:
        """The ``num_carriers`` list (one value per world, round robin), or None."""
        return self.choices.get("num_carriers")

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """One episode's settings (every key but ``num_carriers``), in table order."""
        out: dict[str, Any] = {}
        for key, values in self.choices.items():
            if key != "num_carriers":
                out[key] = values[int(rng.integers(len(values)))]
        for key, (low, high) in self.ranges.items():
            out[key] = float(rng.uniform(low, high))
        return out

    def extremes(self, config: _core.Config) -> list[_core.Config]:
        """Configs at every listed value and range end, one key at a time (for bounds)."""
        out = [config]
        for key, values in self.choices.items():
            out += [self.apply(config, {key: v}) for v in values]
        for key, (low, high) in self.ranges.items():
            out += [config.replace(**{key: low}), config.replace(**{key: high})]
        return out


class SettingsVecEnv:
    """``num_worlds`` worlds, each redrawing its settings from ``distribution`` at every
    episode; the interface of :class:`xsycon_env.vector.VecEnv` (flat agents, buffers
    rewritten in place, worlds resetting themselves), except that worlds may have
    different carrier counts: world ``w``'s agents are ``agents_of(w)``.

    World ``i``'s stream is seeded ``(seed, i)``; each episode draws its settings, then
    its episode seed, from it. The infos of an ended world carry its ``settings``.
    """

    def __init__(
        self,
        config: _core.Config | str | os.PathLike[str] | None,
        distribution: Mapping[str, Any] | SettingsDistribution,
        num_worlds: int = 1,
        seed: int = 0,
        **overrides: Any,
    ) -> None:
        self.config = resolve_config(config, overrides)
        if self.config.env["turns"] != "simultaneous":
            raise ValueError("env.turns: a SettingsVecEnv steps whole ticks (turns = 'simultaneous')")
        if isinstance(num_worlds, bool) or not isinstance(num_worlds, int) or num_worlds < 1:
            raise ValueError(f"num_worlds: expected an integer >= 1, got {num_worlds!r}")
        seed = checked_seed(seed)
        self.distribution = (
            distribution
            if isinstance(distribution, SettingsDistribution)
            else SettingsDistribution(distribution, self.config)
        )
        carriers = self.distribution.carriers or [self.config.num_carriers]
        self.num_worlds = num_worlds
        self.world_carriers = [int(carriers[i % len(carriers)]) for i in range(num_worlds)]
        self.offsets = np.concatenate([[0], np.cumsum(self.world_carriers)]).astype(int)
        self.num_agents = int(self.offsets[-1])
        self.num_carriers = None  # not one number: see world_carriers
        configs = self.distribution.extremes(self.config)
        bounds = [observation_bounds(c) for c in configs]
        low = np.min([b[0] for b in bounds], axis=0)
        high = np.max([b[1] for b in bounds], axis=0)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(_core.NUM_ACTIONS)
        d = self.config.observation_size
        self.observations = np.zeros((self.num_agents, d), dtype=np.float32)
        self.rewards = np.zeros(self.num_agents, dtype=np.float32)
        self.terminated = np.zeros(self.num_agents, dtype=bool)
        self.truncated = np.zeros(self.num_agents, dtype=bool)
        self._seed = seed
        self._worlds: list[VecEnv] = []
        self.settings: list[dict[str, Any]] = []

    def agents_of(self, w: int) -> slice:
        """The agents (rows of the buffers) of world ``w``."""
        return slice(int(self.offsets[w]), int(self.offsets[w + 1]))

    def _new_episode(self, w: int) -> None:
        """Draw world ``w``'s next settings and episode seed, and start it."""
        rng = self._rngs[w]
        settings = self.distribution.draw(rng)
        episode_seed = int(rng.integers(2**62))
        cfg = self.distribution.apply(self.config.replace(num_carriers=self.world_carriers[w]), settings)
        env = VecEnv(cfg, num_worlds=1, seed=episode_seed, threads=1)
        self.observations[self.agents_of(w)] = env.reset()
        if w < len(self._worlds):
            self._worlds[w], self.settings[w] = env, settings
        else:
            self._worlds.append(env)
            self.settings.append(settings)

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start a new episode in every world; ``seed`` restarts the worlds' streams
        (None: the constructor's seed the first time, then each stream continues)."""
        if seed is not None or not self._worlds:
            s = self._seed if seed is None else checked_seed(seed)
            self._rngs = [np.random.default_rng([s, i]) for i in range(self.num_worlds)]
        for w in range(self.num_worlds):
            self._new_episode(w)
        self.terminated[:] = False
        self.truncated[:] = False
        return self.observations

    def _actions(self, actions: Any) -> np.ndarray:
        def whose(k: int) -> str:
            return f"world {int(np.searchsorted(self.offsets, k, side='right') - 1)}"

        return checked_actions(actions, self.num_agents, whose)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One tick in every world (``actions``: one per agent); as VecEnv.step."""
        if not self._worlds:
            raise RuntimeError("step() before reset()")
        actions = self._actions(actions)
        infos = []
        for w, env in enumerate(self._worlds):
            rows = self.agents_of(w)
            obs, rewards, terminated, truncated, ended = env.step(actions[rows])
            self.rewards[rows] = rewards
            self.terminated[rows] = terminated
            self.truncated[rows] = truncated
            if ended:
                infos.append(dict(ended[0], world=w, settings=self.settings[w]))
                self._new_episode(w)
            else:
                self.observations[rows] = obs
        return self.observations, self.rewards, self.terminated, self.truncated, infos

    def world(self, i: int) -> _core.World:
        """A copy of world ``i`` as it is now."""
        return self._worlds[i].world(0)

    def state(self, i: int, out: np.ndarray | None = None) -> np.ndarray:
        """World ``i``'s global view (as :meth:`VecEnv.state`)."""
        return self._worlds[i].state(0, out)

    def render(self, world: int = 0) -> np.ndarray:
        return self._worlds[world].render(0)

    def close(self) -> None:
        pass
