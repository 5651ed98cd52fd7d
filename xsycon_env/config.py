"""Config resolution shared by the env classes."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from xsycon_env import _core


def resolve_config(config: _core.Config | str | os.PathLike[str] | None, overrides: dict[str, Any]) -> _core.Config:
    """A Config from a Config, a TOML path or None (the paper defaults), plus overrides."""
    if isinstance(config, _core.Config):
        return config.replace(**overrides) if overrides else config
    if config is None or isinstance(config, (str, os.PathLike)):
        return _core.Config.load(Path(config) if config is not None else None, overrides or None)
    raise TypeError(f"config: expected a Config, a path to a TOML file or None, got {type(config).__name__}")


#: The scenario tables (docs/scenarios.md), each off unless present in a config.
SCENARIO_TABLES = ("map", "wind", "beacons", "hotspots", "failures", "battery", "sensing")


def scenario_tables(config: _core.Config) -> dict[str, dict[str, Any]]:
    """The scenario tables ``config`` has, by name (empty for the paper's model)."""
    import tomllib

    doc = tomllib.loads(config.to_toml())
    return {k: doc[k] for k in SCENARIO_TABLES if k in doc}
