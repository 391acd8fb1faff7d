"""`make demo`: the project's main job in a few minutes, with its two pictures.

Project dependencies: prcg_minimal.evaluate; prcg_minimal.experiments.registry, .runs, .plots.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from prcg_minimal import evaluate
from prcg_minimal.experiments import plots, registry, runs


def demo(out: str | Path = "runs/demo", iterations: int = 40, seed: int = 0, task: str = "door",
         n_workers: int = 1, eval_episodes: int = 20) -> dict:
    """The project's main job in a few minutes: PRCG(4, 20) on the kinematic door task (it learns within tens of
    iterations), evaluated on Experiments 1-6 every 5 iterations (eval_episodes test episodes per variable
    experiment; the fixed door experiments are one deterministic trial); writes the learned initial positions and
    the learning curves as PNGs into `out` (besides the run folder's config.json, progress.csv and checkpoint.pt).
    Returns the reported policy's final success per experiment (the model chosen on the selection episodes, never
    on the test ones)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    hist, learners, _ = runs.train_run(task, "prcg", out, seed=seed, m=4, iterations=iterations, eval_every=5,
                                       eval_episodes=eval_episodes, checkpoint_every=0,
                                       n_workers=n_workers)
    starts = np.concatenate([ln.pool.starts for ln in learners])
    found = np.concatenate([ln.pool.found for ln in learners])
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d" if task != "point" else None)
    sc = plots.plot_initial_positions(ax, runs.start_positions(task, starts), found, f"PRCG(4,20), {task}: good starts",
                                      target=runs.target_position(task))
    fig.colorbar(sc, ax=ax, label="iteration found", shrink=0.7)
    fig.savefig(out / "initial_positions.png", dpi=100)
    plt.close(fig)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    its = [r["iteration"] for r in hist]
    for n in range(len(learners)):  # the curriculum at work: per model, every iteration
        axes[0].plot(its, [r[f"train_success_{n}"] for r in hist], label=f"model {n}", lw=1)
        axes[1].plot(its, [r[f"good_frac_{n}"] for r in hist], label=f"model {n}", lw=1)
    axes[0].set(title="training success (from the curriculum's starts)", xlabel="iteration", ylim=(-0.02, 1.02))
    axes[1].set(title="share of this iteration's starts that are good", xlabel="iteration")
    env = registry.env_fn_for(task, "kinematic")()
    for e, (its_e, vals) in runs.success_columns(hist, "rep").items():
        if evaluate.is_deterministic(env.unwrapped, e):  # one trial: solved or not, a marker, not a rate
            axes[2].scatter(its_e, vals, marker=f"${e}$", s=60, label=f"Exp {e} (fixed: solved 1 / not 0)")
        else:
            axes[2].plot(its_e, vals, marker="o", ms=3, label=f"Exp {e} ({eval_episodes} episodes)")
    env.close()
    axes[2].set(title="reported policy on the test episodes", xlabel="iteration", ylim=(-0.05, 1.05))
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(f"PRCG(4,20) on the {task} task")
    fig.tight_layout()
    fig.savefig(out / "learning_curves.png", dpi=100)
    plt.close(fig)
    final = {e: float(hist[-1][f"exp{e}_rep"]) for e in evaluate.EXPERIMENTS}
    print(f"reported policy (model {hist[-1]['chosen']}, chosen on the selection episodes): final success per "
          f"experiment {final}; good starts found: {len(starts)}")
    print(f"wrote {out}/config.json, progress.csv, checkpoint.pt, initial_positions.png, learning_curves.png")
    return final
