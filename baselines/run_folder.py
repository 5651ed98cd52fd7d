"""A training run's output folder, and a study's: one writer at a time, and a finished
run kept unless asked to train over it.

Two trainings into one folder at once (the same command in two terminals) would
interleave their ``progress.csv`` rows and overwrite each other's checkpoints and
model, so the second is refused while the first holds the folder's lock
(``filelock``: the operating system's lock, gone with its holder however that ends, so
the lock file a killed run leaves blocks nobody; a run that ends removes it). And
training again into a folder that holds a finished run would replace its model without
a word, as an existing sweep CSV is refused without ``--resume`` or ``--force``: it is
refused unless ``force``.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator
from pathlib import Path

from xsycon_env.files import output_folder

LOCK_NAME = "run.lock"


@contextlib.contextmanager
def held(folder: Path, what: str, lock_name: str = LOCK_NAME) -> Iterator[Path]:
    """Make ``folder`` and hold its lock for the block; ``what`` names the writer in the
    message if another holds it (a ValueError, before anything is written)."""
    from filelock import FileLock, Timeout

    output_folder(folder, f"a folder for the {what}'s files (made if missing)")
    lock = FileLock(str(folder / lock_name), timeout=0)
    try:
        lock.acquire()
    except Timeout:
        raise ValueError(
            f"{folder}: another {what} is writing into it now ({lock_name} is locked); "
            "wait for it to end, or choose another output folder"
        ) from None
    try:
        yield folder
    finally:
        # Removed while still held, so it never removes a lock another has just taken
        # (one that opened this file and locks it after finds it removed, and opens anew).
        with contextlib.suppress(OSError):
            (folder / lock_name).unlink()
        lock.release()


#: What a training run writes into its folder (SB3's and RLlib's), besides its configs.
RUN_OUTPUTS = (
    "model.zip",
    "model_interrupted.zip",
    "checkpoints",
    "checkpoint",
    "checkpoint_interrupted",
    "progress.csv",
    "timing.toml",
    "learning_curve.png",
    "overrides.json",
    "events.out.tfevents.*",
)


@contextlib.contextmanager
def training_folder(folder: Path, finished: str, force: bool) -> Iterator[Path]:
    """Hold ``folder`` for a training run: refused while another run writes into it, and
    if it holds ``finished`` (a finished run's model or checkpoint) unless ``force``. With
    ``force`` the finished run's outputs are removed first, so that the folder never
    mixes two runs (an interrupted new run beside the old model, two runs' curves in
    TensorBoard); anything else in the folder is left alone."""
    with held(folder, "training run"):
        if (folder / finished).exists():
            if not force:
                raise ValueError(
                    f"{folder}: holds a finished training run ({finished}); pass --force to train over it, "
                    "or --out another folder"
                )
            for pattern in RUN_OUTPUTS:
                for old in folder.glob(pattern):
                    if old.is_dir():
                        shutil.rmtree(old)
                    else:
                        old.unlink()
        yield folder
