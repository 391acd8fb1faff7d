"""Plain PPO on a Gymnasium env, as Baselines ppo1 trains it: one env, an episode continued across
batches.

Project dependencies: prcg_minimal.ppo (copy ppo.py beside this file; the import falls back to
`ppo`).

    for iteration = 1 .. ceil(total_steps / batch_steps):
        batch <- collect(agent, env, batch_steps)    (the episode continues; the batch end cuts it)
        ppo.ppo_update([agent], [batch], cfg)        (steps 2-5 of ppo.py, one model)
        lr decays linearly to 0 over the run; evaluate the mean action every eval_every steps

PRCG's models never train this way (their episodes begin at chosen starts:
lanes.collect_from_starts); this is the PPO the project holds against Stable-Baselines3
(benchmarks/ppo_vs_sb3.py, notebook 01).
"""
from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

if __package__:  # imported from the package
    from prcg_minimal import ppo
else:  # a copy beside its dependencies: their copies, even where the package is installed
    import ppo


@dataclass
class Cursor:
    """Where the env stands between two collect calls (plain PPO continues an episode across
    iterations)."""

    obs: np.ndarray   # the current observation
    ret: float = 0.0  # undiscounted return of the running episode so far


def collect(agent: ppo.Agent, env, n_steps: int, rng: np.random.Generator,
            cursor: Cursor | None = None, seed=None) -> tuple[ppo.Batch, Cursor]:
    """Plain PPO's rollout: the actor in `env` for exactly n_steps; the batch end cuts the last
    episode, which the next call continues. -> (batch, cursor). cursor: where the previous call left
    the env; None resets first, with `seed`. rng draws the action noise. (RCG's episodes from given
    starts: lanes.collect_from_starts.)
    """
    low, high = env.action_space.low, env.action_space.high
    policy, std = ppo.numpy_policy(agent.actor), agent.actor.log_std.detach().exp().numpy()
    if cursor is None:
        cursor = Cursor(env.reset(seed=seed)[0])
    # steps: (obs, action, reward, terminated, next obs) per row
    steps, ends, episodes, t0 = [], [], [], 0
    for t in range(1, n_steps + 1):
        o = np.asarray(cursor.obs, dtype=np.float32)
        a = policy(o) + std * rng.standard_normal(std.shape).astype(np.float32)
        # Trap: the log-prob is of the unclipped sample a; only the env sees the clipped action.
        obs2, r, term, trunc, info = env.step(np.clip(a, low, high))
        steps.append((o, a, float(r), bool(term), np.asarray(obs2, dtype=np.float32)))
        cursor.ret += float(r)
        ends.append(bool(term or trunc or t == n_steps))
        if ends[-1]:  # (t0, length, return, success, complete); the next episode starts at row t
            success = bool(info.get("is_success", False))
            episodes.append((t0, t - t0, cursor.ret, success, bool(term or trunc)))
            t0 = t
        if term or trunc:
            obs2, cursor.ret = env.reset()[0], 0.0
        cursor.obs = obs2
    # A cut episode continues in the next call as a new, bootstrapped segment; cursor.ret carries
    # its return so far, so that the completed episode's ep_return is the whole episode's.
    obs_l, act_l, rew_l, term_l, next_l = zip(*steps)
    ep_t0, ep_len, ep_return, ep_success, ep_complete = (list(x) for x in zip(*episodes))
    cut = np.zeros(n_steps, dtype=bool)
    cut[-1] = not ep_complete[-1]
    batch = ppo.batch_of(agent, np.stack(obs_l), np.stack(act_l), np.array(rew_l), np.array(term_l),
                         np.array(ends), np.stack(next_l), cut, ep_t0=ep_t0, ep_len=ep_len,
                         ep_return=ep_return, ep_success=ep_success, ep_start=[-1] * len(ep_t0),
                         ep_complete=ep_complete)
    return batch, cursor


