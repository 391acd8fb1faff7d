"""Honest statistics: the interquartile mean, run-level bootstrap intervals, and the rule that words them.

Project dependencies: none (numpy only; copy this file alone into another project).

Statistics follow Agarwal et al. (2021), "Deep RL at the edge of the statistical precipice", with the run
(one training seed) as the unit of every interval:
- IQM, the interquartile mean: the mean of the middle 50% of the scores (robust to one bad seed, less
  noisy than the median);
- a run's score: aggregate the run over the listed experiments first (its mean success rate over them);
  the six experiments of a run are six measurements of the same policy, not six samples;
- a 95% percentile bootstrap interval over runs: resample the runs with replacement, recompute the IQM
  of their scores, take the 2.5% and 97.5% percentiles;
- a one-sample interval (a method's own score, or the per-seed differences of paired runs) widened about its
  estimate by sqrt(n / (n - 1)): resampling n runs spreads like a variance with divisor n, and at 5 to 6 runs
  the plain percentile interval of a skewed score falls short of 0.90 coverage (tests/test_stats.py measures it);
- a difference between two methods: each method's runs are resampled on their own, the IQM difference per
  resample gives the interval (not widened: two arms' resamples combine to a near-symmetric spread that already
  covers more than 0.90 at 5 runs a side). Same-seed runs of two methods share their learner 0's streams, so they
  are paired as well: paired_diff_ci resamples the per-seed differences, from MIN_PAIRED_RUNS seeds, reported
  beside (docs/design.md says which the verdicts use);
- where an experiment is one deterministic trial per seed (door and key, Experiments 1-3), the seeds solved out
  of S per method, and their difference with Newcombe's score interval (solved_diff_ci);
- words from intervals by one rule (verdict): "ahead" only where the interval excludes zero; worded() gives the
  word with the interval, or none where it may not be shown.

    per_run: (runs,)      one score per run: bootstrap_ci, diff_ci
    curves:  (runs, T)    one learning curve per run: iqm_band resamples whole runs, jointly over T

Why not resample each experiment's column on its own (the stratified bootstrap, meant for tasks whose
runs are independent): here the columns come from the same policies, so a resample that mixes seed 2's
Experiment 1 with seed 4's Experiment 2 averages away the seed-to-seed variation that the interval is
about. With six identical columns that interval is about 0.41 times as wide (1/sqrt(6)) as the honest one.
With 3 to 5 seeds the run-level interval is wide; that width is the honest answer.
"""
from __future__ import annotations

import numpy as np


def iqm(scores, axis: int = 0) -> np.ndarray:
    """Interquartile mean along `axis`: mean of the values between the 25th and 75th percentile ranks.

    Uses the fractional-trimming definition (as scipy.stats.trim_mean(x, 0.25)): with n values, the
    floor(n/4) smallest and largest are dropped. For n < 4 nothing is dropped (it is the mean).
    """
    x = np.sort(np.asarray(scores, dtype=float), axis=axis)
    n = x.shape[axis]
    if n == 0:
        raise ValueError("iqm: scores must hold at least one value along the axis")
    cut = n // 4
    kept = np.take(x, np.arange(cut, n - cut), axis=axis)
    return kept.mean(axis=axis)


def _per_run(values, name: str) -> np.ndarray:
    """`values` as a finite (runs,) float array, or a ValueError naming the argument."""
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or len(x) == 0:
        raise ValueError(f"{name} must be (runs,) with at least one run (one score per run: aggregate each run "
                         f"over its experiments first); got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError(f"{name} must be finite; got {x.tolist()}")
    return x


def _check(n_boot: int, alpha: float) -> None:
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1); got {alpha}")
    if int(n_boot) != n_boot or n_boot < 1:
        raise ValueError(f"n_boot must be an integer >= 1; got {n_boot}")


