"""Progress bars (tqdm) that end with one line at 100%.

tqdm prints the bar on an update and again when it closes, so a bar whose last update
reaches its total shows 100% twice in a log. :func:`advance` moves a bar to ``done``
and, on reaching the total, leaves the printing to ``close()``.
"""

from __future__ import annotations

from typing import Any


def advance(bar: Any, done: int) -> None:
    """Move ``bar`` to ``done`` (absolute); at the total, only ``close()`` prints."""
    if bar.total is not None and done >= bar.total:
        bar.n = done  # shown once, by close()
    elif done > bar.n:
        bar.update(done - bar.n)
