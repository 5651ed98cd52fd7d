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


def step_with_bar(sim: Any, ticks: int, desc: str) -> None:
    """Step ``sim`` (a :class:`~xsycon_env.Simulation`) ``ticks`` ticks, or to its end if
    that comes first, with a bar that shows only once the stepping has taken a second
    (a large world's run takes minutes; the paper's, milliseconds, and prints nothing).

    The same ticks as one ``sim.step(ticks)``: only the slices differ, which start at one
    tick and double while a slice takes under 50 ms, so the bar moves every ~0.1 s."""
    import time

    from tqdm.auto import tqdm

    start, slice_ticks = sim.ticks, 1
    with tqdm(total=ticks, unit="tick", desc=desc, delay=1.0, mininterval=0.5) as bar:
        while sim.ticks - start < ticks:
            t0 = time.perf_counter()
            ended = sim.step(min(slice_ticks, ticks - (sim.ticks - start)))
            advance(bar, sim.ticks - start)
            if ended:
                break
            if time.perf_counter() - t0 < 0.05:
                slice_ticks *= 2