def _boot_iqm(x: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """(n_boot,) IQMs of resamples of the runs of x (runs,) with replacement."""
    idx = rng.integers(0, len(x), size=(int(n_boot), len(x)))  # (n_boot, runs): one resample per row
    return iqm(x[idx], axis=1)


def bootstrap_ci(per_run, n_boot: int = 2000, alpha: float = 0.05,
                 rng: np.random.Generator | None = None) -> tuple[float, float, float]:
    """(IQM, low, high) of one score per run, with a 1 - alpha percentile bootstrap interval over runs, widened by
    sqrt(n / (n - 1)) about the IQM (n runs; see the module docstring).

    per_run: (runs,), e.g. each run's mean success over the experiments of a claim, or its coverage. The
    runs are the unit: a run's experiments must be averaged into its score before, not resampled apart.
    One run gives a zero-width interval (nothing to resample); 3 to 5 runs give a wide one, honestly.
    """
    x = _per_run(per_run, "per_run")
    _check(n_boot, alpha)
    rng = rng if rng is not None else np.random.default_rng(0)
    m = float(iqm(x))
    lo, hi = _widened(m, _boot_iqm(x, n_boot, rng), x, alpha)
    return m, float(lo), float(hi)


def _widened(estimate, boots: np.ndarray, runs: np.ndarray, alpha: float):
    """The 1 - alpha percentile interval of a one-sample bootstrap over `runs`, stretched about the estimate by
    sqrt(n / (n - 1)) (n runs) so that its spread is that of a variance with divisor n - 1, and kept within the
    runs' own range, where every resampled statistic lies (a success rate stays in [0, 1]).
    runs: (n,) with boots (n_boot,) and a float estimate, or (n, T) with boots (n_boot, T) and a (T,) estimate."""
    n = len(runs)
    lo, hi = np.percentile(boots, [100 * alpha / 2, 100 * (1 - alpha / 2)], axis=0)
    c = np.sqrt(n / (n - 1)) if n > 1 else 1.0
    return (np.maximum(estimate + c * (lo - estimate), runs.min(axis=0)),
            np.minimum(estimate + c * (hi - estimate), runs.max(axis=0)))


def diff_ci(a, b, n_boot: int = 2000, alpha: float = 0.05,
            rng: np.random.Generator | None = None) -> tuple[float, float, float]:
    """(IQM(a) - IQM(b), low, high): the difference of two methods and its 1 - alpha bootstrap interval.

    a: (runs_a,), b: (runs_b,): one score per run (a run's mean over the claim's experiments). a's runs and
    b's runs are resampled on their own (different methods, their own seeds); the interval is the
    percentile interval of the resampled IQM differences.
    """
    xa, xb = _per_run(a, "a"), _per_run(b, "b")
    _check(n_boot, alpha)
    rng = rng if rng is not None else np.random.default_rng(0)
    boots = _boot_iqm(xa, n_boot, rng) - _boot_iqm(xb, n_boot, rng)
    lo, hi = np.percentile(boots, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return float(iqm(xa) - iqm(xb)), float(lo), float(hi)


def diff_p(a, b, n_boot: int = 2000, rng: np.random.Generator | None = None) -> float:
    """Two-sided bootstrap p-value of IQM(a) - IQM(b) = 0 from the resamples diff_ci draws (the same generator gives
    the same resamples): twice the smaller share of resampled differences on either side of zero, as (k + 1) /
    (n_boot + 1) so that it is never 0. The 1 - alpha interval excludes zero about where p < alpha."""
    xa, xb = _per_run(a, "a"), _per_run(b, "b")
    _check(n_boot, 0.05)
    rng = rng if rng is not None else np.random.default_rng(0)
    boots = _boot_iqm(xa, n_boot, rng) - _boot_iqm(xb, n_boot, rng)
    k = min(int((boots <= 0).sum()), int((boots >= 0).sum()))
    return float(min(1.0, 2 * (k + 1) / (n_boot + 1)))


def holm(pvalues) -> list:
    """Holm's step-down adjusted p-values, in the given order: sort ascending, multiply the j-th smallest (from 0) by
    (k - j), carry the running maximum, cap at 1. Rejecting where the adjusted p < alpha controls the family-wise
    error at alpha."""
    p = [float(v) for v in pvalues]
    order = np.argsort(p, kind="stable")
    adj, run = [0.0] * len(p), 0.0
    for j, i in enumerate(order):
        run = max(run, min(1.0, (len(p) - j) * p[i]))
        adj[i] = run
    return adj


def paired_diff_ci(a, b, n_boot: int = 2000, alpha: float = 0.05,
                   rng: np.random.Generator | None = None) -> tuple[float, float, float]:
    """(mean of a - b, low, high) over paired runs: a[i] and b[i] come from the same seed (their learner 0 shares
    its streams, swap.make_learner), so the per-seed differences are resampled, one seed at a time, and the
    interval widened like bootstrap_ci's. Callers report it from MIN_PAIRED_RUNS seeds: at 5 seeds a resampled mean of
    5 differences falls well short of 0.90 coverage (tests/test_stats.py)."""
    xa, xb = _per_run(a, "a"), _per_run(b, "b")
    if len(xa) != len(xb):
        raise ValueError(f"paired runs: a and b must hold the same seeds; got {len(xa)} and {len(xb)} runs")
    _check(n_boot, alpha)
    rng = rng if rng is not None else np.random.default_rng(0)
    d = xa - xb
    boots = d[rng.integers(0, len(d), size=(int(n_boot), len(d)))].mean(1)
    lo, hi = _widened(float(d.mean()), boots, d, alpha)
    return float(d.mean()), float(lo), float(hi)


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n (never of zero width, also at k = 0 or k = n)."""
    if not 0 <= k <= n or n < 1:
        raise ValueError(f"wilson: need 0 <= k <= n and n >= 1; got k={k}, n={n}")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(centre - half), float(centre + half)


def solved_diff_ci(ka: int, na: int, kb: int, nb: int, z: float = 1.959964) -> tuple[float, float, float]:
    """(ka/na - kb/nb, low, high): a difference of two proportions of seeds solved (one deterministic trial per
    seed) with Newcombe's hybrid score interval, built from the two Wilson intervals (Newcombe 1998, method 10)."""
    la, ua = wilson(ka, na, z)
    lb, ub = wilson(kb, nb, z)
    pa, pb = ka / na, kb / nb
    d = pa - pb
    return (float(d), float(d - np.sqrt((pa - la) ** 2 + (ub - pb) ** 2)),
            float(d + np.sqrt((ua - pa) ** 2 + (pb - lb) ** 2)))


# The written rule that turns an interval into words (docs/design.md, "Words follow the interval").
MIN_INTERVAL_RUNS = 5  # fewer runs per arm: exploratory, no 95% interval (its coverage falls well below 95%)
LEVEL_BAND = 0.05      # "level": the whole interval within +/- this
MIN_PAIRED_RUNS = 10   # fewer common seeds: no paired interval (its coverage falls short at 5)
EDGE_EPS = 1e-6        # a bound this close to 0 or to +/- LEVEL_BAND counts as on it (float noise decides no word)


def verdict(low: float, high: float, runs_a: int, runs_b: int) -> str:
    """The word for a difference a - b with 95% interval [low, high]: 'exploratory' (fewer than
    MIN_INTERVAL_RUNS runs on a side), 'ahead' (low > 0), 'behind' (high < 0), 'level' (the interval inside
    +/- LEVEL_BAND, its edges included), else 'no difference detected' (the interval excludes differences beyond
    max(-low, high)). A bound within EDGE_EPS of 0 or of +/- LEVEL_BAND counts as on it: a lower bound of 1e-17
    (zero up to the rounding of a bootstrap percentile) touches zero, and 0.05 + 1e-16 is the level margin."""
    if min(runs_a, runs_b) < MIN_INTERVAL_RUNS:
        return "exploratory"
    if low > EDGE_EPS:
        return "ahead"
    if high < -EDGE_EPS:
        return "behind"
    if -LEVEL_BAND - EDGE_EPS <= low and high <= LEVEL_BAND + EDGE_EPS:
        return "level"
    return "no difference detected"


def shown_verdict(low: float, high: float, *runs: int) -> str | None:
    """Why [low, high] may not be printed as an interval, or None where it may: 'exploratory' (fewer than
    MIN_INTERVAL_RUNS runs on a side) or 'no spread' (a bootstrap of zero width: every resample equal)."""
    if min(runs) < MIN_INTERVAL_RUNS:
        return "exploratory"
    return "no spread" if high - low < 1e-12 else None


def worded(low: float, high: float, runs_a: int, runs_b: int) -> tuple:
    """(word, low, high) of a difference as the tables print it: the verdict word, and the interval only where it may
    be shown (shown_verdict); under MIN_INTERVAL_RUNS runs a side or at zero width (None, None) instead."""
    word = shown_verdict(low, high, runs_a, runs_b)
    return (word, None, None) if word else (verdict(low, high, runs_a, runs_b), low, high)


def iqm_band(curves, n_boot: int = 1000, alpha: float = 0.05,
             rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per time point IQM over runs and its (widened) bootstrap interval. curves: (runs, T) -> three (T,) arrays.
    A resample draws whole runs (the same runs at every time point): the run is the unit here too."""
    c = np.asarray(curves, dtype=float)
    if c.ndim != 2:
        raise ValueError(f"curves must be (runs, T); got shape {c.shape}")
    rng = rng if rng is not None else np.random.default_rng(0)
    runs, T = c.shape
    idx = rng.integers(0, runs, size=(n_boot, runs))
    boots = iqm(c[idx], axis=1)  # (n_boot, T)
    mid = iqm(c, axis=0)
    lo, hi = _widened(mid, boots, c, alpha)  # a one-sample interval per time point, as bootstrap_ci's
    return mid, lo, hi
