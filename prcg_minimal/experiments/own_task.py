"""Why a reverse curriculum exists, on a maze (the U-maze, the Medium maze with parking, the Large maze;
registry.MAZES): plain PPO from the far start, plain PPO from uniform starts, RCG and PRCG(4,20) at one budget of
env steps, judged from the far start and from uniform starts.

Project dependencies: prcg_minimal.plain_ppo, prcg_minimal.evaluate; prcg_minimal.experiments.registry, .runs, .stats,
.csvio, .provenance; envs (the prcg/PointMaze tasks and their start distributions, envs/pointmaze.py).

    rows = own_task.train_arm("rcg", seed=0, budget=own_task.BUDGET, out="runs/pointmaze")   # one run
    own_task.sweep(seeds=range(5), out="runs/pointmaze")                  # every arm, each run's row.json
    own_task.summarize_folder("runs/pointmaze", "results/pointmaze")      # runs.csv, arms.csv, compare.csv

The budget counts every env step a method takes: PPO's rollouts; RCG's rollouts and the M states each
SampleNearby call records (a lower bound of its walk steps, since walks also take steps whose state is too
close to a wall). RCG with one model gets budget / (batch_steps + M) iterations, PRCG(4,20) a quarter of them.
Each run is judged by its reported policy (PRCG: the best of 4 on the selection episodes, which share none with
the test set) on 100 test episodes from the far start perturbed by +-0.3 (Experiment 6), the one deterministic
episode from the far start itself (Experiment 3) and 100 test episodes from uniform starts over the free cells.
"""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from prcg_minimal import evaluate, plain_ppo
from prcg_minimal.experiments import csvio, provenance, registry, runs, stats

TASK = "pointmaze"  # the default maze task; registry.MAZES lists them
ARMS = {"ppo-far": "PPO from the far start", "ppo-uniform": "PPO from uniform starts", "rcg": "RCG",
        "prcg": "PRCG(4,20)"}
BUDGET = 405_600    # env steps per run: 100 RCG iterations of 2056 rollout steps and 2000 walk states
N_TEST = 100        # test episodes from the far start (Experiment 6) and from uniform starts
N_SELECT = 10       # selection episodes per level for PRCG's best of 4
COMPARE = [("rcg", "ppo-far"), ("rcg", "ppo-uniform"), ("prcg", "rcg")]


def _maze_task(task: str) -> str:
    if task not in registry.MAZES:
        raise ValueError(f"task must be one of {list(registry.MAZES)}; got {task!r}")
    return task


def uniform_test_starts(n: int, seed: int = evaluate.TEST_SEED, task: str = TASK) -> np.ndarray:
    """(n, 6) test starts drawn uniformly over the free cells (the maze's own uniform sampler, a fixed seed)."""
    env = gym.make(registry.TASKS[_maze_task(task)], start="uniform")
    try:
        return np.stack([env.unwrapped.start_sampler(np.random.default_rng([seed, i])) for i in range(n)])
    finally:
        env.close()


def judge(policy, n_test: int = N_TEST, task: str = TASK) -> dict:
    """A policy's test success: far (Experiment 6's rate), far_fixed (Experiment 3's one trial), uniform."""
    env = registry.env_fn_for(_maze_task(task))()
    try:
        far = evaluate.experiment_outcomes(policy, env, 6, n_test)
        fixed = evaluate.experiment_outcomes(policy, env, 3, 1)
        uni = evaluate.run_episodes(policy, env, uniform_test_starts(n_test, task=task), evaluate.TEST_SEED)
    finally:
        env.close()
    return {"far": float(far.mean()), "far_fixed": float(fixed.mean()), "uniform": float(uni.mean())}


