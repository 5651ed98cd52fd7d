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
