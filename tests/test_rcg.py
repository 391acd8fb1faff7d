"""RCG: the start filter on a synthetic table, per-start returns, the pool, SampleNearby, one iteration."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from envs.point_env import PointEnv
from prcg_minimal import ppo, rcg


def point_env():
    return gym.wrappers.TimeLimit(PointEnv(), max_episode_steps=10)


def test_filter_keeps_strictly_inside_the_band_and_drops_unevaluated():
    starts = np.arange(7, dtype=float)[:, None]
    returns = np.array([np.nan, 0.93, 0.94, 0.96, 0.5, 0.955, 1.0])
    kept = rcg.select_starts(starts, returns, 0.93, 0.96)
    assert kept[:, 0].tolist() == [2.0, 5.0]


def test_returns_per_start_averages_each_starts_episodes():
    b = ppo.Batch(obs=torch.zeros(4, 1), actions=torch.zeros(4, 1), logp=torch.zeros(4),
                  rewards=torch.tensor([0.0, 1.0, 0.0, 1.0]), terminated=torch.tensor([False, True, False, True]),
                  ends=torch.tensor([False, True, False, True]), next_obs=torch.zeros(4, 1),
                  values=torch.zeros(4), next_values=torch.zeros(4),
                  ep_t0=[0, 2], ep_len=[2, 2], ep_start=[2, 2], ep_complete=[True, True])
    mc = rcg.returns_per_start(b, 3, gamma=0.9, lam=0.95, monte_carlo=True)
    assert np.isnan(mc[0]) and np.isnan(mc[1]) and mc[2] == pytest.approx(0.9)
    # With V = 0 everywhere and lambda = 1 the lambda-return is the Monte Carlo return.
    lam1 = rcg.returns_per_start(b, 3, gamma=0.9, lam=1.0)
    assert lam1[2] == pytest.approx(0.9)


def test_pool_skips_near_duplicates_and_remembers_the_iteration():
    pool = rcg.StartPool(2, decimals=3)
    assert pool.add(np.array([[0.1, 0.2], [0.1, 0.2000001]]), 1) == 1
    assert pool.add(np.array([[0.1, 0.2], [0.5, 0.5]]), 4) == 1
    assert len(pool) == 2 and pool.found.tolist() == [1, 4]
    other = rcg.StartPool(2, decimals=3)
    other.load_state_dict(pool.state_dict())
    assert other.add(np.array([[0.5, 0.5]]), 9) == 0  # the dedup keys are rebuilt on load
    assert pool.sample(5, np.random.default_rng(0)).shape == (5, 2)


def test_sample_nearby_returns_exactly_n_new_feasible_nearby_states():
    env, cfg = PointEnv(), rcg.RCGConfig.tiny(n_new=37, n_visited=300, horizon=5)
    env.reset(seed=0)
    seeds = np.array([[0.6, -0.3], [0.5, 0.6]])
    out = rcg.sample_nearby(env, seeds, cfg, np.random.default_rng(0))
    assert out.shape == (37, 2)
    assert all(env.is_feasible(s) for s in out)
    # a walk of 5 steps moves at most 5 * max_step per axis from its seed
    reach = cfg.horizon * env.cfg.max_step + 1e-9
    assert all(np.min(np.max(np.abs(seeds - s), axis=1)) <= reach for s in out)
    assert len(np.unique(out, axis=0)) == 37  # drawn without replacement from distinct visited states


def test_one_learner_iteration_grows_the_pool_from_the_goal():
    ln = rcg.RCGLearner(point_env, ppo.PPOConfig.tiny(batch_steps=200), rcg.RCGConfig.tiny(r_min=0.0, r_max=1.0),
                        np.random.SeedSequence(0))
    assert len(ln.pool) == len(PointEnv().goal_starts()) and set(ln.pool.found.tolist()) == {0}
    row = ln.collect(1)
    assert row["steps"] == 200 and ln.batch.ends[-1]  # exactly batch_steps; the last episode cut
    # with the band (0, 1) every evaluated start with a positive return below 1 is kept
    assert row["good"] > 0 and row["pool"] == len(ln.pool) and (ln.pool.found == 1).sum() == row["added"]
    stats = ln.update(1.0)
    assert "approx_kl" in stats and ln.batch is None


def _two_iterations(rcg_cfg, ppo_cfg, seed=3):
    ln = rcg.RCGLearner(point_env, ppo_cfg, rcg_cfg, np.random.SeedSequence(seed))
    rows = []
    for it in (1, 2):
        rows.append(ln.collect(it))
        ln.update(1.0)
    return [{k: v for k, v in r.items() if not k.endswith("_s")} for r in rows]  # the timings differ


def test_the_start_estimates_lambda_defaults_to_ppos():
    """start_lam None is PPO's lambda: the same run as before, number for number; naming PPO's lambda is the same."""
    ppo_cfg = ppo.PPOConfig.tiny(batch_steps=200)
    base = _two_iterations(rcg.RCGConfig.tiny(r_min=0.0, r_max=1.0), ppo_cfg)
    named = _two_iterations(rcg.RCGConfig.tiny(r_min=0.0, r_max=1.0, start_lam=ppo_cfg.lam), ppo_cfg)
    assert "good_frac_ppo_lam" not in base[0] and [r.pop("good_frac_ppo_lam") for r in named] == \
        [r["good_frac"] for r in base]
    assert named == base


def test_start_lambda_zero_is_the_first_reward_plus_the_discounted_next_value():
    ppo_cfg = ppo.PPOConfig.tiny(batch_steps=200)
    cfg = rcg.RCGConfig.tiny(start_lam=0.0, r_min=0.05, r_max=0.95)
    ln = rcg.RCGLearner(point_env, ppo_cfg, cfg, np.random.SeedSequence(6))  # a seed where the counts differ
    row = ln.collect(1)
    b = ln.batch
    kept = [rcg.returns_per_start(b, max(b.ep_start) + 1, ppo_cfg.gamma, lam) for lam in (0.0, ppo_cfg.lam)]
    kept = [int(np.sum((r > cfg.r_min) & (r < cfg.r_max))) for r in kept]
    assert row["good"] == kept[0] != kept[1]  # the filter read the lambda-0 estimate
    t0 = np.asarray(b.ep_t0)
    want = b.rewards.numpy()[t0] + ppo_cfg.gamma * b.next_values.numpy()[t0]  # next_values is 0 past a termination
    np.testing.assert_allclose(ppo.episode_returns_at_t0(b, ppo_cfg.gamma, 0.0), want, rtol=1e-5, atol=1e-6)
    lam_ppo = ppo.episode_returns_at_t0(b, ppo_cfg.gamma, ppo_cfg.lam)
    assert not np.allclose(lam_ppo, want)  # PPO's lambda weighs the episode's later rewards in: another estimate


@pytest.mark.parametrize("kw, match", [
    ({"r_min": 0.96, "r_max": 0.93}, r"RCGConfig.r_min must be < r_max = 0.93"),
    ({"r_min": 0.5, "r_max": 0.5}, r"RCGConfig.r_min must be < r_max"),
    ({"n_new": 0}, r"RCGConfig.n_new must be >= 1"),
    ({"n_old": -1}, r"RCGConfig.n_old must be >= 0"),
    ({"n_visited": 10, "n_new": 20}, r"RCGConfig.n_visited must be >= n_new = 20"),
    ({"sigma": 0.0}, r"RCGConfig.sigma must be > 0"),
    ({"return_estimate": "td"}, r"RCGConfig.return_estimate must be 'critic' or 'mc'"),
    ({"start_lam": -0.1}, r"RCGConfig.start_lam must be None or in \[0, 1\]; got -0.1"),
    ({"r_min": -1.0, "r_max": 0.0}, r"RCGConfig.r_min must be in \[0, r_max\) and r_max <= 1 \(R is a discounted "
                                    r"success probability; r_max = 0.0\); got -1.0"),
    ({"r_min": 0.5, "r_max": 1.5}, r"RCGConfig.r_min must be in \[0, r_max\) and r_max <= 1"),
    ({"start_lam": 1.5}, r"RCGConfig.start_lam must be None or in \[0, 1\]; got 1.5"),
])
def test_bad_rcg_config_raises(kw, match):
    with pytest.raises(ValueError, match=match):
        rcg.RCGConfig(**kw)


def test_returns_per_start_refuses_a_batch_without_critic_values():
    """The trap: without ppo.evaluate_values every lambda-return is NaN and the filter silently keeps nothing."""
    b = ppo.Batch(obs=torch.zeros(2, 1), actions=torch.zeros(2, 1), logp=torch.zeros(2), rewards=torch.zeros(2),
                  terminated=torch.tensor([False, True]), ends=torch.tensor([False, True]), next_obs=torch.zeros(2, 1),
                  ep_t0=[0], ep_len=[2], ep_start=[0], ep_complete=[True])
    with pytest.raises(ValueError, match=r"returns_per_start: the batch has no critic values; call "
                                         r"ppo.evaluate_values\(critic, batch\) first"):
        rcg.returns_per_start(b, 1, gamma=0.99, lam=0.95)
    assert rcg.returns_per_start(b, 1, gamma=0.99, lam=0.95, monte_carlo=True).tolist() == [0.0]


class _Line(gym.Env):
    """x' = clip(x + 0.2 a, -1, 1); success (reward 1, terminated) where |x'| < radius; the goal start x = 0; a
    feasibility rule of the test's choosing: the smallest task on which each kind of stalled curriculum is built."""

    def __init__(self, feasible=lambda s: True, radius=0.05):
        self.radius = radius
        self.observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
        self.action_space = gym.spaces.Box(-1, 1, (1,), np.float32)
        self.x, self.feasible = 0.0, feasible

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.x = float(options["start"][0]) if options and "start" in options else 0.0
        return np.array([self.x], np.float32), {}

    def step(self, action):
        self.x = float(np.clip(self.x + 0.2 * float(np.asarray(action).reshape(-1)[0]), -1, 1))
        win = abs(self.x) < self.radius
        return np.array([self.x], np.float32), float(win), win, False, {"is_success": win}

    def get_start(self):
        return np.array([self.x])

    def goal_starts(self):
        return np.array([[0.0]])

    def is_feasible(self, s):
        return bool(self.feasible(s))


