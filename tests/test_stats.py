"""The statistics helpers against scipy, the reference implementation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from xsycon_env.stats import mean_ci, welch_t


@pytest.mark.parametrize("n", [2, 5, 30])
def test_mean_ci_is_scipys_t_interval(n):
    x = np.random.default_rng(n).normal(3.0, 2.0, n)
    mean, half = mean_ci(x)
    lo, hi = stats.t.interval(0.95, n - 1, loc=x.mean(), scale=stats.sem(x))
    assert mean == pytest.approx(x.mean()) and half == pytest.approx((hi - lo) / 2)
    assert math.isnan(mean_ci([1.0])[1]) and math.isnan(mean_ci([])[0])


def test_welch_t_is_scipys_unequal_variance_t():
    rng = np.random.default_rng(1)
    a, b = rng.normal(0, 1, 12), rng.normal(0.5, 3, 20)
    assert welch_t(a, b) == pytest.approx(stats.ttest_ind(a, b, equal_var=False).statistic)
    assert welch_t([2, 2], [2, 2]) == 0.0 and welch_t([1, 1], [2, 2]) == -math.inf
