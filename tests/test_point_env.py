"""PointEnv: Gymnasium API, the start-state API, determinism, the task's difficulty and bad inputs."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers prcg/Point-v0)
from envs.point_env import PointEnv, PointEnvConfig


def scripted(env: PointEnv, s: np.ndarray) -> np.ndarray:
    """Greedy waypoint policy: the goal if it is in line of sight, else the top of the wall (the gap)."""
    x0, x1, _, y1 = env.cfg.wall
    goal = np.array(env.cfg.goal)
    for target in (goal, np.array([x1 + 0.02, y1 + 0.04]), np.array([x0 - 0.02, y1 + 0.04])):
        v = target - s
        if env._wall_entry(s[0], s[1], v[0], v[1]) is None:
            return (v / max(env.cfg.max_step, np.abs(v).max())).astype(np.float32)
    return np.array([0.0, 1.0], np.float32)  # below the corner's line of sight: go up


def run_episode(env, policy, start, t_max=10):
    env.reset(options={"start": start})
    for t in range(1, t_max + 1):
        term = env.step(policy(env.get_start()))[2]
        if term:
            return t
    return None


def test_check_env_passes():
    check_env(PointEnv(), skip_render_check=True)
    check_env(gym.make("prcg/Point-v0").unwrapped, skip_render_check=True)


def test_registered_time_limit_is_10():
    env = gym.make("prcg/Point-v0")
    env.reset(seed=0, options={"start": [-0.7, -0.7]})
    steps, trunc = 0, False
    while not trunc:
        _, _, term, trunc, _ = env.step(np.zeros(2, np.float32))
        assert not term
        steps += 1
    assert steps == 10


def test_start_round_trip():
    env = PointEnv()
    env.reset(seed=3)
    for _ in range(4):
        env.step(env.action_space.sample())
    s = env.get_start()
    assert s.dtype == np.float64 and s.shape == (env.start_dim,)
    obs_a = env.step(np.array([0.3, -0.2], np.float32))[0]
    s2 = env.get_start()
    obs_b, _ = env.reset(options={"start": s})
    assert np.allclose(obs_b[:2], s, atol=1e-6)
    obs_c = env.step(np.array([0.3, -0.2], np.float32))[0]
    np.testing.assert_allclose(obs_c, obs_a, atol=1e-6)
    np.testing.assert_allclose(env.get_start(), s2, atol=1e-12)


def test_same_seed_same_episode():
    def episode(seed):
        env = PointEnv()
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(10):
            out.append(env.step(env.action_space.sample())[0])
        return np.array(out)

    np.testing.assert_array_equal(episode(5), episode(5))
    assert not np.array_equal(episode(5), episode(6))


def test_goal_starts_succeed_under_zero_action():
    env = PointEnv()
    g = env.goal_starts()
    assert g.ndim == 2 and g.shape[1] == 2 and len(g) >= 1
    for s in g:
        assert env.is_feasible(s)
        _, info = env.reset(options={"start": s})
        assert info["is_success"]
        _, r, term, trunc, info = env.step(np.zeros(2, np.float32))
        assert r == 1.0 and term and not trunc and info["is_success"]


def test_far_start_needs_detour_scripted_succeeds_random_fails():
    env = PointEnv()
    far = env.eval_start("far", False)
    # straight toward the goal is blocked by the wall
    assert env._wall_entry(far[0], far[1], *(np.array(env.cfg.goal) - far)) is not None
    steps = run_episode(env, lambda s: scripted(env, s), far)
    assert steps is not None and 6 <= steps <= 8, steps
    assert 0.93 <= 0.99 ** (steps - 1) <= 0.96  # inside the paper's filter band
    rng = np.random.default_rng(0)
    wins = sum(run_episode(env, lambda s: rng.uniform(-1, 1, 2).astype(np.float32), far) is not None
               for _ in range(500))
    assert wins / 500 < 0.01


def test_eval_start_levels_ordered_by_distance():
    env = PointEnv()
    env.reset(seed=0)
    goal = np.array(env.cfg.goal)
    steps = {lv: run_episode(env, lambda s: scripted(env, s), env.eval_start(lv, False))
             for lv in ("near", "mid", "far")}
    assert steps["near"] < steps["mid"] < steps["far"]
    dists = [np.linalg.norm(env.eval_start(lv, False) - goal) for lv in ("near", "mid", "far")]
    assert dists == sorted(dists)
    rng = np.random.default_rng(1)
    for lv in ("near", "mid", "far"):
        v = [env.eval_start(lv, True, rng) for _ in range(50)]
        assert all(env.is_feasible(s) for s in v)
        assert 0 < np.abs(np.array(v) - env.eval_start(lv, False)).max() <= env.cfg.perturbation
    a = env.eval_start("far", True, np.random.default_rng(7))
    np.testing.assert_array_equal(a, env.eval_start("far", True, np.random.default_rng(7)))
    with pytest.raises(ValueError, match="level must be one of"):
        env.eval_start("farther", False)


def test_set_start_distribution_plain_reset():
    env = PointEnv()
    starts = np.array([[-0.5, 0.5], [0.5, 0.8], [0.9, -0.9]])
    env.set_start_distribution(starts)
    env.reset(seed=0)
    seen = {tuple(env.reset()[0][:2].round(5)) for _ in range(60)}
    assert seen == {tuple(np.float32(r).round(5)) for r in starts}
    env.set_start_distribution(None)
    assert not any(np.allclose(env.reset()[0][:2], r) for r in starts for _ in range(3))
    with pytest.raises(ValueError, match=r"shape \(N >= 1, 2\)"):
        env.set_start_distribution(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="infeasible"):
        env.set_start_distribution([[0.0, 0.0]])


def test_set_start_distribution_vector_autoreset():
    starts = np.array([[-0.8, 0.9], [0.8, 0.9]])

    def make():
        e = gym.make("prcg/Point-v0")
        e.unwrapped.set_start_distribution(starts)
        return e

    venv = gym.vector.SyncVectorEnv([make, make])
    obs, _ = venv.reset(seed=0)
    first = [obs[:, :2].copy()]
    for t in range(40):  # 4 episodes of 10 steps; autoreset (NEXT_STEP) happens on the step after an end
        obs = venv.step(np.zeros((2, 2), np.float32))[0]
        if t % 11 == 10:  # the autoreset step returns the fresh reset observation
            first.append(obs[:, :2].copy())
    assert len(first) >= 3
    for o in first:
        for row in o:
            assert any(np.allclose(row, s, atol=1e-6) for s in starts)
    venv.close()


def test_bad_starts_and_actions():
    env = PointEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"start must have shape \(2,\)"):
        env.reset(options={"start": [0.1, 0.2, 0.3]})
    with pytest.raises(ValueError, match="start must be finite"):
        env.reset(options={"start": [np.nan, 0.2]})
    with pytest.raises(ValueError, match="infeasible"):
        env.reset(options={"start": [0.0, -0.5]})  # inside the wall
    with pytest.raises(ValueError, match="infeasible"):
        env.reset(options={"start": [1.5, 0.0]})  # outside the world
    assert not env.is_feasible([0.0, -0.5]) and env.is_feasible([0.0, 0.7])
    with pytest.raises(ValueError, match=r"action must have shape \(2,\)"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array([np.inf, 0.0]))
    with pytest.raises(ValueError, match="max_step must be in"):
        PointEnvConfig(max_step=0.0)


def test_steps_never_leave_feasible_set():
    env = PointEnv()
    rng = np.random.default_rng(0)
    env.reset(seed=0, options={"start": [-0.1, 0.0]})  # next to the wall
    for _ in range(3000):
        env.step(rng.uniform(-1.5, 1.5, 2))
        assert env.is_feasible(env.get_start())
    env.reset(options={"start": [-0.3, -0.5]})
    env.step(np.array([1.0, 0.0]))  # straight into the wall: stops before it
    s = env.get_start()
    assert s[1] == -0.5 and -0.05 - 1e-5 < s[0] < -0.05


def test_render_shape():
    env = PointEnv(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    img = env.render()
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8


def test_batch_step_matches_step_loop():
    """Parity: the vectorized batch_step (prcg_minimal/lanes.py) against step() state by state."""
    env, batch = PointEnv(), PointEnv()
    rng = np.random.default_rng(0)
    s = np.array([[-0.3, -0.5], [-0.1, 0.0], [0.6, -0.5], [0.0, 0.7], [-0.99, 0.99], [0.2, 0.45]] * 5)
    n_blocked = n_goal = 0
    for _ in range(30):
        a = rng.uniform(-1.5, 1.5, s.shape)
        a[::7] = 0.0  # zero moves (d == 0 on both axes)
        a[1::7, 1] = 0.0  # moves along one axis only
        nxt, obs, r, term, succ = batch.batch_step(s, a)
        for i in range(len(s)):
            env.reset(options={"start": s[i]})
            o, r_i, term_i, _, info = env.step(a[i])
            np.testing.assert_allclose(nxt[i], env.get_start(), atol=1e-12)
            np.testing.assert_allclose(obs[i], o, atol=1e-6)
            assert (r[i], term[i], succ[i]) == (r_i, term_i, info["is_success"])
            n_blocked += bool(np.abs(nxt[i] - s[i] - env.cfg.max_step * np.clip(a[i], -1, 1)).max() > 1e-9)
        n_goal += int(term.sum())
        s = np.where(term[:, None], env.goal_starts()[0] + [0.3, 0.0], nxt)  # restart the finished ones
    assert n_blocked > 20 and n_goal > 0  # both the wall/border and the goal paths were exercised
    with pytest.raises(ValueError, match=r"both have shape \(N, 2\)"):
        batch.batch_step(s, np.zeros((len(s), 3)))
