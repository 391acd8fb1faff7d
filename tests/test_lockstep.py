"""The lockstep fast path (fast/lockstep.py) against the plain path of rcg.py and ppo.py.

Exact checks where the fast path's bookkeeping can be read off (episode layout), and distributional parity where
the order of random draws differs: the same SampleNearby start distribution and the same success rates from the
same starts, on the point task and the kinematic grasp (whose cube is drawn anew at every episode). Each parity
check is also run on a deliberately broken fast path, which it must reject: a test that cannot fail proves nothing.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from toy_envs import LineEnv

from prcg_minimal import ppo, rcg
from prcg_minimal.experiments import registry, runs
from prcg_minimal.fast import lockstep
from prcg_minimal.fast.folded import folded_mean


def test_lockstep_sample_nearby_counts_and_reach():
    env, cfg = LineEnv(), rcg.RCGConfig.tiny(n_new=50, n_visited=400, horizon=8)
    seeds = np.array([[0.5], [-0.7]])
    out = lockstep.sample_nearby_lockstep(env, seeds, cfg, np.random.default_rng(0))
    assert lockstep.supports(env) and out.shape == (50, 1)
    assert np.all(np.min(np.abs(out - seeds.T), axis=1) <= 8 * 0.2 + 1e-9)  # within T_B steps of a seed


def test_collect_lockstep_builds_exact_contiguous_episodes():
    cfg = ppo.PPOConfig.tiny()
    agent = ppo.make_agent(1, 1, cfg, torch.Generator().manual_seed(0))
    starts = np.array([[0.9], [-0.3], [0.2]])
    b = lockstep.collect_lockstep(agent, LineEnv(), 300, np.random.default_rng(0), starts, t_max=10, lanes=16)
    assert b.obs.shape == (300, 1) and b.ends[-1] and sum(b.ep_len) == 300
    for t0, n, k, ok in zip(b.ep_t0, b.ep_len, b.ep_start, b.ep_complete):
        assert b.obs[t0, 0].item() == np.float32(starts[k, 0])            # episode e starts at its start
        assert b.ends[t0:t0 + n].tolist() == [False] * (n - 1) + [True]
        torch.testing.assert_close(b.obs[t0 + 1:t0 + n], b.next_obs[t0:t0 + n - 1])  # contiguous in time
        if ok and not b.terminated[t0 + n - 1]:
            assert n == 10                                              # truncated exactly at T_max
    assert b.terminated.sum() == (b.rewards == 1).sum() > 0
    # only the last episode may be cut, and exactly when it is incomplete
    assert b.cut.tolist() == [False] * 299 + [not b.ep_complete[-1]] and all(b.ep_complete[:-1])


def test_lockstep_learner_is_deterministic_and_the_plain_learner_is_the_default():
    env_fn = lambda: gym.wrappers.TimeLimit(LineEnv(), max_episode_steps=10)  # noqa: E731
    rows = []
    for _ in range(2):
        ln = lockstep.LockstepLearner(env_fn, ppo.PPOConfig.tiny(batch_steps=200), rcg.RCGConfig.tiny(),
                                      np.random.SeedSequence(3))
        ln.lanes = 8
        r = ln.collect(1)
        ln.update(1.0)
        rows.append({k: v for k, v in r.items() if not k.endswith("_s")})
        assert r["steps"] == 200
    assert rows[0] == rows[1]
    assert type(rcg.RCGLearner(env_fn, ppo.PPOConfig.tiny(), rcg.RCGConfig.tiny(), np.random.SeedSequence(3))
                ).sample_nearby is rcg.RCGLearner.sample_nearby


def test_walks_record_the_state_where_they_terminate_and_stop_there():
    env, cfg = LineEnv(), rcg.RCGConfig.tiny(n_new=200, n_visited=400, horizon=8, sigma=0.3)
    out = lockstep.sample_nearby_lockstep(env, np.array([[0.06]]), cfg, np.random.default_rng(1))
    assert np.any(np.abs(out) < 0.05)  # goal (terminal) states are kept: they are valid starts


# ---------------------------------------------------------------------------------------------------
# Distributional parity: plain against lockstep, and against a broken lockstep
# ---------------------------------------------------------------------------------------------------
def _same_distribution(a: np.ndarray, b: np.ndarray, z: float = 5.0, floor: float = 0.01) -> bool:
    """Per coordinate, means within z standard errors (plus `floor` of the pooled std) and stds within 15%."""
    sa, sb = a.std(0), b.std(0)
    se = np.sqrt(sa ** 2 / len(a) + sb ** 2 / len(b))
    pooled = np.sqrt((sa ** 2 + sb ** 2) / 2) + 1e-12
    means_ok = np.abs(a.mean(0) - b.mean(0)) <= z * se + floor * pooled
    stds_ok = np.abs(sa - sb) <= 0.15 * pooled + 1e-9
    return bool(np.all(means_ok & stds_ok))


def _same_rate(a: np.ndarray, b: np.ndarray, z: float = 5.0) -> bool:
    """Two success rates (arrays of 0/1) within z standard errors of their difference (plus 0.01)."""
    pa, pb = a.mean(), b.mean()
    se = np.sqrt(pa * (1 - pa) / len(a) + pb * (1 - pb) / len(b))
    return bool(abs(pa - pb) <= z * se + 0.01)


class HalfStepEnv:
    """A broken fast path: batch_step moves half as far as step() does (the plain path is left intact)."""

    def __init__(self, env):
        self._env = env

    def __getattr__(self, name):
        return getattr(self._env, name)

    def batch_step(self, starts, actions):
        return self._env.batch_step(starts, 0.5 * actions)


class KeptCubeEnv(HalfStepEnv):
    """A broken fast path for the grasp: walks and episodes keep the cube their start carries (no redraw)."""

    random_object = True

    def batch_step(self, starts, actions):
        return self._env.batch_step(starts, actions)

    def draw_objects(self, starts, rng):
        return starts


def _nearby_features(task: str, starts: np.ndarray) -> np.ndarray:
    """What SampleNearby's output is judged by: the point's position, or the grasp gripper's position and the
    cube's offset from the goal cube (its draw is part of the start distribution)."""
    if task == "point":
        return starts
    return np.concatenate([runs.start_positions(task, starts), starts[:, 7:9]], axis=1)


