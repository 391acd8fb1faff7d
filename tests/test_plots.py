"""The statistics helpers for curves: IQM, and the learning-curve bands (run-level intervals: test_stats.py)."""
from __future__ import annotations

import numpy as np
import pytest

from prcg_minimal.experiments import plots, stats


def test_iqm_oracle():
    assert stats.iqm([1, 2, 3]) == 2.0                       # n < 4: nothing trimmed, the mean
    assert stats.iqm([0, 1, 2, 3, 100, -50, 7, 8]) == np.mean([1, 2, 3, 7])  # 2 of 8 dropped at each end
    assert stats.iqm([5, 1, 9, 3]) == 4.0                    # sorted 1 3 5 9 -> mean of 3 and 5
    np.testing.assert_allclose(stats.iqm(np.array([[1, 10], [2, 20], [3, 30]]), axis=0), [2, 20])
    with pytest.raises(ValueError, match="at least one value"):
        stats.iqm([])


def test_per_column_helpers_are_gone():
    # the experiments of a run are not independent samples: no per-column (stratified) interval is offered
    assert not hasattr(plots, "stratified_bootstrap_ci")


def test_iqm_band_shapes_and_constant_curves():
    mid, lo, hi = stats.iqm_band(np.tile([0.0, 0.5, 1.0], (4, 1)))
    for x in (mid, lo, hi):
        np.testing.assert_allclose(x, [0, 0.5, 1])
    with pytest.raises(ValueError, match=r"curves must be \(runs, T\)"):
        stats.iqm_band([1.0, 2.0])


def test_iqm_band_resamples_whole_runs():
    # two runs that are each constant over time: every resample picks whole runs, so at every time point the
    # resampled IQM is one of 0, 0.5, 1 and the band is the same at all points (widened, then kept within the runs)
    curves = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    mid, lo, hi = stats.iqm_band(curves, rng=np.random.default_rng(3))
    np.testing.assert_allclose(mid, 0.5)
    assert lo.tolist() == [lo[0]] * 3 and hi.tolist() == [hi[0]] * 3 and lo[0] == 0.0 and hi[0] == 1.0


def test_pool_growth_gif_draws_one_frame_per_mark_and_refuses_mismatched_input(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(0)
    gif = plots.pool_growth_gif(rng.uniform(size=(50, 3)), rng.integers(0, 40, 50), tmp_path / "g.gif", frames=8)
    with Image.open(gif) as im:
        assert im.n_frames == 9  # iterations 0, 5, ..., 40
    with pytest.raises(ValueError, match="positions and found must be non-empty and of one length; got 50, 3"):
        plots.pool_growth_gif(rng.uniform(size=(50, 2)), [1, 2, 3], tmp_path / "h.gif")


def test_a_band_needs_five_runs_below_that_the_runs_are_drawn():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (few, many) = plt.subplots(1, 2)
    rng = np.random.default_rng(0)
    plots.plot_band(few, np.arange(4), rng.uniform(size=(3, 4)), "three")
    plots.plot_band(many, np.arange(4), rng.uniform(size=(5, 4)), "five")
    assert len(few.lines) == 1 + 3 and not few.collections  # the IQM and each run, no band
    assert len(many.lines) == 1 and len(many.collections) == 1  # the IQM and its band
    assert few.lines[0].get_label() == "three (n=3, runs shown)" and many.lines[0].get_label() == "five (n=5)"
    plt.close(fig)
