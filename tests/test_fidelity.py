"""Fidelity against the reference model's own runs (SPEC 12), on a subset sized for CI.

Subset: the 32 settings with C = 25 of the calibration table (every p_new_de, hazard
and kappa of it), 10 of our seeds each against the reference's 10, the 8 SPEC metrics
plus the run length: 288 (setting, metric) pairs.

Tolerances, and why. Under a faithful model each Welch t is roughly t-distributed with
~18 degrees of freedom: P(|t| > 3) is about 0.8%, so about 2.2 of 288 pairs are expected;
we allow 3% of the pairs (8), the issue's own bar for the full table. The mean of 32
independent t values has a standard error of about 1.07 / sqrt(32) = 0.19; we allow
|mean t| <= 0.6 per metric (about 3 standard errors), so chance alone fails it about
once in 400 metrics, while a systematic offset of half a standard deviation per run
(mean t of about 1.1 with 10 + 10 runs) fails it surely. The seeds are fixed, so the
test is deterministic for a given simulator.
"""

from __future__ import annotations

import math

import numpy as np

import xsycon_env as xs


def c25_slice(reference_path, tmp_path):
    """The reference table cut to its C = 25 runs (header lines kept)."""
    lines = reference_path.read_text().splitlines(keepends=True)
    header = next(i for i, line in enumerate(lines) if line.startswith('"[run number]"'))
    keep = [line for line in lines[header + 1 :] if line.split(",")[1] == '"25"']
    out = tmp_path / "c25.csv"
    out.write_text("".join(lines[: header + 1] + keep))
    return out


def test_matches_the_reference_on_the_c25_slice(reference_path, tmp_path):
    subset = c25_slice(reference_path, tmp_path)
    ref = xs.read_reference(subset)
    assert set(ref["num_carriers"].tolist()) == {25} and len(ref["seed"]) == 320
    rows = xs.validate(subset, seeds=10, jobs=2)
    assert len(rows) == 32
    metrics = list(rows[0]["metrics"])
    ts = np.array([[r["metrics"][m][2] for m in metrics] for r in rows])
    over = int((np.abs(ts) > 3).sum())
    assert over <= math.floor(0.03 * ts.size), f"{over} of {ts.size} pairs with |t| > 3"
    mean_t = np.where(np.isfinite(ts), ts, 0).mean(axis=0)
    for m, t in zip(metrics, mean_t):
        assert abs(t) <= 0.6, f"{m}: mean t {t:+.2f} suggests a systematic offset"