def _task(task: str):
    """(wrapped env, its unwrapped env, its goal starts (G, d))."""
    env = registry.env_fn_for(task)()
    env.unwrapped.reset(seed=0)
    return env, env.unwrapped, np.asarray(env.unwrapped.goal_starts(), np.float64)


@pytest.mark.parametrize("task, broken", [("point", HalfStepEnv), ("grasp", KeptCubeEnv)])
def test_lockstep_sample_nearby_draws_the_plain_start_distribution(task, broken):
    env, base, seeds = _task(task)
    cfg = rcg.RCGConfig(n_new=1500, n_visited=3000, horizon=10, sigma=0.3, **rcg.PAPER_FILTER)  # as the figures
    plain = rcg.sample_nearby(base, seeds, cfg, np.random.default_rng(1))
    fast = lockstep.sample_nearby_lockstep(base, seeds, cfg, np.random.default_rng(2))
    bad = lockstep.sample_nearby_lockstep(broken(base), seeds, cfg, np.random.default_rng(2))
    f_plain, f_fast, f_bad = (_nearby_features(task, s) for s in (plain, fast, bad))
    assert _same_distribution(f_plain, f_fast), (f_plain.mean(0), f_fast.mean(0), f_plain.std(0), f_fast.std(0))
    assert not _same_distribution(f_plain, f_bad)
    env.close()


def _policy_agent(obs_dim: int, act_dim: int, seed: int) -> ppo.Agent:
    agent = ppo.make_agent(obs_dim, act_dim, ppo.PPOConfig(), torch.Generator().manual_seed(seed))
    with torch.no_grad():
        agent.actor.log_std.fill_(-1.0)  # a narrower policy than at initialization: successes depend on the mean
    return agent


