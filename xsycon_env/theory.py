"""Checks of the theory in SPEC 13: the hydraulic length of the demand field and the
work-conservation bound on throughput."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: Mean squared displacement per tick per unit share d: moore8 1.5 d, vonneumann4 1.0 d;
#: D = msd / 4 in two dimensions.
DIFFUSIVITY_PER_SHARE = {"moore8": 0.375, "vonneumann4": 0.25}


def hydraulic_length(diff: float, decay: float, diffusion: str = "moore8") -> float:
    """l = sqrt(D / lambda), D = 0.375 d (moore8) or 0.25 d (vonneumann4), lambda = -ln(1 - decay)."""
    return math.sqrt(DIFFUSIVITY_PER_SHARE[diffusion] * diff / -math.log1p(-decay))


def steady_profile(
    diffusion: str = "moore8",
    diff_de: float = 0.2,
    decay_de: float = 0.02,
    leak_de: float = 0.0,
    size: int = 61,
    ticks: int = 3000,
    seed: int = 1,
) -> tuple[np.ndarray, np.ndarray, Any]:
    """phi_de along the x axis from a single fixed source on an empty world, after ``ticks``.

    The source is one demand that never completes or expires (so its strength settles at
    s0 + alpha u_max + beacon_bonus), no hazards, no arrivals, no cap. Returns (r, phi(r))
    for r = 0 .. size // 2, and the config used.
    """
    from xsycon_env import Simulation, load_config

    cfg = load_config(
        world_width=size,
        world_height=size,
        diffusion=diffusion,
        diff_de=diff_de,
        decay_de=decay_de,
        leak_de=leak_de,
        de_cap=0.0,
        hazard=0.0,
        p_hazard_change=0.0,
        p_new_de=0.0,
        initial_des=1,
        num_carriers=1,
        required_time_base=2**31,
        required_time_spread=1,
        miss_cutoff=2**31,
        max_ticks=ticks + 1,
        de_quota=0,
    )
    sim = Simulation(cfg, seed=seed)
    sim.step(ticks)
    d = sim.demands
    phi = np.asarray(sim.phi_de)
    row = (int(d["pycor"][0]) + size // 2) % size
    col = (int(d["pxcor"][0]) + size // 2) % size
    r = np.arange(size // 2 + 1)
    return r, phi[row, (col + r) % size], cfg


def fit_decay_length(r: np.ndarray, phi: np.ndarray, r_min: float = 2, r_max: float | None = None) -> float:
    """Decay length l of the best fit phi ~ A K0(r / l) (the 2-D point-source solution of
    dphi/dt = D lap phi - lambda phi) on log phi over r_min <= r <= r_max."""
    from scipy.optimize import minimize_scalar
    from scipy.special import k0

    sel = (r >= r_min) & (phi > 0)
    if r_max is not None:
        sel &= r <= r_max
    x, y = r[sel].astype(float), np.log(phi[sel])

    def loss(log_l: float) -> float:
        model = np.log(k0(x / math.exp(log_l)))
        return float(((y - model - (y - model).mean()) ** 2).sum())

    res = minimize_scalar(loss, bounds=(math.log(0.2), math.log(200.0)), method="bounded")
    return math.exp(res.x)


def throughput_bound(num_carriers: float, service_rate: float = 1.0, mean_required_time: float = 89.5) -> float:
    """Work conservation: sustained throughput <= C service_rate / E[B] (SPEC 13)."""
    return num_carriers * service_rate / mean_required_time


def profile_report(out_dir: str, size: int = 61, ticks: int = 3000) -> tuple[str, str]:
    """The steady profile of one source for both diffusion variants at SPEC's rates,
    against the theory (K0 with l = sqrt(D / lambda)), and with the absolute leak; writes
    ``hydraulic_length.png`` into ``out_dir`` and returns (its path, a Markdown table)."""

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.special import k0

    from xsycon_env.figures import save_figure
    from xsycon_env.files import output_folder

    expected = "a folder for the figure and its data (made if missing)"
    output_folder(out_dir, expected, make=False)  # before the runs, not after

    rows = ["| diffusion | d | decay | l theory | l fitted | relative error |", "|---|---|---|---|---|---|"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    data: list[list[object]] = []
    for ax, diffusion in zip(axes, ("moore8", "vonneumann4")):
        r, phi, _ = steady_profile(diffusion, 0.2, 0.02, 0.0, size, ticks)
        _, leaky, _ = steady_profile(diffusion, 0.2, 0.02, 0.01, size, ticks)
        lt = hydraulic_length(0.2, 0.02, diffusion)
        lf = fit_decay_length(r, phi, 2, 20)
        rows.append(f"| {diffusion} | 0.2 | 0.02 | {lt:.3f} | {lf:.3f} | {lf / lt - 1:+.1%} |")
        rr = np.linspace(0.6, r.max(), 200)
        scale = phi[3] / k0(3 / lt)  # the theory curve is pinned to the profile at r = 3
        ax.semilogy(r, phi, "o", label="steady phi_de, no leak (simulated)")
        ax.semilogy(r[leaky > 0], leaky[leaky > 0], "s", mfc="none", label="with leak_de = 0.01 (simulated)")
        ax.semilogy(rr, scale * k0(rr / lt), "-", label=f"theory: A K0(r / l), l = {lt:.2f}")
        data += [
            [diffusion, float(ri), float(p), float(q), float(scale * k0(ri / lt)) if ri > 0 else ""]
            for ri, p, q in zip(r, phi, leaky)
        ]
        cut = int(np.argmax(leaky == 0))
        ax.axvline(cut, color="grey", ls=":", label=f"leak cut-off: phi_de = 0 from r = {cut}")
        ax.set(
            xlabel="distance from the source r (patches)",
            ylabel="phi_de (log scale)",
            title=f"{diffusion}: d = 0.2, decay = 0.02",
            ylim=(1e-8, phi.max() * 2),
        )
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    for diffusion in ("moore8", "vonneumann4"):
        r, phi, _ = steady_profile(diffusion, 0.8, 0.002, 0.0, 121, 4000)
        lt, lf = hydraulic_length(0.8, 0.002, diffusion), fit_decay_length(r, phi, 2, 50)
        rows.append(f"| {diffusion} | 0.8 | 0.002 | {lt:.3f} | {lf:.3f} | {lf / lt - 1:+.1%} |")
    fig.suptitle(
        "Steady demand field around one fixed source: simulation vs continuum theory\n"
        "(made by: xsycon theory --out DIR)"
    )
    fig.tight_layout()
    out = output_folder(out_dir, expected)
    path = out / "hydraulic_length.png"
    save_figure(fig, path, dpi=120)
    import csv

    with open(path.with_suffix(".csv"), "w", newline="") as f:  # the numbers behind the figure
        w = csv.writer(f)
        w.writerow(["diffusion", "r", "phi_de_no_leak", "phi_de_leak_0.01", "theory_k0"])
        w.writerows(data)
    return str(path), "\n".join(rows) + "\n"
