"""The statistics behind every reported number: IQM, stratified bootstrap intervals, differences, curve bands."""
from __future__ import annotations

import numpy as np
import pytest

from prcg_minimal import plots


def test_iqm_oracle():
    assert plots.iqm([1, 2, 3]) == 2.0                       # n < 4: nothing trimmed, the mean
    assert plots.iqm([0, 1, 2, 3, 100, -50, 7, 8]) == np.mean([1, 2, 3, 7])  # 2 of 8 dropped at each end
    assert plots.iqm([5, 1, 9, 3]) == 4.0                    # sorted 1 3 5 9 -> mean of 3 and 5
    np.testing.assert_allclose(plots.iqm(np.array([[1, 10], [2, 20], [3, 30]]), axis=0), [2, 20])
    with pytest.raises(ValueError, match="at least one value"):
        plots.iqm([])


def test_stratified_bootstrap_ci():
    assert plots.stratified_bootstrap_ci([0.7, 0.7, 0.7]) == pytest.approx((0.7, 0.7))
    lo, hi = plots.stratified_bootstrap_ci([0.0, 0.5, 1.0], rng=np.random.default_rng(1))
    assert 0.0 <= lo < 0.5 < hi <= 1.0
    with pytest.raises(ValueError, match="alpha must be in"):
        plots.stratified_bootstrap_ci([1.0], alpha=1.5)


def test_diff_ci_oracle():
    a, b = np.full((3, 4), 0.9), np.full((5, 4), 0.4)
    d, lo, hi = plots.diff_ci(a, b)
    assert (d, lo, hi) == pytest.approx((0.5, 0.5, 0.5))
    # per-stratum IQM averaged over strata: ((1 + 0) / 2) - ((0.5 + 0.5) / 2) = 0
    assert plots.diff_ci([[1, 0], [1, 0]], [[0.5, 0.5]])[0] == pytest.approx(0.0)
    d, lo, hi = plots.diff_ci([0.0, 1.0, 1.0], [0.0, 0.0, 1.0], rng=np.random.default_rng(2))
    assert d == pytest.approx(1 / 3) and lo < 0 < d < hi        # three seeds each: the interval straddles 0
    assert plots.diff_ci([1.0, 0.9], [0.0, 0.1])[1] > 0          # a clear gap: the interval excludes 0
    with pytest.raises(ValueError, match="equal strata"):
        plots.diff_ci(np.zeros((3, 2)), np.zeros((3, 3)))


def test_iqm_band_shapes_and_constant_curves():
    mid, lo, hi = plots.iqm_band(np.tile([0.0, 0.5, 1.0], (4, 1)))
    for x in (mid, lo, hi):
        np.testing.assert_allclose(x, [0, 0.5, 1])
    with pytest.raises(ValueError, match=r"curves must be \(runs, T\)"):
        plots.iqm_band([1.0, 2.0])
