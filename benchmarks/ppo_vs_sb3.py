"""Our PPO against Stable-Baselines3 PPO on InvertedPendulum-v5, side by side in one invocation.

Three arms, 3 seeds each, the same step budget (50k), one torch thread each:
  ours         prcg_minimal.plain_ppo.train with PPOConfig() (the paper's settings: 256-256 tanh/linear,
               batch 2056, linear lr decay, observation normalization)
  sb3          SB3 PPO at its defaults (64-64 tanh, n_steps 2048, constant lr, grad clip 0.5)
  sb3-ours     SB3 PPO with our hyperparameters as far as SB3 can express them (256-256, tanh on both
               layers: SB3 has one activation for all layers; n_steps 2056; linear lr; no grad clipping;
               VecNormalize observations clipped to 5, no reward normalization)
The arms run interleaved (seed 0 of each arm, then seed 1, ...) so that a load change on the machine
hits all arms alike. Every 5k steps (ours: at the first iteration boundary past each 5k) the mean-action
policy plays 10 episodes on seeds 10**6 + 1000 * seed + i; evaluation time is excluded from the speed.
Speed is reported per wall second and per CPU second of the training process.

    python benchmarks/ppo_vs_sb3.py [--steps 50000] [--seeds 0 1 2] [--out results/ppo_vs_sb3.csv]
Writes the per-seed table (CSV) and the learning curves (results/ppo_vs_sb3_curves.csv); prints the
table and, last, the ratios ours / SB3.
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from prcg_minimal import plain_ppo, ppo

ENV, EVAL_EVERY, EVAL_EPISODES = "InvertedPendulum-v5", 5000, 10


def run_ours(seed: int, steps: int, env: str = ENV, cfg: ppo.PPOConfig | None = None,
             eval_every: int = EVAL_EVERY) -> dict:
    """plain_ppo.train as it is (cfg: PPOConfig() unless given) on gym.make(env); evaluations every eval_every steps."""
    hist, _ = plain_ppo.train(cfg or ppo.PPOConfig(), lambda: gym.make(env), seed=seed, total_steps=steps,
                        eval_every=eval_every, eval_episodes=EVAL_EPISODES, verbose=False)
    evals = [(r["steps"], r["eval_return"], r["eval_min"]) for r in hist if "eval_return" in r]
    last = hist[-1]
    if evals[-1][0] != last["steps"]:
        raise RuntimeError("the last iteration must be evaluated (total_steps a multiple of eval_every?)")
    return dict(evals=evals, steps=last["steps"], sps=last["steps_per_s"], cpu_sps=last["steps_per_cpu_s"])


def run_sb3(seed: int, steps: int, ours_hparams: bool, env: str = ENV, eval_every: int = EVAL_EVERY) -> dict:
    """SB3's PPO on gym.make(env), at its defaults or (ours_hparams) at ours; evaluations every eval_every steps."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = DummyVecEnv([lambda: gym.make(env)])
    kw = {}
    if ours_hparams:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=5.0)
        kw = dict(n_steps=2056, learning_rate=lambda frac: 3e-4 * frac, max_grad_norm=1e9,
                  policy_kwargs=dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=torch.nn.Tanh))
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **kw)
    eval_env = gym.make(env)

    def evaluate() -> tuple[float, float]:
        rets = []
        for i in range(EVAL_EPISODES):
            obs, _ = eval_env.reset(seed=10**6 + seed * 1000 + i)
            done, total = False, 0.0
            while not done:
                o = venv.normalize_obs(obs) if ours_hparams else obs
                a, _ = model.predict(o, deterministic=True)
                obs, r, term, trunc, _ = eval_env.step(a)
                total, done = total + float(r), term or trunc
            rets.append(total)
        return float(np.mean(rets)), float(np.min(rets))

    class Eval(BaseCallback):
        def __init__(self):
            super().__init__()
            self.evals, self.eval_s, self.eval_cpu = [], 0.0, 0.0

        def _on_step(self) -> bool:
            if self.num_timesteps % eval_every == 0:
                t, c = time.time(), time.process_time()
                self.evals.append((self.num_timesteps, *evaluate()))
                self.eval_s += time.time() - t
                self.eval_cpu += time.process_time() - c
            return True

    cb = Eval()
    t, c = time.time(), time.process_time()
    model.learn(total_timesteps=steps, callback=cb)
    wall, cpu = time.time() - t - cb.eval_s, time.process_time() - c - cb.eval_cpu
    n = model.num_timesteps
    if not cb.evals or cb.evals[-1][0] != n:
        cb.evals.append((n, *evaluate()))
    return dict(evals=cb.evals, steps=n, sps=n / wall, cpu_sps=n / cpu)


def summarize(arm: str, seed: int, res: dict) -> dict:
    hit = [s for s, m, _ in res["evals"] if m >= 1000.0]
    return dict(arm=arm, seed=seed, steps=res["steps"], final_eval_mean=res["evals"][-1][1],
                final_eval_min=res["evals"][-1][2], first_step_1000=hit[0] if hit else "",
                steps_per_s=round(res["sps"], 1), steps_per_cpu_s=round(res["cpu_sps"], 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--out", default="results/ppo_vs_sb3.csv")
    args = ap.parse_args()
    torch.set_num_threads(1)
    arms = {"ours": lambda s: run_ours(s, args.steps), "sb3": lambda s: run_sb3(s, args.steps, False),
            "sb3-ours": lambda s: run_sb3(s, args.steps, True)}
    rows, curves = [], []
    for seed in args.seeds:
        for arm, fn in arms.items():
            res = fn(seed)
            rows.append(summarize(arm, seed, res))
            curves += [dict(arm=arm, seed=seed, steps=s, eval_mean=m, eval_min=mn) for s, m, mn in res["evals"]]
            print(" ".join(f"{k}={v}" for k, v in rows[-1].items()), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for path, table in ((out, rows), (out.with_name(out.stem + "_curves.csv"), curves)):
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(table[0]))
            w.writeheader()
            w.writerows(table)

    def agg(arm, key, fn=np.mean):
        vals = [r[key] for r in rows if r["arm"] == arm and r[key] != ""]
        return fn(vals) if vals else float("nan")

    print(f"\n{'arm':10s} {'final mean':>10s} {'final min':>9s} {'1st step>=1000 (max over seeds)':>31s} "
          f"{'steps/s':>8s} {'steps/cpu-s':>11s}")
    for arm in arms:
        reached = [r["first_step_1000"] for r in rows if r["arm"] == arm]
        first = max(reached) if all(x != "" for x in reached) else "not all seeds"
        print(f"{arm:10s} {agg(arm, 'final_eval_mean'):10.1f} {agg(arm, 'final_eval_min', np.min):9.1f} "
              f"{str(first):>31s} {agg(arm, 'steps_per_s'):8.0f} {agg(arm, 'steps_per_cpu_s'):11.0f}")
    print("\nratios ours / SB3 (means over seeds):")
    for ref in ("sb3", "sb3-ours"):
        print(f"  vs {ref:8s}: final return {agg('ours', 'final_eval_mean') / agg(ref, 'final_eval_mean'):.2f}, "
              f"steps/s {agg('ours', 'steps_per_s') / agg(ref, 'steps_per_s'):.2f}, "
              f"steps/cpu-s {agg('ours', 'steps_per_cpu_s') / agg(ref, 'steps_per_cpu_s'):.2f}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
