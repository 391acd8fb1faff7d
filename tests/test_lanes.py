"""The lanes of lanes.py: RCG's walks and rollouts, many side by side, against the one-lane loop.

Oracle checks where the result can be read off (episode layout; one lane is the one-at-a-time loop, draw for draw),
and distributional parity where the order of random draws differs: a batch_step env's many lanes against the same
env stepped one lane at a time through step(), on the point task and the kinematic grasp (whose cube is drawn anew
at every episode): the same SampleNearby start distribution, success rates per start and episode lengths. Each parity
check is also run on a deliberately broken batch_step, which it must reject: a test that cannot fail proves nothing.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from toy_envs import CounterEnv, LineEnv

from prcg_minimal import lanes, ppo, rcg
from prcg_minimal.experiments import registry, runs


def one_lane(env):
    """The same env without its batch_step: Lanes then steps it through step(), one lane."""
    env.unwrapped.batched = False
    return env


def test_sample_nearby_counts_and_reach():
    env, cfg = LineEnv(), rcg.RCGConfig.tiny(n_new=50, n_visited=400, horizon=8)
    seeds = np.array([[0.5], [-0.7]])
    out = rcg.sample_nearby(env, seeds, cfg, np.random.default_rng(0))
    assert lanes.Lanes(env).batched and out.shape == (50, 1)
    assert np.all(np.min(np.abs(out - seeds.T), axis=1) <= 8 * 0.2 + 1e-9)  # within T_B steps of a seed


def _walks_one_at_a_time(env, starts, cfg, rng):
    """Procedure 1 written as the one-env loop (the reference one lane must equal draw for draw)."""
    space, visited = env.action_space, []
    while len(visited) < cfg.n_visited:
        env.reset(options={"start": starts[rng.integers(len(starts), size=1)[0]]})
        for _ in range(cfg.horizon):
            a = np.clip(rng.normal(0.0, rcg.walk_scale(space, cfg.sigma), size=(1, *space.shape)), space.low,
                        space.high)
            _, _, term, _, info = env.step(a[0].astype(space.dtype))
            visited.append(env.get_start())
            if (term and not (cfg.walk_through_success and info["is_success"])) or len(visited) >= cfg.n_visited:
                break
    visited = np.stack(visited)
    return visited[rng.choice(len(visited), size=cfg.n_new, replace=False)]


@pytest.mark.parametrize("through", [True, False])
def test_one_lane_walks_are_the_one_at_a_time_loop(through):
    cfg = rcg.RCGConfig.tiny(n_new=60, n_visited=300, horizon=12, sigma=0.3, walk_through_success=through)
    seeds = np.array([[0.3], [-0.2]])
    ref = _walks_one_at_a_time(LineEnv(), seeds, cfg, np.random.default_rng(4))
    out = rcg.sample_nearby(one_lane(LineEnv()), seeds, cfg, np.random.default_rng(4))
    np.testing.assert_array_equal(out, ref)
    many = rcg.sample_nearby(LineEnv(), seeds, cfg, np.random.default_rng(4))  # many lanes: other draws
    assert not np.array_equal(many, ref)


def test_collect_from_starts_builds_exact_contiguous_episodes():
    cfg = ppo.PPOConfig.tiny()
    agent = ppo.make_agent(1, 1, cfg, torch.Generator().manual_seed(0))
    starts = np.array([[0.9], [-0.3], [0.2]])
    for env in (LineEnv(), one_lane(LineEnv())):
        b = lanes.collect_from_starts(agent, gym.wrappers.TimeLimit(env, 10), 300, np.random.default_rng(0), starts)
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


@pytest.mark.parametrize("batched", [True, False])
def test_every_complete_episode_end_is_worth_zero_at_the_time_limit_as_horizon(batched):
    """With bootstrap_truncation=False (every PRCG run) V(s_T) is 0 at terminations and at the time
    limit, and only the episode the batch end cuts is bootstrapped, from its own last observation:
    the flags are bool masks (integer flags index rows 0 and 1 instead, and the next episode's
    first value leaks into the last step of every episode)."""
    env = gym.make(registry.TASKS["key"], fidelity="kinematic")
    if not batched:
        one_lane(env)
    agent = ppo.make_agent(19, 7, ppo.PPOConfig.tiny(), torch.Generator().manual_seed(0))
    starts = np.asarray(env.unwrapped.goal_starts())
    for seed in range(3):
        b = lanes.collect_from_starts(agent, env, 301, np.random.default_rng(seed), starts)
        assert {b.terminated.dtype, b.ends.dtype, b.cut.dtype} == {torch.bool}
        ppo.evaluate_values(agent.critic, b, bootstrap_truncation=False)
        done = b.ends & ~b.cut
        assert b.terminated.any() and (done & ~b.terminated).any()  # both kinds of ending occur
        assert torch.all(b.next_values[done] == 0)
        assert torch.equal(b.next_values[~b.ends], b.values[1:][~b.ends[:-1]])
        if b.cut.any():
            torch.testing.assert_close(b.next_values[b.cut], agent.critic(b.next_obs[b.cut]).detach())
    with pytest.raises(TypeError, match="term, ends and cut must be bool"):
        ppo.batch_of(agent, b.obs, b.actions, b.rewards, b.terminated, b.ends, b.next_obs, b.cut.long())


def test_collect_from_starts_records_each_episodes_start():
    cfg = ppo.PPOConfig.tiny()
    agent = ppo.make_agent(1, 1, cfg, torch.Generator().manual_seed(0))
    starts = np.array([[0.0], [3.0], [4.0]])
    b = lanes.collect_from_starts(agent, CounterEnv(limit=5), 30, np.random.default_rng(0), starts)  # one lane
    assert b.obs.shape[0] == 30 and b.ends[-1]
    for t0, n, k, done in zip(b.ep_t0, b.ep_len, b.ep_start, b.ep_complete):
        assert b.obs[t0, 0].item() == starts[k, 0] and (n == 5 - starts[k, 0] if done else n <= 5 - starts[k, 0])
    assert all(b.ep_complete[:-1]) and set(b.ep_start) == {0, 1, 2}


def test_a_wave_stops_each_lane_at_the_budget():
    """budget_left: lane i may step while filled + the steps of lanes 0..i stay under the budget."""
    assert lanes.budget_left(0, np.array([3, 3, 3]), 7).tolist() == [True, True, False]
    assert lanes.budget_left(5, np.array([1, 0, 0]), 7).tolist() == [True, True, True]
    assert lanes.budget_left(6, np.array([1, 0]), 7).tolist() == [False, False]
    assert lanes.wave_size(100, 0, 0.0, 10, np.inf) == 10           # none done yet: all as long as T_max
    assert lanes.wave_size(100, 4, 2.0, 10, np.inf) == 50           # at the mean length so far
    assert lanes.wave_size(100, 4, 2.0, 10, 1) == 1                 # one lane: one at a time


def test_the_learner_is_deterministic():
    env_fn = lambda: gym.wrappers.TimeLimit(LineEnv(), max_episode_steps=10)  # noqa: E731
    rows = []
    for _ in range(2):
        ln = rcg.RCGLearner(env_fn, ppo.PPOConfig.tiny(batch_steps=200), rcg.RCGConfig.tiny(),
                            np.random.SeedSequence(3))
        r = ln.collect(1)
        ln.update(1.0)
        rows.append({k: v for k, v in r.items() if not k.endswith("_s")})
        assert r["steps"] == 200
    assert rows[0] == rows[1]


def test_walks_record_the_state_where_they_terminate_and_stop_there():
    env, cfg = LineEnv(), rcg.RCGConfig.tiny(n_new=200, n_visited=400, horizon=8, sigma=0.3)
    out = rcg.sample_nearby(env, np.array([[0.06]]), cfg, np.random.default_rng(1))
    assert np.any(np.abs(out) < 0.05)  # goal (terminal) states are kept: they are valid starts


# ---------------------------------------------------------------------------------------------------
# Distributional parity: many lanes against one lane, and against a broken batch_step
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


def _same_lengths(a: np.ndarray, b: np.ndarray, alpha: float = 1e-4) -> bool:
    """Two samples of episode lengths: the two-sample Kolmogorov-Smirnov statistic under its large-sample
    critical value at `alpha` (lengths are mostly at the time limit, so a mean and a std say little)."""
    x = np.union1d(a, b)
    cdf = lambda v: np.searchsorted(np.sort(v), x, side="right") / len(v)  # noqa: E731
    critical = np.sqrt(-np.log(alpha / 2) / 2 * (len(a) + len(b)) / (len(a) * len(b)))
    return bool(np.abs(cdf(a) - cdf(b)).max() <= critical)


class HalfStepEnv:
    """A broken batch_step: it moves half as far as step() does (step() is left intact)."""

    def __init__(self, env, t_max: int | None = None):
        self._env, self._max_episode_steps = env, t_max  # the time limit lanes.time_limit reads

    def __getattr__(self, name):
        return getattr(self._env, name)

    @property
    def unwrapped(self):  # what Lanes steps: this, not the env inside
        return self

    def batch_step(self, starts, actions):
        return self._env.batch_step(starts, 0.5 * actions)


class KeptCubeEnv(HalfStepEnv):
    """A broken draw for the grasp: walks and episodes keep the cube their start carries (no redraw)."""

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
def test_many_lanes_draw_the_one_lane_start_distribution(task, broken):
    env, base, seeds = _task(task)
    cfg = rcg.RCGConfig(n_new=1500, n_visited=3000, horizon=10, sigma=0.3, **rcg.PAPER_FILTER)  # as the figures
    fast = rcg.sample_nearby(base, seeds, cfg, np.random.default_rng(2))
    bad = rcg.sample_nearby(broken(base), seeds, cfg, np.random.default_rng(2))
    plain = rcg.sample_nearby(one_lane(base), seeds, cfg, np.random.default_rng(1))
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
def test_many_lanes_give_the_one_lane_success_rates_and_lengths_per_start(task, broken):
    env, base, starts = _task(task)
    if task == "point":  # starts a few steps out, where success is neither certain nor impossible
        starts = np.array([[0.2, -0.6], [0.6, -0.1], [0.3, -0.3]])
    agent = _policy_agent(env.observation_space.shape[0], env.action_space.shape[0], 0)
    n = 12000
    fast = lanes.collect_from_starts(agent, env, n, np.random.default_rng(2), starts)
    bad = lanes.collect_from_starts(agent, broken(base, t_max=10), n, np.random.default_rng(2), starts)
    plain = lanes.collect_from_starts(agent, one_lane(env), n, np.random.default_rng(1), starts)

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
    lens = lambda b: np.array(b.ep_len)[np.array(b.ep_complete)]  # noqa: E731
    assert _same_lengths(lens(plain), lens(fast))
    # ... a check that sees the bias it guards against where it is gross: three in four of the longest episodes
    # dropped (joining the episodes in the order they end drops the long ones); at about 1,200 episodes (point) a
    # shift of the length CDF under about 0.09 passes, so this is a coarse check, the rates above the fine one
    longest = lens(plain) == lens(plain).max()
    drop = np.flatnonzero(longest)[np.arange(longest.sum()) % 4 != 0]
    assert not _same_lengths(lens(plain), np.delete(lens(plain), drop))
    env.close()


def test_walks_pass_through_a_success_only_where_the_config_says():
    # from the middle of LineEnv's success region (|x| < 0.05) every first step of sigma 0.1 lands inside it
    seeds = np.array([[0.0]])
    kw = dict(n_new=200, n_visited=800, horizon=20, sigma=0.1)
    for env in (LineEnv(), one_lane(LineEnv())):
        stopped = rcg.sample_nearby(env, seeds, rcg.RCGConfig.tiny(walk_through_success=False, **kw),
                                    np.random.default_rng(0))
        through = rcg.sample_nearby(env, seeds, rcg.RCGConfig.tiny(walk_through_success=True, **kw),
                                    np.random.default_rng(0))
        # stopping at the first success, only the rare walk whose first step leaves the region gets out
        assert np.mean(np.abs(stopped) > 0.05) < 0.15
        assert np.mean(np.abs(through) > 0.05) > 0.25  # passing through, walks leave it and come back


def test_a_wrapped_mujoco_task_batched_is_its_copies_draw_for_draw():
    """A MuJoCo task wrapped by envs/start_state.py with is_terminal steps its lanes in mujoco.rollout; with as
    many copies as the largest wave, the copies path runs the same waves, so walks and rollouts are equal number
    for number (the physics of one rollout step is the physics of one step())."""
    from envs.start_state import StartStateEnv

    def make(batched):
        base = gym.make("InvertedPendulum-v5").unwrapped
        more = {"is_terminal": lambda env: abs(env.state()[1]) > 0.2} if batched else {}
        return gym.wrappers.TimeLimit(StartStateEnv(base, goal_states=[np.zeros(4)], is_success=lambda e: abs(
            e.state()[1]) < 0.05, **more), max_episode_steps=20)

    cfg = rcg.RCGConfig.tiny(n_new=40, n_visited=120, horizon=15, r_min=0.1, r_max=0.9)
    batched, copies = make(True), [make(False) for _ in range(48)]  # more than any wave here
    assert lanes.Lanes(batched).batched and lanes.Lanes(copies).capacity == 48
    seeds = np.zeros((1, 4))
    walks = rcg.sample_nearby(batched.unwrapped, seeds, cfg, np.random.default_rng(5))
    ref = rcg.sample_nearby([c.unwrapped for c in copies], seeds, cfg, np.random.default_rng(5))
    np.testing.assert_allclose(walks, ref, rtol=1e-12, atol=1e-12)
    agent = ppo.make_agent(4, 1, ppo.PPOConfig.tiny(), torch.Generator().manual_seed(0))
    b = lanes.collect_from_starts(agent, batched, 100, np.random.default_rng(6), walks)
    r = lanes.collect_from_starts(agent, copies, 100, np.random.default_rng(6), walks)
    np.testing.assert_allclose(b.obs.numpy(), r.obs.numpy(), rtol=1e-6, atol=1e-6)
    assert (b.ep_len, b.ep_success, b.ep_start) == (r.ep_len, r.ep_success, r.ep_start)
    assert len(b.ep_len) > 5 and 0 < sum(b.ep_success) < len(b.ep_len)  # episodes of both outcomes
