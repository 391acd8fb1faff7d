"""`make demo`: the project's main job in a few minutes, with its two pictures.

Project dependencies: prcg_minimal.evaluate; prcg_minimal.experiments.runs, .plots.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from prcg_minimal import evaluate
from prcg_minimal.experiments import plots, runs


def demo(out: str | Path = "runs/demo", iterations: int = 40, seed: int = 0, task: str = "door", fast=None) -> dict:
    """The project's main job in a few minutes: PRCG(4, 20) on the kinematic door task (it learns within tens of
    iterations), evaluated on Experiments 1-6 every 5 iterations (5 test episodes; the fixed door experiments are
    one deterministic trial); writes the learned initial positions and the learning curves as PNGs into `out`
    (besides the run folder's config.json, progress.csv and checkpoint.pt). Returns the reported policy's final
    success per experiment (the model chosen on the selection episodes, never on the test ones)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    out = Path(out)
    hist, learners, _ = runs.train_run(task, "prcg", out, seed=seed, m=4, K=20, iterations=iterations, eval_every=5,
                                  eval_episodes=5, checkpoint_every=0, fast=fast)
    starts = np.concatenate([ln.pool.starts for ln in learners])
    found = np.concatenate([ln.pool.found for ln in learners])
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d" if task != "point" else None)
    sc = plots.plot_initial_positions(ax, runs.start_positions(task, starts), found, f"PRCG(4,20), {task}: good starts",
                                      target=runs.target_position(task))
    fig.colorbar(sc, ax=ax, label="iteration found", shrink=0.7)
    fig.savefig(out / "initial_positions.png", dpi=100)
    plt.close(fig)
    curves = {"reported policy": {e: (its, vals[None]) for e, (its, vals) in runs.success_columns(hist, "rep").items()}}
    curves.update({f"model {n}": {e: (its, vals[None]) for e, (its, vals) in runs.success_columns(hist, str(n)).items()}
                   for n in range(len(learners))})
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    plots.plot_experiment_curves(axes, curves)
    fig.suptitle(f"PRCG(4,20) on {task}: success rate on the test episodes (5 per experiment)")
    fig.tight_layout()
    fig.savefig(out / "learning_curves.png", dpi=100)
    plt.close(fig)
    final = {e: float(hist[-1][f"exp{e}_rep"]) for e in evaluate.EXPERIMENTS}
    print(f"reported policy (model {hist[-1]['chosen']}, chosen on the selection episodes): final success per "
          f"experiment {final}; good starts found: {len(starts)}")
    print(f"wrote {out}/config.json, progress.csv, checkpoint.pt, initial_positions.png, learning_curves.png")
    return final
