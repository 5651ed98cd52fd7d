"""The files a user names. Read: TOML within the core's limit on a text file's length,
and devices refused (``/dev/zero`` would be read forever). Written: output folders
checked before the work, text whose failed write names the file and leaves no half of
it (never removing a device), and no output that is also an input."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterable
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


def output_folder(path: str | os.PathLike[str], expected: str, make: bool = True) -> Path:
    """``path`` as the folder a command writes into, made if missing (unless ``make`` is
    false: the check alone, before a long job). Raises ``ValueError``
    ``"{path}: not a folder; expected {expected}"`` if something else is there: ``mkdir``
    would say only "File exists"."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{folder}: not a folder; expected {expected}")
    if make:
        folder.mkdir(parents=True, exist_ok=True)
    return folder


def write_text(path: str | os.PathLike[str], text: str) -> None:
    """``Path(path).write_text(text)``, with the path in the error when the write itself
    fails (a full disk, ``/dev/full``: Python names the file only when it cannot be
    opened), and no half of the file left behind then (:func:`remove_written`)."""
    f = open(path, "w")  # noqa: SIM115 (closed below); a path that cannot be opened is named
    try:
        with f:
            f.write(text)
    except OSError as e:
        remove_written(path)
        raise type(e)(e.errno, e.strerror, str(path)) from None


def write_csv_rows(path: str | os.PathLike[str], header: list[str], rows: Iterable[list[Any]]) -> None:
    """A CSV of ``header`` and ``rows`` at ``path``, through :func:`write_text` (the path in
    the error, no half file)."""
    import csv
    import io

    text = io.StringIO()
    w = csv.writer(text)
    w.writerow(header)
    w.writerows(rows)
    write_text(path, text.getvalue())


def remove_written(path: str | os.PathLike[str]) -> None:
    """Remove what a failed or interrupted write left at ``path``, if it is a plain file:
    never a device, a pipe or a link (``--events /dev/full`` must not delete the device)."""
    try:
        mode = os.lstat(path).st_mode
    except OSError:
        return
    if stat.S_ISREG(mode):
        Path(path).unlink(missing_ok=True)


def same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Whether ``a`` and ``b`` are the same existing file (by device and inode: a link or
    another spelling of the path is the same file)."""
    try:
        return os.path.isfile(a) and os.path.samefile(a, b)
    except OSError:
        return False


def refuse_overwriting(out: str | os.PathLike[str], what: str, inputs: Iterable[tuple[str, Any]]) -> None:
    """Raise ``ValueError`` if ``out`` (named ``what`` in the message) is one of the files
    ``inputs`` names (pairs of a label and a path): writing it would destroy an input."""
    for label, given in inputs:
        if isinstance(given, (str, os.PathLike)) and same_file(out, given):
            raise ValueError(
                f"{what} {out} is the file given as {label} ({given}), which this command reads; "
                "expected another file (writing it would destroy the input)"
            )
