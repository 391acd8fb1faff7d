"""Honest statistics and the figure helpers that notebooks call.

Project dependencies: none (numpy, matplotlib).

Statistics follow Agarwal et al. (2021), "Deep RL at the edge of the statistical precipice":
- IQM, the interquartile mean: the mean of the middle 50% of the scores (robust to one bad seed,
  less noisy than the median);
- a 95% stratified bootstrap interval: resample runs with replacement *within* each task/experiment
  (the strata), recompute the statistic, and take the 2.5% and 97.5% percentiles.
With 3 to 5 seeds such intervals are wide; that width is the honest answer.

    scores: (runs,) or (runs, strata)     one score per run (and per task/experiment)
    curves: (runs, T)                     one learning curve per run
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


def stratified_bootstrap_ci(scores, stat=None, n_boot: int = 2000, alpha: float = 0.05,
                            rng: np.random.Generator | None = None) -> tuple[float, float]:
    """(low, high) percentile interval of `stat` over bootstrap resamples of runs within each stratum.

    scores: (runs,) or (runs, strata). stat maps a (runs, strata) array to a scalar; default: IQM over
    all entries (the aggregate IQM across strata).
    """
    x = np.asarray(scores, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 1:
        raise ValueError(f"scores must be (runs,) or (runs, strata); got shape {np.shape(scores)}")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1); got {alpha}")
    stat = stat or (lambda a: float(iqm(a.reshape(-1))))
    rng = rng if rng is not None else np.random.default_rng(0)
    runs, strata = x.shape
    # (n_boot, runs, strata) indices: each stratum is resampled on its own.
    idx = rng.integers(0, runs, size=(n_boot, runs, strata))
    boots = np.array([stat(np.take_along_axis(x, idx[b], axis=0)) for b in range(n_boot)])
    return float(np.percentile(boots, 100 * alpha / 2)), float(np.percentile(boots, 100 * (1 - alpha / 2)))


def diff_ci(a, b, n_boot: int = 2000, alpha: float = 0.05,
            rng: np.random.Generator | None = None) -> tuple[float, float, float]:
    """S(a) - S(b) and its (low, high) percentile interval, where S is the IQM over runs in each stratum,
    averaged over the strata (e.g. experiments). The runs of each group are resampled on their own (the
    groups are independent: different methods, their own seeds), within each stratum.
    a: (runs_a,) or (runs_a, strata); b: (runs_b,) or (runs_b, strata) with the same strata."""
    xa, xb = (np.asarray(v, dtype=float) for v in (a, b))
    xa, xb = (x[:, None] if x.ndim == 1 else x for x in (xa, xb))
    if xa.ndim != 2 or xb.ndim != 2 or xa.shape[1] != xb.shape[1] or min(len(xa), len(xb)) < 1:
        raise ValueError(f"a and b must be (runs,) or (runs, strata) with equal strata; got {xa.shape}, {xb.shape}")
    rng = rng if rng is not None else np.random.default_rng(0)
    stat = lambda x: float(iqm(x, axis=0).mean())  # noqa: E731
    ia = rng.integers(0, len(xa), size=(n_boot,) + xa.shape)
    ib = rng.integers(0, len(xb), size=(n_boot,) + xb.shape)
    boots = [stat(np.take_along_axis(xa, ia[k], 0)) - stat(np.take_along_axis(xb, ib[k], 0)) for k in range(n_boot)]
    return (stat(xa) - stat(xb), float(np.percentile(boots, 100 * alpha / 2)),
            float(np.percentile(boots, 100 * (1 - alpha / 2))))


def iqm_band(curves, n_boot: int = 1000, alpha: float = 0.05,
             rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per time point IQM over runs and its bootstrap interval. curves: (runs, T) -> three (T,) arrays."""
    c = np.asarray(curves, dtype=float)
    if c.ndim != 2:
        raise ValueError(f"curves must be (runs, T); got shape {c.shape}")
    rng = rng if rng is not None else np.random.default_rng(0)
    runs, T = c.shape
    idx = rng.integers(0, runs, size=(n_boot, runs))
    boots = iqm(c[idx], axis=1)  # (n_boot, T)
    lo = np.percentile(boots, 100 * alpha / 2, axis=0)
    hi = np.percentile(boots, 100 * (1 - alpha / 2), axis=0)
    return iqm(c, axis=0), lo, hi


def plot_band(ax, x, curves, label: str, color=None, **kw):
    """Draw the IQM curve over runs with its 95% bootstrap band; returns the line."""
    mid, lo, hi = iqm_band(curves, **kw)
    (line,) = ax.plot(x, mid, label=f"{label} (n={np.shape(curves)[0]})", color=color)
    ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)
    return line


def learning_curve_png(progress_csv, png, title: str = "", x: str = "steps",
                       ys: tuple = ("train_return", "eval_return")):
    """Plot columns `ys` of a progress.csv against `x` into `png`; returns the PNG path."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(progress_csv) as f:
        rows = list(csv.DictReader(f))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for y in ys:
        pts = [(float(r[x]), float(r[y])) for r in rows if r.get(y) not in (None, "")]
        if pts:
            ax.plot(*zip(*pts), marker="o" if y.startswith("eval") else None, ms=3, label=y)
    ax.set_xlabel(x), ax.set_ylabel("return"), ax.set_title(title), ax.legend(), ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return png


# ---------------------------------------------------------------------------------------------------
# PRCG figures (notebooks 03-07)
# ---------------------------------------------------------------------------------------------------
def plot_initial_positions(ax, positions, found, title: str = "", target=None, cmap: str = "viridis"):
    """Learned initial positions (PRCG Figs. 3-5): the gripper (or point) position of each good start,
    coloured by the iteration it was found. positions: (N, 2) or (N, 3); found: (N,). A 3-D axes is
    expected for (N, 3). Returns the scatter (for a colorbar)."""
    pos, it = np.asarray(positions, float), np.asarray(found)
    if pos.ndim != 2 or pos.shape[1] not in (2, 3) or len(pos) != len(it):
        raise ValueError(f"positions must be (N, 2) or (N, 3) with N = len(found); got {pos.shape}, {it.shape}")
    sc = ax.scatter(*pos.T, c=it, cmap=cmap, s=6, vmin=0, vmax=max(1, int(it.max(initial=1))))
    if target is not None:
        ax.scatter(*np.asarray(target, float).reshape(-1, pos.shape[1]).T, marker="*", s=160, c="red",
                   label="target")
    ax.set_title(f"{title} ({len(pos)} starts)")
    ax.set_xlabel("x"), ax.set_ylabel("y")
    if pos.shape[1] == 3:
        ax.set_zlabel("z")
    return sc


def plot_experiment_curves(axes, curves: dict, x_label: str = "iteration"):
    """Success rate over training per experiment. axes: 6 axes (Experiments 1-6); curves:
    {label: {experiment: (iterations (T,), rates (runs, T))}}; each label drawn with plot_band."""
    names = {1: "Near, F", 2: "Mid, F", 3: "Far, F", 4: "Near, V", 5: "Mid, V", 6: "Far, V"}
    for e, ax in zip(range(1, 7), np.ravel(axes)):
        for k, (label, per_exp) in enumerate(curves.items()):
            its, rates = per_exp[e]
            plot_band(ax, its, np.atleast_2d(rates), label, color=f"C{k}")
        ax.set_title(f"Experiment {e} ({names[e]})"), ax.set_ylim(-0.05, 1.05), ax.grid(alpha=0.3)
        ax.set_xlabel(x_label), ax.set_ylabel("success rate")
    np.ravel(axes)[0].legend(fontsize=7)
