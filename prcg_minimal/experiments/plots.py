"""The figure helpers that notebooks and the report call (matplotlib); the statistics they draw are stats.py's.

Project dependencies: prcg_minimal.experiments.stats.
"""
from __future__ import annotations

import numpy as np

from prcg_minimal.experiments.stats import MIN_INTERVAL_RUNS, iqm, iqm_band


def plot_band(ax, x, curves, label: str, color=None, **kw):
    """Draw the IQM curve over runs with its 95% bootstrap band; under MIN_INTERVAL_RUNS runs the runs themselves
    as thin lines instead of a band (no interval is claimed there). Returns the IQM line."""
    n = np.shape(curves)[0]
    if n < MIN_INTERVAL_RUNS:  # no bootstrap: no band is drawn
        (line,) = ax.plot(x, iqm(curves), label=f"{label} (n={n}, runs shown)", color=color)
        for run in np.atleast_2d(curves):
            ax.plot(x, run, color=line.get_color(), alpha=0.35, linewidth=0.7)
        return line
    mid, lo, hi = iqm_band(curves, **kw)
    (line,) = ax.plot(x, mid, label=f"{label} (n={n})", color=color)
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


def pool_growth_gif(positions, found, gif, frames: int = 20, title: str = "", target=None, fps: int = 4):
    """The good starts of a run appearing iteration by iteration, as an animated GIF: frame k shows the starts found
    by iteration k * max(found) / frames (x-y of each position, coloured by the iteration found). positions: (N, 2)
    or (N, 3) (the first two columns are drawn); found: (N,). Returns the GIF's path."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    pos, it = np.asarray(positions, float)[:, :2], np.asarray(found)
    if len(pos) != len(it) or len(pos) == 0:
        raise ValueError(f"positions and found must be non-empty and of one length; got {len(pos)}, {len(it)}")
    last = max(1, int(it.max()))
    marks = np.unique(np.linspace(0, last, frames + 1).round().astype(int))
    fig, ax = plt.subplots(figsize=(3.4, 3.4))
    pad = 0.05 * (pos.max(0) - pos.min(0)).max()
    ax.set_xlim(pos[:, 0].min() - pad, pos[:, 0].max() + pad), ax.set_ylim(pos[:, 1].min() - pad, pos[:, 1].max() + pad)
    ax.set_aspect("equal"), ax.set_xlabel("x"), ax.set_ylabel("y")
    sc = ax.scatter(pos[:0, 0], pos[:0, 1], c=it[:0], s=5, cmap="viridis", vmin=0, vmax=last)
    if target is not None:
        ax.scatter(*np.asarray(target, float).reshape(-1)[:2], marker="*", s=140, c="red")

    def frame(k):
        keep = it <= marks[k]
        sc.set_offsets(pos[keep]), sc.set_array(it[keep])
        ax.set_title(f"{title}: iteration {marks[k]}, {int(keep.sum())} good starts", fontsize=8)
        return (sc,)

    anim = FuncAnimation(fig, frame, frames=len(marks), blit=False)
    anim.save(str(gif), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return gif


def plan_figure(res: dict, families: tuple, arms: tuple, title: str):
    """A plan's differences a - b as points with their intervals (design.md 5c; `res` is claims.analyse's, complete):
    one panel per family in `families` (its Holm-level intervals, each row's band of 'level', +/- its `band`,
    shaded), and one of the exploratory rows whose arm a is in `arms` (95%). -> the matplotlib Figure."""
    import matplotlib.pyplot as plt

    panels = [(f"family {f} (intervals at {100 * res['families'][f]['level']:.2f}%)", res["families"][f]["rows"])
              for f in families]
    panels.append(("exploratory (95%, no test)", [r for r in res["exploratory"] if r["a"] in arms]))
    heights = [max(1.5, 0.32 * len(rows) + 0.9) for _, rows in panels]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, sum(heights)), squeeze=False,
                             gridspec_kw={"height_ratios": heights})
    for ax, (name, rows) in zip(axes[:, 0], panels):
        y = np.arange(len(rows))[::-1]
        for yi, r in zip(y, rows):
            lo, hi = r["ci_low"], r["ci_high"]
            if "band" in r:  # an interval inside the shaded band is called level (unless the test rejects)
                ax.fill_betweenx([yi - 0.35, yi + 0.35], -r["band"], r["band"], color="C2", alpha=0.2, lw=0)
            ax.errorbar(r["diff"], yi, xerr=[[r["diff"] - lo], [hi - r["diff"]]], fmt="o", color="C0", capsize=3)
        ax.axvline(0, color="grey", lw=0.8)
        ax.set_yticks(y, [f"{r.get('hypothesis', '')} {r['measure']}: {r['a']} - {r['b']}".strip() for r in rows],
                      fontsize=8)
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3, axis="x")
    axes[-1, 0].set_xlabel("difference a - b (rate, share of seeds solved, or drawdown); shaded: the band of 'level'")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
