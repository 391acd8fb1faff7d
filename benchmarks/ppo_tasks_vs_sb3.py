"""ppo.py against Stable-Baselines3's PPO on tasks neither was tuned for here, at matched settings, run by run.

Dependencies: numpy, torch, gymnasium[mujoco], stable-baselines3 (requirements-bench.txt); prcg_minimal.ppo,
prcg_minimal.experiments.stats, .csvio; benchmarks/ppo_vs_sb3.py (one run of each side).

Where every PPO reaches the task's maximum (InvertedPendulum at 50k steps, benchmarks/ppo_vs_sb3.py), a comparison
cannot tell a good PPO from a subtly broken one. Here three tasks, one of them without early termination:

    InvertedPendulum-v5        terminates when the pole falls; max return 1,000
    InvertedDoublePendulum-v5  terminates when the tip drops; max return about 9,350
    HalfCheetah-v5             never terminates (1,000-step episodes truncated); no maximum

and three arms, each one torch thread, the same env-step budget:

    ours      plain_ppo.train at PPOConfig() (the paper's settings: 256-256 tanh/identity, linear step size decay,
              observation normalization, no gradient clipping, batch 2,056)
    ours-sb3  plain_ppo.train at SB3's PPO defaults as far as PPOConfig expresses them (SB3_SETTINGS: 64-64 tanh/tanh,
              constant step size, gradient clipping 0.5, no observation normalization, batch 2,048)
    sb3       SB3's PPO at its defaults

What `ours-sb3` cannot match, because ppo.py is built otherwise: separate Adam optimizers for actor and critic,
each network's gradient clipped on its own (SB3: one Adam over both, one global norm); Baselines' normc initializer
with output scales 0.01 (actor) and 1 (critic) (SB3: orthogonal, gain sqrt(2) in hidden layers, 0.01 and 1 at the
heads); advantages normalized over the whole batch (SB3: per minibatch); the value loss at weight 1 (SB3: 0.5,
which matters there because one optimizer and one clip see both losses). Both clip actions to the box for the env
and keep the sampled one for the log-probability, bootstrap V at a time-limit truncation, and use 10 epochs of
minibatches of 64, gamma 0.99, lambda 0.95, clip 0.2, no entropy bonus, log-std 0 at the start.

`ours-sb3` against `sb3` is the like-for-like check of the implementation; `ours` against `sb3` shows what the
paper's settings do on a task they were not chosen for. A run's score is the mean return of its last evaluation
(10 episodes of the mean action on seeds 10**6 + 1000 * seed + i, after the last update); the run is the unit:
per task and arm the IQM of the runs with a 95% run-level bootstrap interval (stats.bootstrap_ci), per task the
difference of two arms' IQMs (stats.diff_ci) worded by the project's rule (stats.worded), and the speed in env
steps per CPU-second of the training process (evaluation excluded), which load on a shared machine changes less
than wall time.

    python benchmarks/ppo_tasks_vs_sb3.py [--tasks ...] [--arms ...] [--seeds ...] [--steps 100000]
                                          [--out results/ppo_vs_sb3_tasks] [--summarize-only]

Each run writes OUT/runs/TASK_ARM_sSEED.json as it ends (its score, its evaluations, its speed and the host); a run
whose file exists is kept, so a stopped benchmark goes on and two processes may share the work. The summary reads
every file under OUT/runs/ and writes OUT/runs.csv, OUT/arms.csv and OUT/compare.csv, then prints them.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ppo_vs_sb3 import run_ours, run_sb3  # noqa: E402

from prcg_minimal import ppo  # noqa: E402
from prcg_minimal.experiments import csvio, stats  # noqa: E402

TASKS = ("InvertedPendulum-v5", "InvertedDoublePendulum-v5", "HalfCheetah-v5")
ARMS = ("ours", "ours-sb3", "sb3")
# the seeds of the committed table: 5 per task and arm, 10 where 5 left a comparison open
SEEDS = {"InvertedPendulum-v5": range(5), "InvertedDoublePendulum-v5": range(10), "HalfCheetah-v5": range(10)}
SB3_SETTINGS = ppo.PPOConfig(hidden=(64, 64), activations=("tanh", "tanh"), batch_steps=2048, lr_schedule="constant",
                             max_grad_norm=0.5, obs_norm=False)
COMPARISONS = (("ours-sb3", "sb3"), ("ours", "sb3"), ("ours", "ours-sb3"))
ROOT = Path(__file__).resolve().parents[1]


def one_run(task: str, arm: str, seed: int, steps: int) -> dict:
    """Train one arm on one task with one seed; its row (score, evaluations, speed, host)."""
    every = steps // 4  # four evaluations on the way and the last one: the curve's shape, at a fifth of the cost
    if arm == "ours":
        res = run_ours(seed, steps, env=task, eval_every=every)
    elif arm == "ours-sb3":
        res = run_ours(seed, steps, env=task, cfg=SB3_SETTINGS, eval_every=every)
    elif arm == "sb3":
        res = run_sb3(seed, steps, False, env=task, eval_every=every)
    else:
        raise ValueError(f"arm must be one of {list(ARMS)}; got {arm!r}")
    return dict(task=task, arm=arm, seed=seed, steps=res["steps"], score=res["evals"][-1][1],
                evals=[list(e) for e in res["evals"]], steps_per_s=round(res["sps"], 1),
                steps_per_cpu_s=round(res["cpu_sps"], 1), host=platform.node(), cpus=os.cpu_count())


def run_all(tasks, arms, seeds, steps: int, out: Path) -> None:
    """Every (task, seed, arm) whose row file is missing, seeds outermost and arms interleaved (a change of load
    on the machine hits every arm alike)."""
    (out / "runs").mkdir(parents=True, exist_ok=True)
    for task in tasks:
        for seed in seeds if seeds is not None else SEEDS[task]:
            for arm in arms:
                f = out / "runs" / f"{task}_{arm}_s{seed}.json"
                if f.exists():
                    continue
                t = time.time()
                row = one_run(task, arm, seed, steps)
                f.write_text(json.dumps(row) + "\n")
                print(f"{task:26s} {arm:9s} seed {seed}: score {row['score']:8.1f}, {row['steps_per_cpu_s']:6.0f} "
                      f"steps/cpu-s, {time.time() - t:5.0f} s", flush=True)


def summarize(out: Path) -> tuple[list, list]:
    """(arms rows, comparison rows) from every row file under out/runs/; writes runs.csv, arms.csv, compare.csv."""
    rows = [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]
    if not rows:
        raise SystemExit(f"ppo_tasks_vs_sb3: no run under {out / 'runs'}")
    by = {}
    for r in rows:
        by.setdefault((r["task"], r["arm"]), []).append(r)
    arms_rows, diffs = [], []
    for task in [t for t in TASKS if any(k[0] == t for k in by)]:
        for arm in [a for a in ARMS if (task, a) in by]:
            rs = sorted(by[(task, arm)], key=lambda r: r["seed"])
            scores = [r["score"] for r in rs]
            m, lo, hi = stats.bootstrap_ci(scores)
            arms_rows.append(dict(task=task, arm=arm, runs=len(rs), iqm=round(m, 1), low=round(lo, 1),
                                  high=round(hi, 1), min=round(min(scores), 1), max=round(max(scores), 1),
                                  steps_per_cpu_s=round(float(np.median([r["steps_per_cpu_s"] for r in rs])), 0)))
        for a, b in COMPARISONS:
            if (task, a) not in by or (task, b) not in by:
                continue
            xa, xb = [r["score"] for r in by[(task, a)]], [r["score"] for r in by[(task, b)]]
            d, lo, hi = stats.diff_ci(xa, xb)
            word, slo, shi = stats.worded(lo, hi, len(xa), len(xb))
            speed = (np.median([r["steps_per_cpu_s"] for r in by[(task, a)]])
                     / np.median([r["steps_per_cpu_s"] for r in by[(task, b)]]))
            diffs.append(dict(task=task, a=a, b=b, runs_a=len(xa), runs_b=len(xb), diff=round(d, 1),
                              low="" if slo is None else round(slo, 1), high="" if shi is None else round(shi, 1),
                              verdict=word, speed_ratio=round(float(speed), 2)))
    flat = [{k: v for k, v in r.items() if k != "evals"} for r in rows]
    csvio.write_rows(out / "runs.csv", flat)
    csvio.write_rows(out / "arms.csv", arms_rows)
    if diffs:
        csvio.write_rows(out / "compare.csv", diffs)
    return arms_rows, diffs


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    ap.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS))
    ap.add_argument("--seeds", type=int, nargs="+", default=None,
                    help="default: the committed table's (SEEDS: 5 per task and arm, 10 on the double pendulum "
                         "and the cheetah)")
    ap.add_argument("--steps", type=int, default=100_000, help="env steps per run (rounded up to whole batches)")
    ap.add_argument("--out", default=str(ROOT / "results" / "ppo_vs_sb3_tasks"))
    ap.add_argument("--summarize-only", action="store_true", help="train nothing; summarize the row files")
    args = ap.parse_args(argv)
    if args.steps < 4 * 2056:
        raise SystemExit(f"--steps must be at least {4 * 2056} (four evaluations of whole batches); got {args.steps}")
    torch.set_num_threads(1)
    out = Path(args.out)
    if not args.summarize_only:
        run_all(args.tasks, args.arms, args.seeds, args.steps, out)
    arms_rows, diffs = summarize(out)
    print(f"\n{'task':26s} {'arm':9s} runs  IQM final return [95% interval]   min / max   steps/cpu-s")
    for r in arms_rows:
        print(f"{r['task']:26s} {r['arm']:9s} {r['runs']:4d}  {r['iqm']:8.1f} [{r['low']:8.1f}, {r['high']:8.1f}]  "
              f"{r['min']:7.1f} / {r['max']:7.1f}  {r['steps_per_cpu_s']:6.0f}")
    print()
    for d in diffs:
        span = f"[{d['low']:+.1f}, {d['high']:+.1f}]" if d["low"] != "" else ""
        print(f"{d['task']:26s} {d['a']} - {d['b']}: {d['diff']:+.1f} {span} {d['verdict']}; "
              f"speed {d['a']} / {d['b']} {d['speed_ratio']:.2f}x per CPU-second")
    print(f"host {platform.node()}, {os.cpu_count()} CPUs; wrote {out}")


if __name__ == "__main__":
    main()