def _stall_warnings(iterations=6, feasible=lambda s: True, radius=0.05, **kw):
    cfg = rcg.RCGConfig.tiny(stall_iterations=2, **kw)
    ln = rcg.RCGLearner(lambda: gym.wrappers.TimeLimit(_Line(feasible, radius), 10),
                        ppo.PPOConfig.tiny(batch_steps=128), cfg, np.random.SeedSequence(0))
    with pytest.warns(RuntimeWarning) as caught:
        for it in range(1, iterations + 1):
            ln.collect(it)
            ln.update(1.0)
    return [str(w.message) for w in caught if str(w.message).startswith("RCG: no new start")]  # m = 1: unnamed


@pytest.mark.parametrize("kw, feasible, says", [
    # a success region of radius 0.5 against steps of sd 0.02: every walk from the goal ends at its first step
    (dict(walk_through_success=False, sigma=0.1, radius=0.5), None, "walks ended at their first step"),
    # the feasible states all lie in the success region, which the walks pass through and leave
    (dict(sigma=1.0, radius=0.5), lambda s: abs(s[0]) < 0.1, "walk states were infeasible")])
def test_a_stalled_curriculum_says_why(kw, feasible, says):
    msgs = _stall_warnings(feasible=feasible or (lambda s: True), **kw)
    assert msgs and says in msgs[0], msgs


