"""xsycon: the X-SYCON swarm-response model as a fast simulator and a PettingZoo env.

Quick start::

    import xsycon_env
    cfg = xsycon_env.load_config(kappa=1.2)          # the paper's defaults, one key changed
    print(xsycon_env.Simulation(cfg, seed=1).run())  # one run of the reference model
    env = xsycon_env.parallel_env(cfg)                # PettingZoo ParallelEnv over the same model
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from xsycon_env._core import (
    METRICS,
    NUM_ACTIONS,
    PAPER_TOML,
    STATE_CHANNELS,
    Config,
    ConfigError,
    SetupError,
    Simulation,
    TableError,
    read_reference,
    sweep_columns,
    validate,
)
from xsycon_env._core import run_sweep as _run_sweep

__all__ = [
    "METRICS",
    "NUM_ACTIONS",
    "PAPER_TOML",
    "STATE_CHANNELS",
    "Config",
    "ConfigError",
    "SetupError",
    "Simulation",
    "TableError",
    "CarrierEnv",
    "VecEnv",
    "config_path",
    "env",
    "find_config",
    "load_config",
    "parallel_env",
    "raw_env",
    "read_reference",
    "run_sweep",
    "single_agent_env",
    "sweep_columns",
    "validate",
]

__version__ = "0.1.0"


def _register_gymnasium_ids() -> None:
    """Register ``xsycon/Carrier-v0`` so that ``gymnasium.make`` finds it after
    ``import xsycon_env`` (the entry point is a string: nothing heavy is imported)."""
    import gymnasium

    if "xsycon/Carrier-v0" not in gymnasium.registry:
        gymnasium.register("xsycon/Carrier-v0", entry_point="xsycon_env.single_agent:CarrierEnv")


_register_gymnasium_ids()


def config_path(name: str | os.PathLike[str]) -> Path:
    """The path of a config shipped with the package: ``config_path("baseline.toml")``,
    ``config_path("ablations/beacon_off.toml")``. The repository's ``configs/`` folder is
    this same folder, so the files work the same from a checkout and from a wheel."""
    from importlib.resources import files

    path = Path(str(files("xsycon_env") / "configs")) / name
    if not path.is_file():
        raise FileNotFoundError(f"{name}: no such config shipped with xsycon (see {path.parent})")
    return path


def find_config(path: str | os.PathLike[str]) -> Path:
    """``path`` if it exists; otherwise, for ``configs/NAME``, the shipped config NAME (so
    that the README's commands work from any folder after a plain ``pip install``)."""
    p = Path(path)
    try:
        if p.exists():
            return p
    except OSError:  # a name the OS cannot even look up (too long, say): no such file
        pass
    parts = p.parts
    if len(parts) > 1 and parts[0] == "configs":
        try:
            return config_path(Path(*parts[1:]))
        except FileNotFoundError:
            pass
    raise FileNotFoundError(f"{_path_for_message(str(path))}: no such file")


def _path_for_message(path: str) -> str:
    """A path as an error shows it: on one line, and, when it is not a file name at all (a
    TOML text passed where a path was expected), its start and its length (as the core's
    I/O errors do)."""
    if "\n" not in path and len(path) <= 200:
        return path
    return f"`{path.splitlines()[0][:40]}...` (a text of {len(path)} characters, expected the path of a file)"


def load_config(path: str | os.PathLike[str] | None = None, **overrides: Any) -> Config:
    """Load a config: the paper defaults, then the keys of ``path`` (a TOML file), then
    ``overrides``. Nested env options are reached with dicts (``reward={"team": True}``).

    Raises :class:`ConfigError` (a ``ValueError``) naming the key, the value and what is
    allowed when a key is unknown, has the wrong type or is out of range.
    """
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"load_config: path: expected the path of a TOML file (str or PathLike), got {path!r}")
    from xsycon_env.config import resolve_config

    return resolve_config(path, overrides)


def run_sweep(
    path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    jobs: int = 2,
    resume: bool = False,
    force: bool = False,
    seeds: int | None = None,
    progress: bool | Any = False,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the sweep described by ``path`` and write one CSV row per run to ``out`` as runs
    finish, and beside it ``out.sweep.toml``, which says which sweep made it.
    ``progress=True`` shows a progress bar; a callable gets ``(done, total)``.
    ``seeds`` replaces the file's seeds by that many; ``overrides`` (config keys, as
    :func:`load_config` takes them, the CLI's ``--set``) apply to every setting, and a key
    the grid sweeps is refused.

    An existing ``out`` with rows is refused unless ``resume=True`` (keep its rows, never
    rewritten, and run the rest; refused if another sweep made it; a last row cut short
    by an interruption is dropped and run again) or ``force=True`` (start over).
    Interrupting keeps every finished row; the result then says ``interrupted``."""
    callback = progress
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        from xsycon_env.progress import advance

        def callback(done: int, total: int) -> None:
            # The bar opens with the first report, so a sweep refused up front shows none.
            nonlocal bar
            if bar is None:
                bar = tqdm(total=total, initial=done, unit="run", desc=f"sweep {Path(path).name}", mininterval=1.0)
            advance(bar, done)  # honours mininterval; 100% is printed once, by close()

    elif progress is False or progress is None:
        callback = None
    elif not callable(progress):
        # Checked before any run: the core would call it at the first finished run.
        raise TypeError(f"progress: expected True, False or a callable taking (done, total), got {progress!r}")
    try:
        return _run_sweep(
            Path(path),
            Path(out),
            jobs=jobs,
            resume=resume,
            force=force,
            seeds=seeds,
            progress=callback,
            overrides=overrides,
        )
    finally:
        if bar is not None:
            bar.close()


def __getattr__(name: str) -> Any:
    # The env classes import pettingzoo/gymnasium; load them on first use only.
    if name in ("parallel_env", "env", "raw_env", "XSyconParallelEnv"):
        from xsycon_env import xsycon_v0 as _env_module

        return getattr(_env_module, name)
    if name == "VecEnv":
        from xsycon_env.vector import VecEnv

        return VecEnv
    if name in ("single_agent_env", "CarrierEnv"):
        from xsycon_env import single_agent

        return single_agent.CarrierEnv
    raise AttributeError(f"module 'xsycon_env' has no attribute {name!r}")
