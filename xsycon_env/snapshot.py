"""The world at a tick as a picture (``xsycon snapshot``): the demand field, the blocked
cells, the carriers and demands, and what the scenario rules add."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from xsycon_env.config import scenario_tables
from xsycon_env.figures import _made_by, _plt, check_figure_path, save_figure


def snapshot(
    config: Any,
    tick: int,
    out: str | os.PathLike[str],
    seed: int = 1,
    title: str | None = None,
    made_by: str = "",
) -> Path:
    """The world at ``tick``: phi_de heat, blocked cells, carriers, demands by state, and
    what the scenario rules add (docs/scenarios.md): walls, wind arrows, placed beacons,
    failed carriers, charging stations, carriers' charge, the arrival intensity; with
    ``made_by``, the command that made it at its foot."""
    from xsycon_env import Simulation
    from xsycon_env.progress import step_with_bar

    check_figure_path(out)
    sim = Simulation(config, seed=seed)
    if tick > sim.config.max_ticks:
        # Drawn at the run's last tick instead, the picture would not be the one asked for.
        raise ValueError(
            f"tick {tick}: the run ends at max_ticks = {sim.config.max_ticks}; expected a tick from 0 to "
            f"{sim.config.max_ticks}, or a larger max_ticks"
        )
    plt = _plt()
    step_with_bar(sim, tick, desc="snapshot")
    phi, blocked, scen = sim.phi_de, sim.blocked, sim.scenario
    h, w = phi.shape
    ext = (-(w // 2) - 0.5, w - w // 2 - 0.5, -(h // 2) - 0.5, h - h // 2 - 0.5)
    # Markers shrink with the world so that a 129 x 129 map stays readable. Past about
    # 200 x 200 a patch is under two pixels: carriers are then drawn a pixel each, with no
    # edge (their edges would paint over the field and the blocked cells), and demands
    # keep a size that can still be seen.
    scale = min(1.0, 33.0 / max(w, h))
    fine = w * h > 200 * 200
    fig, ax = plt.subplots(figsize=(7.4, 5.8))
    im = ax.imshow(np.log1p(phi), origin="lower", extent=ext, cmap="inferno")
    fig.colorbar(im, ax=ax, label="log(1 + phi_de)")
    ax.imshow(np.where(blocked, 1.0, np.nan), origin="lower", extent=ext, cmap="Greys", vmin=0, vmax=1.4, alpha=0.9)
    ax.plot([], [], "s", color="#bbbbbb", label="blocked cell (hazard)")
    if scen["walls"] is not None:
        from matplotlib.colors import ListedColormap

        walls = np.where(scen["walls"], 1.0, np.nan)
        ax.imshow(walls, origin="lower", extent=ext, cmap=ListedColormap(["#3b4f7a"]), vmin=0, vmax=1)
        ax.plot([], [], "s", color="#3b4f7a", label="wall")
    if scen["intensity"] is not None:
        yy, xx = np.mgrid[-(h // 2) : h - h // 2, -(w // 2) : w - w // 2]
        cs = ax.contour(xx, yy, scen["intensity"], levels=4, colors="white", linewidths=0.7, alpha=0.8)
        cs.clabel(fontsize=6, fmt="%.2f")
        ax.plot([], [], "-", color="white", label="arrival intensity")
    d = sim.demands
    first = d["t_first"] >= 0
    size = max(70 * scale, 20.0) if fine else 70 * scale
    for sel, colour, label in ((~first, "red", "demand, no contact yet"), (first, "gold", "demand, beacon on")):
        ax.scatter(
            d["pxcor"][sel],
            d["pycor"][sel],
            marker="s",
            s=size,
            facecolors="none",
            edgecolors=colour,
            linewidths=1.0 if fine else 2 * scale + 0.3,
            label=label,
        )
    c = sim.carriers
    failed = np.asarray(scen["failed"], dtype=bool)
    charge = np.asarray(scen["charge"])
    tables = scenario_tables(sim.config)
    battery = "battery" in tables
    if battery:
        pts = ax.scatter(
            c[~failed, 0],
            c[~failed, 1],
            s=16 * scale + 2,
            c=charge[~failed],
            cmap="winter",
            vmin=0,
            vmax=1,
            edgecolors="k",
            linewidths=0.3,
            label="carrier (colour: charge)",
        )
        fig.colorbar(pts, ax=ax, label="charge (share of capacity)", location="left", fraction=0.04, pad=0.2)
    elif fine:
        ax.plot(c[~failed, 0], c[~failed, 1], ",", color="cyan")
        label = f"carrier ({(~failed).sum()}, a pixel each)"
        ax.scatter([], [], s=18, c="cyan", edgecolors="k", linewidths=0.3, label=label)
    else:
        ax.scatter(
            c[~failed, 0], c[~failed, 1], s=16 * scale + 2, c="cyan", edgecolors="k", linewidths=0.3, label="carrier"
        )
    if failed.any() or "failures" in tables:
        ax.scatter(
            c[failed, 0],
            c[failed, 1],
            s=30 * scale + 4,
            marker="x",
            c="red",
            linewidths=1.5,
            label=f"failed carrier ({failed.sum()})",
        )
    if scen["stations"]:
        sx, sy = zip(*scen["stations"])
        ax.scatter(sx, sy, marker="^", s=90 * scale + 10, c="lime", edgecolors="k", label="charging station")
    if scen["beacons"]:
        bx, by, _, active = zip(*scen["beacons"])
        act = np.asarray(active, dtype=bool)
        bx, by = np.asarray(bx), np.asarray(by)
        ax.scatter(
            bx[act], by[act], marker="*", s=160 * scale + 20, c="magenta", edgecolors="w", label="placed beacon (on)"
        )
        if (~act).any():
            ax.scatter(
                bx[~act],
                by[~act],
                marker="*",
                s=160 * scale + 20,
                facecolors="none",
                edgecolors="magenta",
                label="placed beacon (off)",
            )
    if scen["wind"] is not None:
        ux, uy = scen["wind"]
        step = max(3, w // 8)
        gy, gx = np.mgrid[-(h // 2) + step // 2 : h - h // 2 : step, -(w // 2) + step // 2 : w - w // 2 : step]
        speed = float(np.hypot(ux, uy))
        ax.quiver(
            gx,
            gy,
            np.full(gx.shape, ux),
            np.full(gx.shape, uy),
            color="deepskyblue",
            alpha=0.8,
            scale=speed * 2.2 * w / step if speed > 0 else 1,
            width=0.004,
        )
        ax.plot([], [], marker=r"$\rightarrow$", ls="", color="deepskyblue", label=f"wind {speed:.2f} cells/tick")
    heading = title or "World"
    ax.set(xlabel="pxcor (patches)", ylabel="pycor (patches)", title=f"{heading} at tick {sim.ticks} (seed {seed})")
    # The legend just under the x label, wherever the colour bars put the axes (at a
    # fixed -0.1 of the axes it covered the label when the charge bar made them smaller).
    renderer = fig.canvas.get_renderer()
    label_bottom = ax.xaxis.get_tightbbox(renderer).transformed(ax.transAxes.inverted()).y0
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, label_bottom - 0.01), ncol=3, fontsize=7, framealpha=0.8)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, out, dpi=120, bbox_inches="tight", **_made_by(fig, made_by))
    return out
