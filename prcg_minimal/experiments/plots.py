"""The figure helpers that notebooks and the report call (matplotlib); the statistics they draw are stats.py's.

Project dependencies: prcg_minimal.experiments.stats.
"""
from __future__ import annotations

import numpy as np

from prcg_minimal.experiments.stats import iqm_band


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