@pytest.mark.parametrize("task, broken", [("point", HalfStepEnv), ("grasp", KeptCubeEnv)])
def test_lockstep_rollouts_give_the_plain_success_rates_and_returns_per_start(task, broken):
    env, base, starts = _task(task)
    if task == "point":  # starts a few steps out, where success is neither certain nor impossible
        starts = np.array([[0.2, -0.6], [0.6, -0.1], [0.3, -0.3]])
    agent = _policy_agent(env.observation_space.shape[0], env.action_space.shape[0], 0)
    n = 12000
    plain, _ = ppo.collect(agent, env, n, np.random.default_rng(1), starts=starts)
    fast = lockstep.collect_lockstep(agent, base, n, np.random.default_rng(2), starts, t_max=10, lanes=64)
    bad = lockstep.collect_lockstep(agent, broken(base), n, np.random.default_rng(2), starts, t_max=10, lanes=64)

    def per_start(b):  # success of each complete episode, grouped by its start
        ok = np.array(b.ep_complete)
        succ, k = np.array(b.ep_success)[ok], np.array(b.ep_start)[ok]
        return [succ[k == j].astype(float) for j in range(len(starts))]

    p, f, x = per_start(plain), per_start(fast), per_start(bad)
    rates = [(a.mean(), b.mean()) for a, b in zip(p, f)]
    assert all(_same_rate(a, b) for a, b in zip(p, f)), rates
    assert 0.02 < np.concatenate(p).mean() < 0.98  # a rate that can differ at all
    assert _same_rate(np.concatenate(p), np.concatenate(f))
    assert not _same_rate(np.concatenate(p), np.concatenate(x))  # the broken path's rate is told apart
    # the episode lengths follow the same distribution too (returns per start are gamma^(length - 1) on success)
    lens = lambda b: np.array(b.ep_len, float)[np.array(b.ep_complete)][:, None]  # noqa: E731
    assert _same_distribution(lens(plain), lens(fast), floor=0.05)
    env.close()


def test_folded_mean_is_the_actor_mean_and_a_snapshot():
    """fast/folded.py folds the paper's (tanh, identity) actor into two numpy layers: the same mean actions up to
    float rounding, for one observation and for a batch; a later change of the weights leaves it as it was."""
    agent = ppo.make_agent(19, 7, ppo.PPOConfig(), torch.Generator().manual_seed(2))
    agent.actor.norm.update(torch.randn(200, 19) * 3 + 1)
    obs = np.random.default_rng(0).normal(size=(50, 19)).astype(np.float32) * 4
    f = folded_mean(agent.actor)
    ref = agent.actor.mean(torch.as_tensor(obs)).detach().numpy()
    np.testing.assert_allclose(f(obs), ref, rtol=0, atol=1e-5)
    np.testing.assert_allclose(f(obs[0]), ref[0], rtol=0, atol=1e-5)
    with torch.no_grad():
        agent.actor.mu[2].weight.mul_(2.0)  # the identity-activated layer, which the fold merged away
    np.testing.assert_allclose(f(obs), ref, rtol=0, atol=1e-5)
    assert np.abs(folded_mean(agent.actor)(obs) - ref).max() > 1e-3


@pytest.mark.parametrize("walk", [rcg.sample_nearby, lockstep.sample_nearby_lockstep])
def test_walks_pass_through_a_success_only_where_the_config_says(walk):
    # from the middle of LineEnv's success region (|x| < 0.05) every first step of sigma 0.1 lands inside it
    env, seeds = LineEnv(), np.array([[0.0]])
    kw = dict(n_new=200, n_visited=800, horizon=20, sigma=0.1)
    stopped = walk(env, seeds, rcg.RCGConfig.tiny(walk_through_success=False, **kw), np.random.default_rng(0))
    through = walk(env, seeds, rcg.RCGConfig.tiny(walk_through_success=True, **kw), np.random.default_rng(0))
    # stopping at the first success, only the rare walk whose first step leaves the region gets out (|a| > 2.5 sd)
    assert np.mean(np.abs(stopped) > 0.05) < 0.15
    assert np.mean(np.abs(through) > 0.05) > 0.25  # passing through, walks leave it and come back