def evaluate_policy(agent: ppo.Agent, env, n_episodes: int, seed: int) -> list:
    """Undiscounted returns of the deterministic (mean-action) policy over n_episodes."""
    policy, low, high = ppo.numpy_policy(agent.actor), env.action_space.low, env.action_space.high
    out = []
    for i in range(n_episodes):
        obs, done, total = env.reset(seed=seed + i)[0], False, 0.0
        while not done:
            action = np.clip(policy(np.asarray(obs, np.float32)), low, high)
            obs, r, term, trunc, _ = env.step(action)
            total, done = total + float(r), term or trunc
        out.append(total)
    return out


def train(cfg: ppo.PPOConfig, env_fn, seed: int, total_steps: int, eval_every: int = 0,
          eval_episodes: int = 10, out_dir: str | Path | None = None,
          verbose: bool = True) -> tuple[list, ppo.Agent]:
    """Plain PPO for total_steps env steps. Returns (history: one dict per iteration, the trained
    Agent).

    env_fn() -> a Gymnasium env (called twice: training and evaluation). Evaluation, every
    eval_every steps (0: never), uses seeds 10**6 + seed * 1000 + i, disjoint from training. With
    out_dir, writes config.json, progress.csv (one row per iteration) and checkpoint.pt (tensors
    only) there.
    """
    gen, rng = torch.Generator().manual_seed(seed), np.random.default_rng(seed)
    env, eval_env = env_fn(), env_fn()
    agent = ppo.make_agent(env.observation_space.shape[0], env.action_space.shape[0], cfg, gen)
    n_iter = max(1, math.ceil(total_steps / cfg.batch_steps))
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.json").write_text(json.dumps({"ppo": asdict(cfg), "seed": seed,
                                                     "total_steps": total_steps}, indent=1))
    history, recent, cursor, steps, next_eval = [], [], None, 0, eval_every
    train_s, train_cpu = 0.0, 0.0
    for it in range(1, n_iter + 1):
        t0, c0 = time.time(), time.process_time()
        batch, cursor = collect(agent, env, cfg.batch_steps, rng, cursor=cursor,
                                seed=seed if it == 1 else None)
        frac = 1.0 - (it - 1) / n_iter if cfg.lr_schedule == "linear" else 1.0
        t1 = time.time()
        row = {"iteration": it, **ppo.ppo_update([agent], [batch], cfg, [gen], frac)[0]}
        steps += batch.obs.shape[0]
        recent = (recent + [r for r, ok in zip(batch.ep_return, batch.ep_complete) if ok])[-20:]
        # training time only (not the evaluation below); CPU time too, which load disturbs less
        train_s, train_cpu = train_s + time.time() - t0, train_cpu + time.process_time() - c0
        row.update(steps=steps, train_return=float(np.mean(recent)) if recent else float("nan"),
                   collect_s=t1 - t0, update_s=time.time() - t1, steps_per_s=steps / train_s,
                   steps_per_cpu_s=steps / train_cpu)
        if eval_every and steps >= next_eval:
            rets = evaluate_policy(agent, eval_env, eval_episodes, 10**6 + seed * 1000)
            row.update(eval_return=float(np.mean(rets)), eval_min=float(np.min(rets)))
            while next_eval <= steps:
                next_eval += eval_every
        history.append(row)
        if verbose:
            print(f"it {it:4d}/{n_iter} steps {steps:7d} return {row['train_return']:7.1f} eval "
                  f"{row.get('eval_return', float('nan')):7.1f} kl {row['approx_kl']:.4f} "
                  f"clip {row['clip_frac']:.2f} {row['steps_per_s']:.0f} steps/s", flush=True)
        if out is not None:
            write_progress(out / "progress.csv", history)
    if out is not None:
        torch.save({"agent": agent.state_dict(), "config": asdict(cfg), "steps": steps},
                   out / "checkpoint.pt")
    env.close(), eval_env.close()
    return history, agent


def write_progress(path: Path, history: list) -> None:
    """All logged keys as CSV columns (rows missing a key get an empty cell)."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for row in history for k in row)))
        w.writeheader()
        w.writerows(history)
