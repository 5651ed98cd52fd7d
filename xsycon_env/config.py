"""Config resolution shared by the env classes, and ``--set key=value`` overrides."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from xsycon_env import _core


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """`--set key=value` items as nested overrides. Values are read as TOML values
    (`kappa=1.2`, `reward.team=true`); a bare word is a string (`diffusion=vonneumann4`).
    Raises ValueError naming the item when one is malformed or contradicts another."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected key=value, e.g. --set kappa=1.2")
        key, raw = (s.strip() for s in item.split("=", 1))
        if not key or any(not part for part in key.split(".")):
            raise ValueError(f"--set {item!r}: expected a key before '=', e.g. --set kappa=1.2")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        node = out
        *parents, last = key.split(".")
        for i, p in enumerate(parents):
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ValueError(f"--set {item!r}: {'.'.join(parents[: i + 1])} was set to a value, it has no keys")
        if isinstance(node.get(last), dict):
            raise ValueError(f"--set {item!r}: {key} is a table of keys (set {key}.KEY=VALUE)")
        node[last] = value
    return out


def resolve_config(config: _core.Config | str | os.PathLike[str] | None, overrides: dict[str, Any]) -> _core.Config:
    """A Config from a Config, a TOML path or None (the paper defaults), plus overrides."""
    if isinstance(config, _core.Config):
        return config.replace(**overrides) if overrides else config
    if config is None or isinstance(config, (str, os.PathLike)):
        if config is not None:
            refuse_missing_shipped_config(config)
        return _core.Config.load(Path(config) if config is not None else None, overrides or None)
    raise TypeError(f"config: expected a Config, a path to a TOML file or None, got {type(config).__name__}")


def refuse_missing_shipped_config(path: str | os.PathLike[str]) -> None:
    """Raise ``FileNotFoundError`` pointing at :func:`xsycon_env.config_path` if ``path`` is
    missing here and the command line would read a shipped config for it instead
    (``find_config``: ``configs/NAME``); Python names it instead of guessing (the core
    would say only "No such file or directory")."""
    from xsycon_env import find_config

    try:
        found = find_config(path)
    except FileNotFoundError:
        return  # no such file anywhere: the core's own error
    if found != Path(path):
        name = Path(*Path(path).parts[1:]).as_posix()
        raise FileNotFoundError(
            f"{path}: no such file here; expected a path, or the config shipped with xsycon, xs.config_path({name!r})"
        )


#: The scenario tables (docs/scenarios.md), each off unless present in a config.
SCENARIO_TABLES = ("map", "wind", "beacons", "hotspots", "failures", "battery", "sensing")


def scenario_tables(config: _core.Config) -> dict[str, dict[str, Any]]:
    """The scenario tables ``config`` has, by name (empty for the paper's model)."""
    doc = tomllib.loads(config.to_toml())
    return {k: doc[k] for k in SCENARIO_TABLES if k in doc}
