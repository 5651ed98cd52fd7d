"""The files a user names: TOML read within the core's limit on a text file's length,
and devices refused where a file is read (``/dev/zero`` would be read forever)."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

from xsycon_env import _core


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The TOML file at ``path`` as a dict. Raises ``ValueError`` naming the file if it
    is not TOML (or not text, or too long to be a config, such as ``/dev/zero``) and
    ``OSError`` if it cannot be read."""
    import tomllib

    text = _core.read_toml_text(Path(path))
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None
    except RecursionError:  # tomllib recurses once per level of nesting
        raise ValueError(f"{path}: not valid TOML: arrays or tables nested too deeply") from None


def refuse_special_file(path: str | os.PathLike[str], what: str, expected: str) -> None:
    """Raise ``ValueError`` if ``path`` is a device or a socket (a symlink to one too):
    ``"{what}: a device or other special file, not a file; expected {expected}"``. A file,
    a folder, a pipe or a missing path (named by whatever opens it) passes."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) or stat.S_ISSOCK(mode):
        raise ValueError(f"{what}: a device or other special file, not a file; expected {expected}")
