"""Run-level intervals (stats.bootstrap_ci, stats.diff_ci): oracles, bad input, and coverage on correlated data.

Coverage setting: per run a latent skill u ~ N(mu, 0.1^2); the run's six experiment columns are
clip(u + N(0, 0.02^2), 0, 1). With mu = 0.6 and 0.5 clipping is 20 sd away, so a run's mean over its columns is
symmetric around mu, and the population IQM equals the population mean: the true difference is 0.1 (of both).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from prcg_minimal.experiments import stats


def test_bootstrap_ci_oracle():
    assert stats.bootstrap_ci([0.7, 0.7, 0.7]) == pytest.approx((0.7, 0.7, 0.7))  # constant: zero width
    assert stats.bootstrap_ci([0.3]) == pytest.approx((0.3, 0.3, 0.3))            # one run: nothing to resample
    mid, lo, hi = stats.bootstrap_ci([0.0, 1.0, 2.0, 3.0, 100.0], rng=np.random.default_rng(1))
    assert mid == pytest.approx(2.0)                                              # IQM: drops 0 and 100
    assert 0.0 <= lo < 2.0 < hi <= 100.0
    # seeded: the same generator state gives the same interval
    assert stats.bootstrap_ci([0.1, 0.5, 0.9], rng=np.random.default_rng(5)) == \
        stats.bootstrap_ci([0.1, 0.5, 0.9], rng=np.random.default_rng(5))


def test_bootstrap_ci_bad_input():
    with pytest.raises(ValueError, match=r"^per_run must be \(runs,\) with at least one run \(one score per run: "
                                         r"aggregate each run over its experiments first\); got shape \(0,\)$"):
        stats.bootstrap_ci([])
    with pytest.raises(ValueError, match=r"^per_run must be \(runs,\) with at least one run .*got shape \(3, 6\)$"):
        stats.bootstrap_ci(np.zeros((3, 6)))
    with pytest.raises(ValueError, match=r"^per_run must be finite; got \[0.5, nan\]$"):
        stats.bootstrap_ci([0.5, float("nan")])
    with pytest.raises(ValueError, match=r"^alpha must be in \(0, 1\); got 1.5$"):
        stats.bootstrap_ci([1.0], alpha=1.5)
    with pytest.raises(ValueError, match=r"^n_boot must be an integer >= 1; got 0$"):
        stats.bootstrap_ci([1.0], n_boot=0)


def test_diff_ci_oracle():
    assert stats.diff_ci([0.9] * 3, [0.4] * 5) == pytest.approx((0.5, 0.5, 0.5))
    d, lo, hi = stats.diff_ci([0.0, 1.0, 1.0], [0.0, 0.0, 1.0], rng=np.random.default_rng(2))
    assert d == pytest.approx(1 / 3) and lo < 0 < d < hi        # three seeds each: the interval straddles 0
    d, lo, hi = stats.diff_ci([1.0, 0.9], [0.0, 0.1])
    assert d == pytest.approx(0.9) and lo == pytest.approx(0.8) and hi == pytest.approx(1.0)  # the extremes
    d = stats.diff_ci([0, 1, 2, 3, 100], [1, 1, 1])[0]
    assert d == pytest.approx(2.0 - 1.0)                        # IQM(a) - IQM(b)


def test_diff_ci_bad_input():
    with pytest.raises(ValueError, match=r"^a must be \(runs,\) with at least one run .*got shape \(3, 2\)$"):
        stats.diff_ci(np.zeros((3, 2)), np.zeros(3))
    with pytest.raises(ValueError, match=r"^b must be \(runs,\) with at least one run .*got shape \(0,\)$"):
        stats.diff_ci([0.5], [])
    with pytest.raises(ValueError, match=r"^alpha must be in \(0, 1\); got 0.0$"):
        stats.diff_ci([0.5], [0.5], alpha=0.0)


def _per_column_diff(xa, xb, n_boot, rng):
    """The scheme this project no longer uses: every experiment column's runs resampled on their own, the
    statistic the per-column IQM averaged over columns. xa: (runs_a, cols), xb: (runs_b, cols) -> (lo, hi)."""
    def boots(x):
        idx = rng.integers(0, len(x), size=(n_boot,) + x.shape)          # (n_boot, runs, cols)
        return stats.iqm(np.take_along_axis(x[None], idx, axis=1), axis=1).mean(1)
    lo, hi = np.percentile(boots(xa) - boots(xb), [2.5, 97.5])
    return lo, hi


def _runs(rng, mu, runs, sd=0.1, noise=0.02):
    """(runs, 6) correlated columns: one latent skill per run, small per-experiment noise."""
    u = rng.normal(mu, sd, runs)
    return np.clip(u[:, None] + rng.normal(0, noise, (runs, 6)), 0, 1)


def test_run_level_interval_covers_the_true_difference_and_per_column_does_not():
    rng, reps, runs, n_boot, true = np.random.default_rng(0), 200, 5, 1000, 0.1
    hit_run = hit_col = 0
    for _ in range(reps):
        xa, xb = _runs(rng, 0.6, runs), _runs(rng, 0.5, runs)
        _, lo, hi = stats.diff_ci(xa.mean(1), xb.mean(1), n_boot=n_boot, rng=rng)
        hit_run += lo <= true <= hi
        lo, hi = _per_column_diff(xa, xb, n_boot, rng)
        hit_col += lo <= true <= hi
    print(f"coverage of the true difference over {reps} repetitions, {runs} runs per method: "
          f"run-level {hit_run / reps:.3f}, per-column {hit_col / reps:.3f}")
    assert hit_run / reps >= 0.90
    assert hit_col / reps < 0.80


def test_identical_columns_shrink_the_per_column_interval():
    # six copies of one column: the run-level interval is that of one column; the per-column one shrinks by
    # about 1/sqrt(6) = 0.41 although no information was added
    rng = np.random.default_rng(4)
    a, b = rng.normal(0.6, 0.1, 5), rng.normal(0.5, 0.1, 5)
    _, lo, hi = stats.diff_ci(a, b, n_boot=4000, rng=np.random.default_rng(0))
    clo, chi = _per_column_diff(np.tile(a[:, None], 6), np.tile(b[:, None], 6), 4000, np.random.default_rng(0))
    ratio = (chi - clo) / (hi - lo)
    print(f"per-column / run-level width with six identical columns: {ratio:.3f}")
    assert 0.3 < ratio < 0.55


# ---------------------------------------------------------------------------------------------------
# The interval method at the run counts the docs use, and the rule that words its verdicts
# ---------------------------------------------------------------------------------------------------
_SCORES = {"low, skewed": lambda r, n: r.beta(2.5, 5.8, n),      # per-run scores like key's (mean 0.3, sd 0.15)
           "high, skewed": lambda r, n: r.beta(8, 2, n),         # like grasp's (mean 0.8)
           "middle": lambda r, n: np.clip(r.normal(0.5, 0.2, n), 0, 1)}


def _coverage(na: int, nb: int, a: str, b: str, reps: int = 300, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    big = np.random.default_rng(1)
    true = stats.iqm(_SCORES[a](big, 400_000)) - stats.iqm(_SCORES[b](big, 400_000))  # the population IQMs
    hits = 0
    for _ in range(reps):
        _, lo, hi = stats.diff_ci(_SCORES[a](rng, na), _SCORES[b](rng, nb), n_boot=1000, rng=rng)
        hits += lo <= true <= hi
    return hits / reps


@pytest.mark.parametrize("na,nb", [(5, 5), (6, 6), (10, 10), (20, 20), (10, 5), (20, 5)])
def test_interval_coverage_at_the_run_counts_in_use(na, nb):
    """Nominal 95% run-level intervals cover the true IQM difference at least 90% of the time at every run count
    the tables use (5 runs per arm and up); stats.MIN_INTERVAL_RUNS keeps smaller counts exploratory."""
    for a, b in (("low, skewed", "middle"), ("high, skewed", "low, skewed")):
        cov = _coverage(na, nb, a, b)
        print(f"{na} vs {nb} runs, {a} - {b}: coverage {cov:.3f}")
        assert cov >= 0.90


def test_three_runs_per_arm_fall_short_which_is_why_they_are_exploratory():
    cov = _coverage(3, 3, "low, skewed", "middle")
    print(f"3 vs 3 runs: coverage {cov:.3f}")
    assert cov < 0.90 and stats.MIN_INTERVAL_RUNS == 5


_OWN = {**_SCORES, "at the ceiling": lambda r, n: np.minimum(1.0, 1.1 * r.beta(6, 1, n))}  # 44% of runs at 1


def _single_coverage(n: int, dist: str, reps: int = 1000, seed: int = 0) -> float:
    rng, big = np.random.default_rng(seed), np.random.default_rng(1)
    true = stats.iqm(_OWN[dist](big, 400_000))
    hits = 0
    for _ in range(reps):
        _, lo, hi = stats.bootstrap_ci(_OWN[dist](rng, n), n_boot=1000, rng=rng)
        hits += lo <= true <= hi
    return hits / reps


@pytest.mark.parametrize("n", [5, 6, 10, 20])
def test_a_methods_own_interval_covers_its_iqm_at_the_run_counts_in_use(n):
    """A method's own 95% interval (its IQM over n runs, widened by sqrt(n / (n - 1)), within the runs' range)
    covers the population IQM at least 90% of the time at 5, 6, 10 and 20 runs (the door's and baselines', DDPG's on
    InvertedDoublePendulum, grasp's and key's), for key-like, grasp-like, middle and ceiling scores."""
    for dist in _OWN:
        cov = _single_coverage(n, dist)
        print(f"{n} runs, {dist}: coverage {cov:.3f}")
        assert cov >= 0.90


def _paired_coverage(n: int, reps: int = 600, rho: float = 0.5) -> float:
    """Same-seed runs of two methods: key-like a and middle b, correlated through a Gaussian copula (rho)."""
    big = np.random.default_rng(1)
    qa, qb = np.sort(_SCORES["low, skewed"](big, 200_000)), np.sort(_SCORES["middle"](big, 200_000))
    true = qa.mean() - qb.mean()  # the paired statistic is the mean per-seed difference
    rng, hits = np.random.default_rng(3), 0
    for _ in range(reps):
        z = rng.normal(size=(n, 2))
        z[:, 1] = rho * z[:, 0] + np.sqrt(1 - rho ** 2) * z[:, 1]
        u = 0.5 * (1 + np.vectorize(math.erf)(z / np.sqrt(2)))  # (n, 2) uniform ranks, correlated
        a, b = qa[(u[:, 0] * (len(qa) - 1)).astype(int)], qb[(u[:, 1] * (len(qb) - 1)).astype(int)]
        _, lo, hi = stats.paired_diff_ci(a, b, n_boot=1000, rng=rng)
        hits += lo <= true <= hi
    return hits / reps


def test_the_paired_interval_covers_from_ten_seeds_and_not_at_five():
    """Why stats.MIN_PAIRED_RUNS is 10: a resampled mean of 5 per-seed differences covers well under 90%."""
    covs = {n: _paired_coverage(n) for n in (5, stats.MIN_PAIRED_RUNS, 20)}
    print("paired coverage by seeds: " + ", ".join(f"{n}: {c:.3f}" for n, c in covs.items()))
    assert covs[5] < 0.90 <= min(covs[stats.MIN_PAIRED_RUNS], covs[20]) and stats.MIN_PAIRED_RUNS == 10


def test_paired_diff_ci_oracle_and_bad_input():
    a = np.array([0.5, 0.7, 0.2, 0.9, 0.4])
    assert stats.paired_diff_ci(a, a - 0.1) == pytest.approx((0.1, 0.1, 0.1))  # every seed differs by 0.1
    d, lo, hi = stats.paired_diff_ci(a, a[::-1])
    assert d == pytest.approx(0.0) and lo < 0 < hi
    with pytest.raises(ValueError, match="paired runs: a and b must hold the same seeds; got 5 and 4 runs"):
        stats.paired_diff_ci(a, a[:4])


def test_solved_diff_ci_is_newcombes_interval():
    # Newcombe (1998), Table II, example (a): 56/70 - 48/80 = 0.2000, hybrid score interval 0.0524 to 0.3339
    d, lo, hi = stats.solved_diff_ci(56, 70, 48, 80)
    assert (round(d, 4), round(lo, 4), round(hi, 4)) == (0.2, 0.0524, 0.3339)
    d, lo, hi = stats.solved_diff_ci(0, 5, 0, 5)  # nobody solved it: a width, not a point
    assert d == 0 and lo < -0.4 and hi > 0.4
    assert stats.wilson(0, 5)[0] == 0.0 and stats.wilson(5, 5)[1] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="wilson: need 0 <= k <= n and n >= 1; got k=6, n=5"):
        stats.wilson(6, 5)


@pytest.mark.parametrize("lo,hi,na,nb,word", [
    (0.01, 0.30, 5, 5, "ahead"), (-0.30, -0.01, 20, 20, "behind"), (-0.04, 0.05, 10, 10, "level"),
    (-0.06, 0.04, 10, 10, "no difference detected"), (-0.2, 0.3, 20, 5, "no difference detected"),
    (0.1, 0.3, 3, 5, "exploratory"), (0.0, 0.3, 5, 5, "no difference detected"),
    # bounds at zero up to float noise touch it; past the tolerance they decide
    (6.8e-18, 0.3, 10, 10, "no difference detected"), (-6.8e-18, 0.3, 10, 10, "no difference detected"),
    (2e-6, 0.3, 10, 10, "ahead"), (-0.3, -1e-17, 10, 10, "no difference detected"), (-0.3, -2e-6, 10, 10, "behind"),
    # the level margin, either side, up to float noise
    (-0.05 - 1e-16, 0.05 + 1e-16, 10, 10, "level"), (-0.05 + 1e-16, 0.05 - 1e-16, 10, 10, "level"),
    (-0.05 - 2e-6, 0.04, 10, 10, "no difference detected"), (-0.04, 0.05 + 2e-6, 10, 10, "no difference detected")])
def test_the_verdict_rule(lo, hi, na, nb, word):
    assert stats.verdict(lo, hi, na, nb) == word


def test_worded_prints_an_interval_only_where_the_method_gives_one():
    assert stats.worded(0.01, 0.30, 5, 5) == ("ahead", 0.01, 0.30)
    assert stats.worded(0.1, 0.3, 3, 5) == ("exploratory", None, None)  # the words, no interval
    assert stats.worded(0.2, 0.2, 5, 5) == ("no spread", None, None)    # every resample equal


@pytest.mark.parametrize("n", [5, 10, 20])
def test_the_seeds_solved_difference_covers_at_the_seed_counts_in_use(n):
    """Newcombe's interval of a difference of seeds solved, exact coverage (every outcome ka, kb weighted by its
    binomial probability) over a grid of true solve rates: at least 0.90 everywhere at 5, 10 and 20 seeds a side."""
    grid = (0.1, 0.2, 0.3, 0.5, 0.7, 0.8, 0.9)
    k = np.arange(n + 1)
    binom = np.array([math.comb(n, int(i)) for i in k], dtype=float)
    covers = {}
    for ka in k:
        for kb in k:
            covers[ka, kb] = stats.solved_diff_ci(int(ka), n, int(kb), n)[1:]
    worst = 1.0
    for pa in grid:
        for pb in grid:
            wa, wb = binom * pa ** k * (1 - pa) ** (n - k), binom * pb ** k * (1 - pb) ** (n - k)
            cov = sum(wa[i] * wb[j] for i in k for j in k if covers[i, j][0] <= pa - pb <= covers[i, j][1])
            worst = min(worst, cov)
    print(f"{n} seeds a side: worst exact coverage {worst:.3f}")
    assert worst >= 0.90


def test_a_one_sample_interval_is_the_percentile_interval_widened_about_its_estimate_within_the_runs():
    x = np.array([0.30, 0.42, 0.55, 0.61, 0.48, 0.37])  # no bound reaches the runs' range: nothing clipped
    plo, phi = np.percentile(stats._boot_iqm(x, 2000, np.random.default_rng(0)), [2.5, 97.5])
    m, lo, hi = stats.bootstrap_ci(x)
    c = np.sqrt(6 / 5)
    assert (lo, hi) == pytest.approx((m + c * (plo - m), m + c * (phi - m)))
    assert x.min() < lo < plo and phi < hi < x.max()
    # a learning curve's band is the same interval at every time point (the same resamples of whole runs)
    _, blo, bhi = stats.iqm_band(np.c_[x, x], n_boot=2000, rng=np.random.default_rng(0))
    assert blo.tolist() == pytest.approx([lo, lo]) and bhi.tolist() == pytest.approx([hi, hi])
    _, lo, hi = stats.bootstrap_ci([0.0, 1.0, 1.0, 1.0, 1.0])  # widened past 1: kept within the runs
    assert hi == 1.0 and 0.0 <= lo


def test_holm_adjusts_step_down_in_the_given_order():
    assert stats.holm([0.01, 0.04]) == pytest.approx([0.02, 0.04])
    assert stats.holm([0.04, 0.01]) == pytest.approx([0.04, 0.02])
    assert stats.holm([0.03, 0.02]) == pytest.approx([0.04, 0.04])  # the running maximum
    assert stats.holm([0.6, 0.7]) == pytest.approx([1.0, 1.0])
    # nine comparisons: the smallest is multiplied by 9, the next by 8, ...
    assert stats.holm([0.001, 0.004, 0.03] + [0.5] * 6)[:3] == pytest.approx([0.009, 0.032, 0.21])


def test_diff_p_agrees_with_the_interval_it_shares_resamples_with():
    rng = np.random.default_rng(3)
    for shift in (0.0, 0.05, 0.2):
        a, b = rng.normal(0.5 + shift, 0.1, 10), rng.normal(0.5, 0.1, 10)
        _, lo, hi = stats.diff_ci(a, b)
        p = stats.diff_p(a, b)
        assert (lo > 0 or hi < 0) == (p < 0.05) or abs(p - 0.05) < 0.003
    assert stats.diff_p([1.0] * 5, [0.0] * 5) == pytest.approx(2 / 2001)  # every resample above zero
    assert stats.diff_p([0.5] * 5, [0.5] * 5) == 1.0
