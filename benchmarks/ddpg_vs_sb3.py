"""Our DDPG (prcg_minimal.ddpg_ai) against Stable-Baselines3 DDPG: speed like for like, and returns.

Speed (default; writes results/ddpg_vs_sb3.csv). InvertedPendulum-v5, one torch thread, training only.
Both sides get the same network (--sizes: hidden widths, H-H on both sides; SB3 via net_arch) and the same
work per env step: ours runs SB3_WORK below (SB3's batch 256, learning rates and tau, one gradient step per
env step), SB3 runs with learning_starts=0 as ours has no warm-up, so the step and update counts match. What
still differs is the architecture detail: our nets have layer norm and our critic takes the action at its
second layer (Baselines 2018); SB3's has neither, and ours normalizes observations.

    m = 1   ours DDPG (one model)                     vs  one SB3 DDPG model
    m = 4   ours P-DDPG-AI(4, 20): 4 models in one    vs  4 SB3 DDPG models trained one after another
            process, one batched network pass               (seeds 0..3), the same sizes
    score   total env steps per CPU-second = m * steps per model / training CPU time (process time, one
            thread; evaluation excluded). CPU time, because a shared machine's wall clock measures the
            other jobs as much as ours; the wall-second rate is reported beside it.

Every (size, m) pair runs interleaved, ours then SB3, --reps times, so both sides see the same load;
ratios (ours / SB3) are of the mean rates over the reps.

Returns (--returns; writes results/ddpg_ai/vs_sb3_returns.csv): final returns at 20k env steps, 3 seeds,
evaluated every 2000 steps on ddpg_ai's evaluation seeds, each side at its own defaults:
    ours        DDPGConfig(): OpenAI Baselines 2018 (what the paper used), 64-64, 0.5 updates per env step
    sb3         stable_baselines3.DDPG("MlpPolicy"): 400-300 nets, 1 update per env step, no noise,
                learning_starts=100 uniform-random steps
Its steps_per_s column compares unequal networks and update ratios: it is not a speed comparison.

    nice -n 19 .venv/bin/python benchmarks/ddpg_vs_sb3.py [--steps 400] [--reps 2] [--sizes 64,256]
    nice -n 19 .venv/bin/python benchmarks/ddpg_vs_sb3.py --returns [--steps 20000] [--seeds 3]
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from prcg_minimal import ddpg_ai
from prcg_minimal.ddpg_ai import EVAL_SEED0, DDPGConfig, train

ENV, EVERY = "InvertedPendulum-v5", 2000
KEYS = ["final_return", "last3_return", "best_return", "steps_per_s", "train_s"]
ROOT = Path(__file__).resolve().parents[1]
OUT_SPEED = ROOT / "results" / "ddpg_vs_sb3.csv"
OUT_RETURNS = ROOT / "results" / "ddpg_ai" / "vs_sb3_returns.csv"
M = 4  # P-DDPG-AI's models (PRCG Sec. 5.2)
# Stable-Baselines3 2.x DDPG's work per env step (sb3 ddpg/ddpg.py, td3/td3.py): both lr 1e-3, batch 256, tau
# 0.005, one update per env step (here 10 steps then 10 updates), no exploration noise, no critic L2.
SB3_WORK = {"actor_lr": 1e-3, "critic_lr": 1e-3, "batch_size": 256, "tau": 0.005, "param_noise_std": 0.0,
            "critic_l2": 0.0, "cycles": 200, "rollout_steps": 10, "train_steps": 10}


# ---- speed, like for like ----
def ours_speed(size: int, m: int, steps: int) -> tuple[int, float, float]:
    """(total env steps, training CPU seconds, training wall seconds) of our DDPG (m = 1) or P-DDPG-AI
    (m models) at SB3's work per env step. The end-of-epoch evaluation is timed apart and left out."""
    method = "ddpg" if m == 1 else "p-ddpg-ai"
    cfg = DDPGConfig(**{**SB3_WORK, "cycles": steps // SB3_WORK["rollout_steps"]}, env_id=ENV, method=method,
                     n_models=m, hidden=size, epochs=1, n_eval_episodes=1, n_select_episodes=1)
    spent, real = [0.0, 0.0], ddpg_ai.evaluate

    def timed_evaluate(agent, c):
        c0, t0 = time.process_time(), time.perf_counter()
        out = real(agent, c)
        spent[0], spent[1] = spent[0] + time.process_time() - c0, spent[1] + time.perf_counter() - t0
        return out

    ddpg_ai.evaluate = timed_evaluate  # train() looks evaluate up in its module at call time
    try:
        c0, t0 = time.process_time(), time.perf_counter()
        train(cfg)
        cpu, wall = time.process_time() - c0 - spent[0], time.perf_counter() - t0 - spent[1]
    finally:
        ddpg_ai.evaluate = real
    return cfg.cycles * cfg.rollout_steps * m, cpu, wall


def sb3_speed(size: int, m: int, steps: int) -> tuple[int, float, float]:
    """(total env steps, CPU seconds, wall seconds) of m SB3 DDPG models (defaults but net_arch and
    learning_starts) in turn."""
    from stable_baselines3 import DDPG

    cpu = wall = 0.0
    for seed in range(m):
        model = DDPG("MlpPolicy", gym.make(ENV), seed=seed, device="cpu", verbose=0, learning_starts=0,
                     policy_kwargs={"net_arch": [size, size]})
        c0, t0 = time.process_time(), time.perf_counter()
        model.learn(total_timesteps=steps)
        cpu, wall = cpu + time.process_time() - c0, wall + time.perf_counter() - t0
    return steps * m, cpu, wall


def speed_main(args):
    sizes = [int(v) for v in args.sizes.split(",")]
    for fn in (ours_speed, sb3_speed):  # untimed warm-up: first calls pay for lazy imports and allocator growth
        fn(sizes[0], M, 120)
    rows = []
    for rep in range(args.reps):  # interleaved, ours then SB3, so both see the same load on a shared machine
        for size in sizes:
            for m in (1, M):
                for impl, fn in (("ours", ours_speed), ("sb3", sb3_speed)):
                    n, cpu, wall = fn(size, m, args.steps)
                    row = {"kind": "run", "impl": impl, "size": f"{size}-{size}", "models": m, "rep": rep,
                           "env_steps": n, "cpu_s": cpu, "wall_s": wall, "steps_per_cpu_s": n / cpu,
                           "steps_per_wall_s": n / wall, "vs": "", "ratio_cpu": "", "ratio_wall": ""}
                    rows.append(row)
                    print({k: round(v, 1) if isinstance(v, float) else v for k, v in row.items()}, flush=True)
                    _write(OUT_SPEED, rows)  # after every run: on a starved machine a partial table survives
    mean, mean_wall = {}, {}
    for key in sorted({(r["impl"], r["size"], r["models"]) for r in rows}):
        sel = [r for r in rows if (r["impl"], r["size"], r["models"]) == key]
        mean[key] = float(np.mean([r["steps_per_cpu_s"] for r in sel]))
        mean_wall[key] = float(np.mean([r["steps_per_wall_s"] for r in sel]))
        rows.append({"kind": "mean", "impl": key[0], "size": key[1], "models": key[2], "rep": "",
                     "env_steps": sel[0]["env_steps"], "cpu_s": float(np.mean([r["cpu_s"] for r in sel])),
                     "wall_s": float(np.mean([r["wall_s"] for r in sel])), "steps_per_cpu_s": mean[key],
                     "steps_per_wall_s": mean_wall[key], "vs": "", "ratio_cpu": "", "ratio_wall": ""})
    lines = []
    for size in (f"{h}-{h}" for h in sizes):
        for m in (1, M):
            k_ours, k_sb3 = ("ours", size, m), ("sb3", size, m)
            r, r_wall = mean[k_ours] / mean[k_sb3], mean_wall[k_ours] / mean_wall[k_sb3]
            who = "P-DDPG-AI, 4 models in one process" if m > 1 else "DDPG, 1 model"
            theirs = f"{m} SB3 DDPG models one after another" if m > 1 else "1 SB3 DDPG model"
            lines.append(f"{size}: ours ({who}) / SB3 ({theirs}): {r:.2f}x total env steps per "
                         f"CPU-second ({mean[k_ours]:.1f} vs {mean[k_sb3]:.1f}); {r_wall:.2f}x per wall second")
            rows.append({"kind": "ratio", "impl": "ours/sb3", "size": size, "models": m, "rep": "",
                         "env_steps": "", "cpu_s": "", "wall_s": "", "steps_per_cpu_s": "", "steps_per_wall_s": "",
                         "vs": f"sb3 {size}", "ratio_cpu": r, "ratio_wall": r_wall})
    _write(OUT_SPEED, rows)
    print(f"InvertedPendulum-v5, {args.steps} env steps per model, one torch thread, {args.reps} interleaved reps. "
          "The machine was shared with other jobs: the CPU-second rate (process time, one thread) is the score; "
          "wall-second rates depend on the load and are not comparable across invocations")
    print("\n".join(lines))


def _write(path: Path, rows: list[dict]):
    path.parent.mkdir(exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


# ---- returns ----
def ours(seed: int, steps: int) -> tuple[list[float], float]:
    cfg = DDPGConfig(env_id=ENV, method="ddpg", seed=seed, epochs=steps // EVERY)  # 1 epoch = 2000 steps
    h = train(cfg)
    train_s = sum(EVERY / r["steps_per_s"] for r in h)
    return [r["eval_return"] for r in h], train_s


def sb3(seed: int, steps: int) -> tuple[list[float], float]:
    from stable_baselines3 import DDPG
    from stable_baselines3.common.callbacks import BaseCallback

    class Eval(BaseCallback):
        def __init__(self):
            super().__init__()
            self.returns, self.eval_s = [], 0.0

        def _on_step(self) -> bool:
            if self.num_timesteps % EVERY == 0:
                t0, ret = time.perf_counter(), []
                env = gym.make(ENV)
                for i in range(10):
                    o, _ = env.reset(seed=EVAL_SEED0 + i)
                    done, total = False, 0.0
                    while not done:
                        o, r, te, tr, _ = env.step(self.model.predict(o, deterministic=True)[0])
                        total, done = total + r, te or tr
                    ret.append(total)
                self.returns.append(float(np.mean(ret)))
                self.eval_s += time.perf_counter() - t0
            return True

    cb = Eval()
    model = DDPG("MlpPolicy", gym.make(ENV), seed=seed, device="cpu", verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=cb)
    return cb.returns, time.perf_counter() - t0 - cb.eval_s


def returns_main(args):
    fns = {"ours": ours, "sb3": sb3}
    run = args.impls.split(",")
    rows = []
    if args.reuse and OUT_RETURNS.exists():
        with open(OUT_RETURNS) as f:
            rows = [{k: (float(v) if k in KEYS else v) for k, v in r.items()} for r in csv.DictReader(f)
                    if r["impl"] in fns and r["impl"] not in run]
    for seed in range(args.seeds):  # interleaved, so all see the same load on this shared machine
        for name in run:
            curve, train_s = fns[name](seed, args.steps)
            row = {"impl": name, "seed": seed, "steps": args.steps, "final_return": curve[-1],
                   "last3_return": float(np.mean(curve[-3:])), "best_return": max(curve),
                   "steps_per_s": args.steps / train_s, "train_s": train_s,
                   "curve": " ".join(f"{c:.0f}" for c in curve)}
            rows.append(row)
            print({k: round(v, 1) if isinstance(v, float) else v for k, v in row.items()}, flush=True)
    names = [n for n in fns if any(r["impl"] == n for r in rows)]
    means = {n: {k: float(np.mean([r[k] for r in rows if r["impl"] == n])) for k in KEYS} for n in names}
    for n in names:
        rows.append({"impl": f"{n}_mean", "seed": "", "steps": args.steps, **means[n], "curve": ""})
    _write(OUT_RETURNS, rows)
    for n in names:
        print(n, {k: round(v, 1) for k, v in means[n].items() if k != "steps_per_s"})


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--returns", action="store_true", help="the return comparison instead of the speed one")
    ap.add_argument("--steps", type=int, default=None, help="env steps per model (speed 400, returns 20000)")
    ap.add_argument("--reps", type=int, default=2, help="speed: interleaved repetitions")
    ap.add_argument("--sizes", default="64,256", help="speed: hidden widths H (H-H nets), the same on both sides")
    ap.add_argument("--seeds", type=int, default=3, help="returns: seeds")
    ap.add_argument("--impls", default="ours,sb3", help="returns: implementations")
    ap.add_argument("--reuse", action="store_true", help="returns: keep the CSV's rows of impls not run now")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.returns:
        args.steps = args.steps or 20_000
        returns_main(args)
    else:
        args.steps = args.steps or 400
        speed_main(args)


if __name__ == "__main__":
    main()