def iterations_for(budget: int, m: int, tiny: bool = False, task: str = TASK) -> int:
    """RCG iterations of m models that spend `budget` env steps (rollouts and recorded walk states)."""
    rcg_cfg, ppo_cfg = registry.rcg_config(task, tiny), registry.ppo_config(task, tiny)
    return max(1, budget // (m * (ppo_cfg.batch_steps + rcg_cfg.n_visited)))


def train_arm(arm: str, seed: int, budget: int, out: str | Path, verbose: bool = False, tiny: bool = False,
              n_test: int = N_TEST, task: str = TASK) -> dict:
    """Train one arm with one seed for `budget` env steps into out/ARM_sSEED; returns its row (the test success,
    the env steps spent, the training seconds). Curriculum arms leave a run folder (runs.train_run); PPO arms
    their actor's tensors in actor.pt and run.json (arm, start, PPOConfig, the env's record, code and versions).
    tiny: the tiny presets (tests). task: one of registry.MAZES."""
    _maze_task(task)
    if arm not in ARMS:
        raise ValueError(f"arm must be one of {sorted(ARMS)}; got {arm!r}")
    folder = Path(out) / f"{arm}_s{seed}"
    t0 = time.perf_counter()
    if arm.startswith("ppo"):
        start = arm.split("-")[1]
        cfg = registry.ppo_config(task, tiny)
        hist, agent = plain_ppo.train(cfg, lambda: gym.make(registry.TASKS[task], start=start), seed, budget,
                                      verbose=verbose)
        train_s = time.perf_counter() - t0
        folder.mkdir(parents=True, exist_ok=True)
        torch.save({"actor": agent.actor.state_dict()}, folder / "actor.pt")
        probe = gym.make(registry.TASKS[task], start=start)
        info = {"task": task, "method": arm, "start": start, "seed": seed, "budget": budget, "tiny": tiny,
                "ppo": dataclasses.asdict(cfg), "env": provenance.env_record(probe),
                **provenance.training_record(None, 0)}
        probe.close()
        (folder / "run.json").write_text(json.dumps(provenance.plain(info), indent=1))
        policy, chosen, steps = runs.folded_mean(agent.actor), "0", int(hist[-1]["steps"])
    else:
        method = arm
        m = 1 if arm == "rcg" else 4
        its = iterations_for(budget, m, tiny, task)
        n_select = 2 if tiny else N_SELECT
        # eval_every=0: no test episodes during training; judge() plays them once, on the reported policy only
        hist, learners, _ = runs.train_run(task, method, folder, seed=seed, iterations=its, eval_every=0,
                                           eval_episodes=n_select, verbose=verbose, tiny=tiny)
        train_s = time.perf_counter() - t0
        pols = runs.policies(method, [ln.agent for ln in learners])
        # PRCG's best of 4 on the selection episodes, which share none with the test set; one model needs no env
        env = registry.env_fn_for(task)() if runs.needs_selection(method, list(pols)) else None
        try:
            chosen, _ = runs.choose(method, pols, env, n_select)
        finally:
            if env is not None:
                env.close()
        policy = pols[chosen]
        walk = registry.rcg_config(task, tiny).n_visited * m * its
        steps = int(sum(r["env_steps"] for r in hist)) + walk
    row = {"arm": arm, "seed": seed, "policy": chosen, "env_steps": steps, "train_s": round(train_s, 1),
           **judge(policy, n_test, task)}
    (folder / "row.json").write_text(json.dumps(row, indent=1))
    return row


def _r(x: float):
    """A bound rounded for the CSV; none (an empty cell) where the runs are too few for an interval."""
    return "" if x is None or x != x else round(x, 3)


def summarize(rows: list) -> tuple[list, list]:
    """Per arm: IQM and 95% run-level interval of far and uniform success, and seeds solved from the far start
    (Experiment 3, one trial each, Wilson interval); per comparison of COMPARE: the difference with its unpaired
    and paired (same seed) intervals and the word of stats.verdict."""
    by = {a: sorted((r for r in rows if r["arm"] == a), key=lambda r: int(r["seed"])) for a in ARMS}
    arms = []
    for a, rs in by.items():
        if not rs:
            continue
        row = {"arm": a, "label": ARMS[a], "runs": len(rs)}
        for score in ("far", "uniform"):
            x = [float(r[score]) for r in rs]
            m, lo, hi = stats.bootstrap_ci(x)
            note = stats.shown_verdict(lo, hi, len(x)) or ""  # too few runs, or every resample equal: no interval
            if note:
                lo = hi = float("nan")
            row.update({score: round(m, 3), f"{score}_low": _r(lo), f"{score}_high": _r(hi), f"{score}_note": note,
                        f"{score}_runs": " ".join(f"{v:.2f}" for v in x)})
        k = sum(float(r["far_fixed"]) > 0.5 for r in rs)
        lo, hi = stats.wilson(k, len(rs))
        row.update({"far_fixed_solved": k, "far_fixed_low": round(lo, 3), "far_fixed_high": round(hi, 3)})
        arms.append(row)
    diffs = []
    for a, b in COMPARE:
        if not (by[a] and by[b]):
            continue
        for score in ("far", "uniform"):
            xa, xb = [float(r[score]) for r in by[a]], [float(r[score]) for r in by[b]]
            d, lo, hi = stats.diff_ci(xa, xb)
            word, lo, hi = stats.worded(lo, hi, len(xa), len(xb))
            row = {"a": ARMS[a], "b": ARMS[b], "score": score, "runs_a": len(xa), "runs_b": len(xb),
                   "iqm_diff": round(d, 3), "ci_low": _r(lo), "ci_high": _r(hi), "verdict": word,
                   "scores_a": " ".join(f"{v:.2f}" for v in xa), "scores_b": " ".join(f"{v:.2f}" for v in xb)}
            seeds = sorted({int(r["seed"]) for r in by[a]} & {int(r["seed"]) for r in by[b]})
            # paired by construction only where both arms are RCG learners (learner 0 shares its streams)
            if {a, b} <= {"rcg", "prcg"} and len(seeds) == len(xa) == len(xb) >= stats.MIN_PAIRED_RUNS:
                pd, plo, phi = stats.paired_diff_ci(xa, xb)
                row.update({"paired_diff": round(pd, 3), "paired_low": round(plo, 3), "paired_high": round(phi, 3)})
            diffs.append(row)
    return arms, diffs


def sweep(seeds, out: str | Path, budget: int = BUDGET, arms=tuple(ARMS), verbose: bool = True,
          task: str = TASK) -> list:
    """Train every arm with every seed into out/ (a run whose row.json exists is kept, so two processes can share
    the seeds and a stopped sweep goes on). Returns the rows of this call's runs."""
    rows = []
    for seed in seeds:
        for arm in arms:
            done = Path(out) / f"{arm}_s{seed}" / "row.json"
            row = json.loads(done.read_text()) if done.exists() else train_arm(arm, seed, budget, out, task=task)
            rows.append(row)
            if verbose:
                print(f"{arm:12s} seed {seed}: far {row['far']:.2f} (fixed {row['far_fixed']:.0f}) uniform "
                      f"{row['uniform']:.2f}, {row['env_steps']} env steps, {row['train_s']:.0f} s", flush=True)
    return rows


def summarize_folder(out: str | Path, results: str | Path, task: str = TASK) -> tuple[list, list]:
    """Read every run's row.json under out/ and write runs.csv, arms.csv and compare.csv to `results`."""
    rows = [json.loads(p.read_text()) for p in sorted(Path(out).glob("*_s*/row.json"))]
    if not rows:
        raise FileNotFoundError(f"maze: no run with a row.json under {out}")
    rows.sort(key=lambda r: (list(ARMS).index(r["arm"]), int(r["seed"])))
    results = Path(results)
    results.mkdir(parents=True, exist_ok=True)
    arms_rows, diffs = summarize(rows)
    csvio.write_rows(results / "runs.csv", rows)
    csvio.write_rows(results / "arms.csv", arms_rows)
    csvio.write_rows(results / "compare.csv", diffs)
    pools = collect_pools(out)
    if pools:
        np.savez_compressed(results / "pools.npz", **pools)
        good_starts_png(pools, results / "good_starts.png", rows=rows, task=task)
    return arms_rows, diffs


def collect_pools(out: str | Path) -> dict:
    """{"{arm}_s{seed}_xy": (N, 2), "{arm}_s{seed}_found": (N,)}: the good starts of every curriculum run's reported
    model (PRCG: the one chosen on the selection episodes), from its checkpoint."""
    from prcg_minimal.experiments import checkpoints

    pools = {}
    for row_file in sorted(Path(out).glob("*_s*/row.json")):
        row = json.loads(row_file.read_text())
        ck_file = row_file.parent / "checkpoint.pt"
        if row["arm"] not in ("rcg", "prcg") or not ck_file.exists():
            continue
        sd = checkpoints.load_checkpoint(ck_file)["learners"][int(row["policy"])]["pool"]
        key = f"{row['arm']}_s{row['seed']}"
        pools[f"{key}_xy"] = sd["starts"].numpy()[:, :2].astype(np.float32)
        pools[f"{key}_found"] = sd["found"].numpy().astype(np.int32)
    return pools


MAZE_OF = {"pointmaze": "umaze", "maze-park": "medium", "maze-large": "large"}  # task -> envs.pointmaze.MAZES


def draw_maze(ax, task: str = TASK) -> None:
    """A maze's walls (grey), its goal disc (red) and the far test start (black cross), in the point's x, y."""
    import matplotlib.pyplot as plt

    from envs import pointmaze

    maze = MAZE_OF[_maze_task(task)]
    cells, spots = pointmaze.maze_map(maze), pointmaze.layout(maze)
    w, h = len(cells[0]) / 2, len(cells) / 2
    for r, row in enumerate(cells):
        for c, wall in enumerate(row):
            if wall:
                ax.add_patch(plt.Rectangle((c - w, h - 1 - r), 1, 1, color="0.7"))
    ax.add_patch(plt.Circle(spots["goal"], pointmaze.RADIUS, color="red", alpha=0.3))
    ax.plot(*spots["far"], "kx", ms=9, mew=2)
    ax.set_xlim(-w, w), ax.set_ylim(-h, h), ax.set_aspect("equal")


def good_starts_png(pools: dict, png: str | Path, arm: str = "rcg", iterations=(5, 20, 50, None),
                    rows: list | None = None, task: str = TASK) -> Path:
    """Top: the good starts of one curriculum run (the lowest seed of `arm`) found by each of `iterations` (None: the
    end), over the maze, the counterpart of the reverse curriculum paper's maze figure. Bottom: every seed's final
    pool, titled with its success from the far start (rows: the runs' rows, for those titles)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = sorted((k[:-3] for k in pools if k.startswith(f"{arm}_s") and k.endswith("_xy")),
                  key=lambda k: int(k.split("_s")[1]))
    far = {f"{r['arm']}_s{r['seed']}": float(r["far"]) for r in rows or []}
    cols = max(len(iterations), len(keys))
    fig, axes = plt.subplots(2, cols, figsize=(2.6 * cols, 5.6), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    xy, found = pools[f"{keys[0]}_xy"], pools[f"{keys[0]}_found"]
    for ax, it in zip(axes[0], iterations):
        keep = found <= (it if it is not None else found.max())
        ax.set_axis_on(), draw_maze(ax, task)
        ax.scatter(*xy[keep].T, c=found[keep], cmap="viridis", s=3, vmin=0, vmax=max(1, int(found.max())))
        ax.set_title(f"{ARMS[arm]} seed {keys[0].split('_s')[1]}, by iteration {it or int(found.max())}:\n"
                     f"{int(keep.sum())} good starts", fontsize=8)
    for ax, key in zip(axes[1], keys):
        xy, found = pools[f"{key}_xy"], pools[f"{key}_found"]
        ax.set_axis_on(), draw_maze(ax, task)
        ax.scatter(*xy.T, c=found, cmap="viridis", s=3, vmin=0, vmax=max(1, int(found.max())))
        note = f", far start success {far[key]:.2f}" if key in far else ""
        ax.set_title(f"seed {key.split('_s')[1]}: {len(xy)} good starts\n{note.lstrip(', ')}", fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=80)
    plt.close(fig)
    return Path(png)
