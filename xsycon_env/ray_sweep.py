"""Sweeps on a Ray cluster: batches of runs are Ray tasks; the driver writes their rows.

The Rust core stays Ray-free. The driver (this module) asks the core's
:class:`~xsycon_env._core.SweepRun` for the runs still to do, ships each batch's
configs (as TOML) and seeds to the cluster, and records each run's metrics as it comes
back; the core applies every rule of a threaded sweep (fingerprint, refusal of an
existing file, resume, torn rows, append-only rows, the final sort), so the finished
file is byte-identical to ``xsycon sweep FILE --jobs N`` of the same sweep.

    xsycon sweep configs/paper_sweep.toml --out runs.csv --ray local     # a local instance
    xsycon sweep configs/paper_sweep.toml --out runs.csv --ray auto      # a cluster this machine joined
    xsycon sweep configs/paper_sweep.toml --out runs.csv --ray 10.0.0.5:6379

A task whose worker dies is retried by Ray (``max_retries``); a run that still fails is
recorded as a failure (its row missing, the rest kept). Ctrl-C stops submitting, drops
the batches in flight and keeps every row already written; ``--resume`` finishes the
file, on Ray or on threads.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

#: Retries of a task whose worker died (a killed process, a lost node).
MAX_RETRIES = 3


def _run_batch(tasks: list[tuple[int, str, int]]) -> list[tuple[int, dict[str, Any] | str]]:
    """Run each (index, config TOML, seed); a failed run gives its error message."""
    from xsycon_env import _core

    out: list[tuple[int, dict[str, Any] | str]] = []
    for i, text, seed in tasks:
        try:
            out.append((i, _core.Simulation(_core.Config.from_toml(text), seed).run()))
        except Exception as e:  # noqa: BLE001 (a run's own error, reported as its failure)
            out.append((i, f"{type(e).__name__}: {e}"))
    return out


def connect(address: str, num_cpus: int | None = None) -> bool:
    """Connect to Ray: ``local`` starts an instance in this process (``num_cpus`` CPUs,
    on 127.0.0.1), ``auto`` joins the cluster this machine is part of, anything else is
    a cluster address. Returns whether this call started Ray (and so should stop it)."""
    # No usage reports leave this machine unless the user asked for them.
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    if ray.is_initialized():
        return False
    quiet = {"log_to_driver": False, "configure_logging": False, "include_dashboard": False}
    if address == "local":
        ray.init(num_cpus=num_cpus, _node_ip_address="127.0.0.1", **quiet)
        return True
    if address != "auto":
        host, _, port = address.rpartition(":")
        if not host or not port.isdigit():
            raise ValueError(f"--ray {address}: expected local, auto or HOST:PORT of a Ray head node")
        # Ray retries a dead address for minutes: ask the port first, briefly.
        import socket

        try:
            socket.create_connection((host, int(port)), timeout=3).close()
        except OSError as e:
            raise ConnectionError(f"--ray {address}: no Ray head node answers there ({e.strerror or e})") from None
        if host in ("127.0.0.1", "localhost"):
            quiet["_node_ip_address"] = "127.0.0.1"  # a cluster on this machine: stay on loopback
    try:
        ray.init(address=address, **quiet)
    except ConnectionError as e:
        raise ConnectionError(f"--ray {address}: {str(e).splitlines()[0]}") from None
    return True


def run_sweep_on_ray(
    path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    address: str = "local",
    *,
    resume: bool = False,
    force: bool = False,
    seeds: int | None = None,
    num_cpus: int | None = None,
    batch: int | None = None,
    progress: bool = True,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the sweep ``path`` on Ray (see the module doc), ``seeds`` and ``overrides`` as
    :func:`xsycon_env.run_sweep` takes them; returns the report dict of
    :func:`xsycon_env.run_sweep` (``interrupted`` after Ctrl-C)."""
    try:
        import ray
    except ImportError as e:
        raise ImportError("sweeps on Ray need Ray, an optional extra: pip install 'xsycon[ray]'") from e
    from xsycon_env import _core

    _core.sweep_columns(Path(path), overrides)  # a bad sweep file or override fails before Ray starts
    started = connect(address, num_cpus)
    interrupted = False
    bar = None
    run = None
    pending: dict[Any, list[int]] = {}
    try:
        # Opened once Ray is up, so a failed connection leaves no file behind.
        run = _core.SweepRun(Path(path), Path(out), resume, force, seeds, overrides)
        todo = run.todo()
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        # Batches large enough to amortise a task's overhead, small enough that every CPU
        # has several and that Ctrl-C or a lost worker costs little.
        size = batch or max(1, min(32, len(todo) // (8 * cpus)))
        batches = [todo[k : k + size] for k in range(0, len(todo), size)]
        remote = ray.remote(max_retries=MAX_RETRIES)(_run_batch)
        if progress:
            from tqdm.auto import tqdm

            from xsycon_env.progress import advance

            bar = tqdm(
                total=run.total, initial=run.done, unit="run", desc=f"sweep {Path(path).name} on Ray ({cpus} CPUs)"
            )
        next_batch, t0 = 0, time.monotonic()
        while next_batch < len(batches) or pending:
            while next_batch < len(batches) and len(pending) < 2 * cpus:
                b = batches[next_batch]
                pending[remote.remote([(i, *run.task(i)) for i in b])] = b
                next_batch += 1
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
            for ref in ready:
                b = pending.pop(ref)
                try:
                    results = ray.get(ref)
                except ray.exceptions.RayError as e:  # retries exhausted: these runs failed
                    for i in b:
                        run.fail(i, f"Ray task failed: {type(e).__name__}")
                    continue
                for i, r in results:
                    run.record(i, r) if isinstance(r, dict) else run.fail(i, r)
            if bar is not None:
                advance(bar, run.done)
                bar.set_postfix_str(f"{(run.done - bar.initial) / max(time.monotonic() - t0, 1e-9):.0f} runs/s", False)
    except KeyboardInterrupt:
        if run is None:
            if started:
                ray.shutdown()
            raise
        # The batches in flight are dropped, not cancelled: Ray 2.61 can abort the driver
        # when a cancelled task completes at the same moment. A local instance stops with
        # us; on a cluster those few batches finish and their results are discarded.
        interrupted = True
    except BaseException:
        if started:
            ray.shutdown()
        raise
    if bar is not None:
        bar.close()
    report = run.finish(interrupted)
    if started:
        ray.shutdown()
    return report