@pytest.mark.parametrize("returns, episodes, says", [
    ([0.99] * 9 + [0.5], None, "90% of the candidate starts scored R >= R_max = 0.96 (too easy"),
    ([0.2] * 10, None, "100% of the candidate starts scored R <= R_min = 0.93 (too hard"),
    ([0.99] * 10, {"n": 50, "successes": 50, "instant": 48}, "48 of 50 episodes succeeded at their first step"),
    ([0.0] * 10, {"n": 40, "successes": 0, "instant": 0}, "none of 40 episodes from the goal's neighbourhood"),
    ([0.99] * 10, {"n": 50, "successes": 50, "instant": 10}, "(too easy"),  # they took steps: the band's call
    ([0.0] * 10, {"n": 40, "successes": 3, "instant": 0}, "(too hard")])
def test_the_stall_reason_names_the_predicate_where_it_is_the_likely_cause(returns, episodes, says):
    cfg = rcg.RCGConfig(**rcg.PAPER_FILTER)
    assert says in rcg.stall_reason(np.array(returns), cfg, None, episodes)


def test_an_always_true_predicate_stalls_with_the_predicate_named_and_the_learner_too():
    import warnings

    from prcg_minimal import swap

    class Everywhere(_Line):
        def step(self, action):
            obs, _, _, trunc, _ = super().step(action)
            return obs, 1.0, True, trunc, {"is_success": True}

    cfg = swap.PRCGConfig(m=2, K=1, iterations=4, strategy="none")
    env_fn = lambda: gym.wrappers.TimeLimit(Everywhere(), 10)  # noqa: E731
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        swap.train(cfg, env_fn, 0, rcg.RCGConfig.tiny(stall_iterations=2), ppo.PPOConfig.tiny(batch_steps=128))
    msgs = [str(w.message) for w in caught if "no new start" in str(w.message)]
    assert {m.split(":")[0] for m in msgs} == {"RCG learner 0", "RCG learner 1"}, msgs
    assert all("or the success predicate (is_success) holds almost everywhere" in m for m in msgs), msgs


def test_a_growing_curriculum_warns_nothing():
    ln = rcg.RCGLearner(lambda: gym.wrappers.TimeLimit(_Line(), 10), ppo.PPOConfig.tiny(batch_steps=128),
                        rcg.RCGConfig.tiny(stall_iterations=2), np.random.SeedSequence(0))
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for it in range(1, 4):
            row = ln.collect(it)
            ln.update(1.0)
            assert row["added"] > 0


def test_sample_nearby_refuses_a_task_whose_walks_are_never_feasible():
    cfg = rcg.RCGConfig.tiny()
    with pytest.raises(RuntimeError, match=r"SampleNearby: \d+ walk steps found only 0 feasible states of the 200"):
        rcg.sample_nearby(_Line(lambda s: False), np.array([[0.0]]), cfg, np.random.default_rng(0))


def test_walk_noise_scales_with_the_action_box():
    wide = gym.spaces.Box(-3.0, 3.0, (2,), np.float32)
    np.testing.assert_allclose(rcg.walk_scale(wide, 0.3), [0.9, 0.9], rtol=1e-12)
    unit = gym.spaces.Box(-1.0, 1.0, (7,), np.float32)
    assert (rcg.walk_scale(unit, 0.3) == 0.3).all()  # exactly: the KUKA tasks' walks are unchanged
