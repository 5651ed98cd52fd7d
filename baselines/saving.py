"""Saving models so that Ctrl-C never leaves a broken file.

A Ctrl-C that lands inside ``torch.save`` aborts the zip being written: the file is left
half-written and torch's writer, closed mid-record, replaces the KeyboardInterrupt with a
RuntimeError (``unexpected pos``). So a model is written to a partial file beside its
place with Ctrl-C held back, then renamed over it; the held-back Ctrl-C is raised once
the file is whole.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) back until the block ends, then raise KeyboardInterrupt.

    Only the main thread can handle signals; elsewhere the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        # None: a handler not set from Python (an embedding host's), which Python cannot
        # put back; the default action is the nearest.
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
    if caught:
        raise KeyboardInterrupt


@contextlib.contextmanager
def written_whole(path: Path) -> Iterator[Path]:
    """The partial file beside ``path`` for the block to write; renamed into place when
    the block ends, with Ctrl-C held back meanwhile, and removed if the block fails, so
    ``path`` is the old file or the whole new one, never half of one."""
    partial = path.with_name(f".{path.name}.partial")
    with interrupts_deferred():
        try:
            yield partial
            os.replace(partial, path)
        finally:
            partial.unlink(missing_ok=True)


def save_model(model: Any, path: str | Path) -> Path:
    """``model.save`` (SB3) to ``path``, whole or not at all (:func:`written_whole`),
    flushed to disk before it is renamed into place."""
    path = Path(path)
    with written_whole(path) as partial, open(partial, "wb") as f:
        model.save(f)
        f.flush()
        os.fsync(f.fileno())
    return path


def write_csv(path: str | Path, fieldnames: list[str], rows: list[dict[str, Any]]) -> Path:
    """A CSV of ``rows`` at ``path``, whole or not at all (:func:`written_whole`): an
    evaluation's table is minutes of work, and a Ctrl-C while it is written must not
    leave half of it."""
    import csv

    path = Path(path)
    with written_whole(path) as partial, open(partial, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fieldnames)
        w.writeheader()
        w.writerows(rows)
    return path


def checkpoint_callback(save_freq: int, save_path: Path, name_prefix: str = "model") -> Any:
    """SB3's CheckpointCallback (``NAME_<steps>_steps.zip`` every ``save_freq`` calls),
    each checkpoint saved by :func:`save_model`. Built by a function so that importing
    this module does not import SB3."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    class Checkpoint(CheckpointCallback):
        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq == 0:
                save_model(self.model, self._checkpoint_path(extension="zip"))
            return True

    return Checkpoint(save_freq=save_freq, save_path=str(save_path), name_prefix=name_prefix)
