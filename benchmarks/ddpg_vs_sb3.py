"""Our DDPG (prcg_minimal.ddpg_ai, Baselines-2018 defaults) against Stable-Baselines3 DDPG (its defaults).

InvertedPendulum-v5, the same env-step budget, 3 seeds, one torch thread, run one after the other, interleaved.
Both are scored the same way every 2000 env steps: the deterministic policy's mean return over 10
episodes on the evaluation seeds of ddpg_ai (EVAL_SEED0 + i). Env steps per second count training
only (rollout + updates), not evaluation. Ratios (ours / SB3) come last. Saves results/ddpg_vs_sb3.csv.

    ours        DDPGConfig() defaults: OpenAI Baselines 2018 (what the paper used), 0.5 updates per env step
    sb3         stable_baselines3.DDPG("MlpPolicy") defaults: 400-300 nets, 1 update per env step, no noise,
                learning_starts=100 uniform-random steps
    ours_sb3hp  DDPGConfig.sb3(): our code with SB3's lr, update ratio, batch, tau, exploration (none),
                100 random warmup steps and no observation normalization, on our 64-64 layer-norm nets,
                10 env steps then 10 updates. The run that matches SB3's final return.
    Ablations (--impls): DDPGConfig.sb3() with one change back: ours_sb3hp_nowarm (no random warmup),
    ours_sb3hp_obsnorm (Baselines' observation normalization), ours_sb3hp_chunk100 (100 steps, 100 updates).
    Before the warmup was found, ours_sb3hp was all three at once and failed 2 of 3 seeds.
    In the CSV's ablation rows the warmup matters most (without it 2 of 3 seeds stall below 500); the
    normalization and the 100-step chunks cost stability after learning (lower last3_return), not the final.

    nice .venv/bin/python benchmarks/ddpg_vs_sb3.py [--steps 20000] [--seeds 3] [--impls ours,sb3,ours_sb3hp]
    (--reuse keeps the CSV's rows of the impls not named in --impls)
"""
from __future__ import annotations

import argparse
import csv
import functools
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from prcg_minimal.ddpg_ai import EVAL_SEED0, DDPGConfig, train

ENV, EVERY = "InvertedPendulum-v5", 2000
KEYS = ["final_return", "last3_return", "best_return", "steps_per_s", "train_s"]
OUT = Path(__file__).resolve().parents[1] / "results" / "ddpg_vs_sb3.csv"


def ours(seed: int, steps: int, make=DDPGConfig) -> tuple[list[float], float]:
    cfg = make(env_id=ENV, method="ddpg", seed=seed, epochs=steps // EVERY)  # 1 epoch = 2000 steps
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--impls", default="ours,sb3,ours_sb3hp")
    ap.add_argument("--reuse", action="store_true", help="keep the CSV's rows of impls not run now")
    args = ap.parse_args()
    torch.set_num_threads(1)
    sb3hp = lambda **kw: (lambda s, n: ours(s, n, functools.partial(DDPGConfig.sb3, **kw)))
    fns = {"ours": ours, "sb3": sb3, "ours_sb3hp": sb3hp(), "ours_sb3hp_nowarm": sb3hp(warmup_steps=0),
           "ours_sb3hp_obsnorm": sb3hp(normalize_obs=True),
           "ours_sb3hp_chunk100": sb3hp(cycles=20, rollout_steps=100, train_steps=100)}
    run = args.impls.split(",")
    rows = []
    if args.reuse and OUT.exists():
        with open(OUT) as f:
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
    ratios = {n: {k: means[n][k] / means["sb3"][k] if means["sb3"][k] else float("nan") for k in KEYS}
              for n in names if n != "sb3"}
    for n, ratio in ratios.items():
        rows.append({"impl": f"ratio_{n}_over_sb3", "seed": "", "steps": args.steps, **ratio, "curve": ""})
    OUT.parent.mkdir(exist_ok=True)
    with open(OUT, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for n in names:
        print(n, {k: round(v, 1) for k, v in means[n].items()})
    for n, ratio in ratios.items():
        print(f"ratios {n}/sb3:", {k: round(v, 2) for k, v in ratio.items()})


if __name__ == "__main__":
    main()
