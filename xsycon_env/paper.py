"""The paper's findings checked on a sweep (``xsycon report``): F1-F4, the beaconing
claim (on a sweep with a ``beacon_bonus`` column) and the work-conservation bound."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from xsycon_env.figures import BASELINE, PHASE_THRESHOLD, read_runs, select, values_of
from xsycon_env.stats import mean_ci
from xsycon_env.theory import throughput_bound


def _mean(runs, metric: str, **where) -> float:
    sel = select(runs, **where)
    return float(runs[metric][sel].mean()) if sel.any() else float("nan")


def f1_misses_rise_with_kappa(runs) -> dict[float, float]:
    """Mean miss rate by kappa at the baseline slice."""
    return {k: _mean(runs, "miss_rate", kappa=k, **BASELINE) for k in values_of(runs, "kappa")}


def f2_saturation(runs, kappa: float = 1.2, hazard: float = 0.15) -> dict[float, tuple[float, float]]:
    """By C (over all p_new_de): (mean throughput, mean miss rate)."""
    return {
        c: (
            _mean(runs, "service_throughput", num_carriers=c, kappa=kappa, hazard=hazard),
            _mean(runs, "miss_rate", num_carriers=c, kappa=kappa, hazard=hazard),
        )
        for c in values_of(runs, "num_carriers")
    }


def f3_arrivals_reduce_misses(runs) -> list[dict[str, Any]]:
    """Settings (C, hazard, kappa) where the highest arrival rate misses less than the lowest."""
    ps = values_of(runs, "p_new_de")
    lo, hi = ps[0], ps[-1]
    out = []
    for c in values_of(runs, "num_carriers"):
        for h in values_of(runs, "hazard"):
            for k in values_of(runs, "kappa"):
                a = _mean(runs, "miss_rate", num_carriers=c, hazard=h, kappa=k, p_new_de=lo)
                b = _mean(runs, "miss_rate", num_carriers=c, hazard=h, kappa=k, p_new_de=hi)
                if np.isfinite(a) and np.isfinite(b):
                    out.append({"num_carriers": c, "hazard": h, "kappa": k, "low": a, "high": b})
    return out


def f4_stable_share(runs, kappa: float = 1.2) -> dict[float, float]:
    """Share of (C, p_new_de, seed) runs with miss rate < 0.15, by hazard, at one kappa."""
    out = {}
    for h in values_of(runs, "hazard"):
        sel = select(runs, kappa=kappa, hazard=h)
        out[h] = float((runs["miss_rate"][sel] < PHASE_THRESHOLD).mean()) if sel.any() else float("nan")
    return out


def bound_check(runs) -> dict[str, float]:
    """Throughput against C service_rate / E[B] on every run: worst ratio and violations."""
    ratio = runs["service_throughput"] / throughput_bound(runs["num_carriers"])
    return {"runs": int(len(ratio)), "max_ratio": float(ratio.max()), "violations": int((ratio > 1).sum())}


def beacon_effect(runs, on: float = 4.0, off: float = 0.0) -> dict[str, Any]:
    """Paired effect of beaconing (on minus off, same setting and seed) on time in system,
    TTFR and miss rate: mean and 95% CI overall and by C."""
    keys = ("num_carriers", "p_new_de", "hazard", "kappa", "seed")

    def index(sel):
        return {tuple(float(runs[k][i]) for k in keys): i for i in np.flatnonzero(sel)}

    a, b = index(np.isclose(runs["beacon_bonus"], on)), index(np.isclose(runs["beacon_bonus"], off))
    pairs = [(a[k], b[k]) for k in a if k in b]
    if not pairs:
        raise ValueError("beacon_effect: no (setting, seed) pairs with both beacon_bonus values")
    ia, ib = np.array(pairs).T
    out: dict[str, Any] = {"pairs": len(pairs)}
    for metric in ("mean_latency", "mean_ttfr", "miss_rate"):
        d = runs[metric][ia] - runs[metric][ib]
        out[metric] = mean_ci(d)
        out[f"{metric}_by_C"] = {
            c: mean_ci(d[np.isclose(runs["num_carriers"][ia], c)]) for c in values_of(runs, "num_carriers")
        }
        out[f"{metric}_off_mean"] = float(runs[metric][ib].mean())
    return out


def _cell(v: float, fmt: str = "{:.4f}", missing: str = "no runs") -> str:
    """A number, or ``missing`` where the table has no runs for it."""
    return fmt.format(v) if np.isfinite(v) else missing


def _ref(v: float, fmt: str = "{:.4f}") -> str:
    return _cell(v, fmt, "no reference runs")


def report(runs_csv: str | os.PathLike[str], reference: str | os.PathLike[str] | None = None) -> str:
    """A Markdown report of the findings, ours beside the reference where it has runs."""
    ours = read_runs(runs_csv)
    ref = read_runs(reference) if reference else None
    lines = []
    if "beacon_bonus" not in ours or len(values_of(ours, "beacon_bonus")) < 2:
        lines += [
            "### Beaconing",
            "",
            "Not in this sweep: it needs runs with beaconing on and off. Run "
            "`xsycon sweep configs/beacon_sweep.toml --out beacon.csv` and `xsycon report beacon.csv`.",
            "",
        ]
    if "beacon_bonus" in ours and len(values_of(ours, "beacon_bonus")) > 1:
        e = beacon_effect(ours)
        lines += [
            f"### Beaconing (beacon_bonus 4 minus 0, {e['pairs']} paired runs)",
            "",
            "| metric | off (mean) | effect of beaconing, mean ± 95% CI | by C (10 / 25 / 50 / 100) |",
            "|---|---|---|---|",
        ]
        for m, title in (("mean_latency", "time in system"), ("mean_ttfr", "TTFR"), ("miss_rate", "miss rate")):
            by = " / ".join(f"{v[0]:+.3g} ± {v[1]:.2g}" for v in e[f"{m}_by_C"].values())
            lines.append(f"| {title} | {e[m + '_off_mean']:.4g} | {e[m][0]:+.4g} ± {e[m][1]:.2g} | {by} |")
        ours = {k: v[np.isclose(ours["beacon_bonus"], 4.0)] for k, v in ours.items()}
        lines.append("")
    lines += [
        "### F1: misses rise with kappa (baseline slice: C 25, hazard 0.15, p_new_de 0.03)",
        "",
        "| kappa | ours | reference |",
        "|---|---|---|",
    ]
    f1r = f1_misses_rise_with_kappa(ref) if ref is not None else {}
    for k, v in f1_misses_rise_with_kappa(ours).items():
        r = f1r.get(k, float("nan"))
        lines.append(f"| {k:g} | {_cell(v)} | {_ref(r)} |")
    for kappa in [1.2] + ([1.6] if ref is not None else []):
        lines += [
            "",
            f"### F2: throughput and misses by C (hazard 0.15, kappa {kappa}, mean over p_new_de)",
            "",
            "| C | throughput (ours) | miss rate (ours) | throughput (ref) | miss rate (ref) |",
            "|---|---|---|---|---|",
        ]
        f2r = f2_saturation(ref, kappa) if ref is not None else {}
        for c, (t, m) in f2_saturation(ours, kappa).items():
            tr, mr = f2r.get(c, (float("nan"), float("nan")))
            lines.append(f"| {c:g} | {_cell(t)} | {_cell(m)} | {_ref(tr)} | {_ref(mr)} |")
    f3 = f3_arrivals_reduce_misses(ours)
    fewer = [x for x in f3 if x["high"] < x["low"]]
    lines += [
        "",
        "### F3: higher arrivals can reduce misses",
        "",
        f"Ours: in {len(fewer)} of {len(f3)} (C, hazard, kappa) settings the highest arrival rate misses "
        "less than the lowest.",
    ]
    if ref is not None:
        f3r = f3_arrivals_reduce_misses(ref)
        lines.append(f"Reference: {sum(x['high'] < x['low'] for x in f3r)} of {len(f3r)}.")
    lines += [
        "",
        "### F4: share of runs in the stable phase (miss rate < 0.15), by hazard",
        "",
        "| hazard | ours, kappa 1.2 | ours, kappa 1.6 | reference, kappa 1.6 |",
        "|---|---|---|---|",
    ]
    a, b = f4_stable_share(ours, 1.2), f4_stable_share(ours, 1.6)
    c = f4_stable_share(ref, 1.6) if ref is not None else {}
    for h in a:
        nan = float("nan")
        lines.append(
            f"| {h:g} | {_cell(a[h], '{:.3f}')} | {_cell(b.get(h, nan), '{:.3f}')} | {_ref(c.get(h, nan), '{:.3f}')} |"
        )
    bc = bound_check(ours)
    lines += [
        "",
        "### Work-conservation bound (throughput <= C service_rate / E[B], E[B] = 89.5)",
        "",
        f"{bc['runs']} runs: largest throughput / bound = {bc['max_ratio']:.3f}; {bc['violations']} violations.",
    ]
    return "\n".join(lines) + "\n"
