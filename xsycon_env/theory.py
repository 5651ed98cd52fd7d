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
