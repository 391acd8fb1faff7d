"""envs/pointmaze.py: the U-maze of the reverse-curriculum paper through StartStateEnv (round trip, feasibility in
free cells only, success and its reward, walks that leave the goal disc, the task in the registry)."""
import dataclasses

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")
import envs  # noqa: E402, F401  (registers prcg/PointMaze-v0)
from envs import pointmaze  # noqa: E402


@pytest.fixture(scope="module")
def env():
    e = gym.make("prcg/PointMaze-v0")
    yield e
    e.close()


def test_a_start_round_trips_and_sets_the_observation(env):
    u = env.unwrapped
    s = u.eval_start("mid", True, np.random.default_rng(0))
    obs, info = env.reset(seed=0, options={"start": s})
    np.testing.assert_allclose(u.get_start(), s)
    np.testing.assert_allclose(obs, np.concatenate([s[:4], pointmaze.GOAL]))  # observation, then desired goal
    assert env.spec.max_episode_steps == 300 and u.start_dim == 6 and not info["is_success"]


def test_feasible_only_in_free_cells_away_from_the_walls(env):
    u = env.unwrapped
    assert u.is_feasible(pointmaze._start((-1.0, 1.0))) and u.is_feasible(pointmaze._start((1.0, 0.0)))
    assert not u.is_feasible(pointmaze._start((0.0, 0.0)))       # the wall between the corridors
    assert not u.is_feasible(pointmaze._start((-1.0, 1.45)))     # inside the top corridor, too close to the wall
    assert not u.is_feasible(pointmaze._start((-1.0, 1.0), v=(9.0, 0.0)))  # faster than the maze allows
    rng = np.random.default_rng(1)
    assert all(u.is_feasible(u.eval_start(lv, True, rng)) for lv in ("near", "mid", "far") for _ in range(20))


def test_success_inside_the_radius_pays_once_and_ends_the_episode(env):
    u = env.unwrapped
    env.reset(seed=0, options={"start": u.goal_starts()[0]})
    _, r, term, _, info = env.step(np.zeros(2, np.float32))
    assert (r, term, info["is_success"]) == (1.0, True, True)
    env.reset(options={"start": u.eval_start("far", False, np.random.default_rng(0))})
    _, r, term, _, info = env.step(np.zeros(2, np.float32))
    assert (r, term, info["is_success"]) == (0.0, False, False)


def test_the_maze_walks_leave_the_goal_disc_only_when_they_pass_through_success(env):
    from prcg_minimal import rcg
    from prcg_minimal.experiments import registry
    u, rng = env.unwrapped, np.random.default_rng(0)
    cfg = registry.rcg_config("pointmaze")
    assert cfg.walk_through_success
    through = rcg.sample_nearby(u, u.goal_starts(), cfg, rng)
    stopped = rcg.sample_nearby(u, u.goal_starts(), dataclasses.replace(cfg, walk_through_success=False), rng)
    dist = lambda s: np.linalg.norm(s[:, :2] - pointmaze.GOAL, axis=1)  # noqa: E731
    # stopped at their first step, no walk leaves the disc; passing through, some reach beyond it
    assert dist(stopped).max() < pointmaze.RADIUS < dist(through).max()


def test_the_maze_is_a_task_of_the_registry_and_rcg_grows_a_pool_on_it():
    from prcg_minimal import ppo, rcg
    from prcg_minimal.experiments import registry
    env_fn = registry.env_fn_for("pointmaze")
    ln = rcg.RCGLearner(env_fn, ppo.PPOConfig.tiny(), rcg.RCGConfig.tiny(), np.random.SeedSequence(0))
    row = ln.collect(1)
    assert row["steps"] == ppo.PPOConfig.tiny().batch_steps and len(ln.starts) > 0
    assert all(ln.env.unwrapped.is_feasible(s) for s in ln.pool.starts)


def test_pointmaze_runs_alone_beside_start_state(standalone):
    out = standalone(["envs/pointmaze.py", "envs/start_state.py"], (
        "import gymnasium as gym, numpy as np\n"
        "import pointmaze\n"
        "env = gym.wrappers.TimeLimit(pointmaze.make_env(), 300)\n"
        "s = env.unwrapped.eval_start('far', True, np.random.default_rng(0))\n"
        "env.reset(seed=0, options={'start': s})\n"
        "print('OK', np.allclose(env.unwrapped.get_start(), s), env.step(np.zeros(2, np.float32))[1])\n"))
    assert "OK True 0.0" in out


def test_a_maze_without_a_point_sim_is_refused():
    import gymnasium_robotics

    from envs.start_state import StartStateEnv
    gym.register_envs(gymnasium_robotics)
    inner = gym.make("PointMaze_UMaze-v3").unwrapped
    with pytest.raises(ValueError, match="StartStateEnv needs a MuJoCo env with set_state\\(qpos, qvel\\); "
                                         "PointMazeEnv has none"):
        StartStateEnv(inner, goal_states=[np.zeros(4)], is_success=lambda w: False)


def test_the_medium_and_large_mazes_put_goal_and_far_start_in_opposite_corners():
    for maze, goal, far in (("medium", (-2.5, 2.5), (2.5, -2.5)), ("large", (-4.5, 3.0), (4.5, -3.0))):
        spots = pointmaze.layout(maze)
        np.testing.assert_allclose(spots["goal"], goal)
        np.testing.assert_allclose(spots["far"], far)
        m = pointmaze.maze_map(maze)
        path = pointmaze._path(m, pointmaze.MAZES[maze][2], pointmaze.MAZES[maze][3])
        # a path of free cells, each a neighbour of the last, from the goal cell to the far cell
        assert all(m[r][c] == 0 for r, c in path)
        assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(path, path[1:]))
        # near and mid lie on that path, in order of their distance along it
        cells = [tuple(pointmaze.cell_xy(maze, c)) for c in path]
        assert cells.index(tuple(spots["near"])) < cells.index(tuple(spots["mid"])) < len(cells) - 1


def test_parking_needs_the_point_stopped_in_the_goal_disc():
    env = gym.make("prcg/PointMazeMediumPark-v0")
    u = env.unwrapped
    g = pointmaze.layout("medium")["goal"]
    assert env.spec.max_episode_steps == 600
    for v, parked in (((0.0, 0.0), True), ((1.0, 0.0), False), ((0.3, 0.2), True)):
        env.reset(seed=0, options={"start": pointmaze._start(g, v=v, goal=g)})
        assert u._is_success(u) is parked, v
    reach = gym.make("prcg/PointMazeLarge-v0")
    reach.reset(seed=0, options={"start": pointmaze._start(pointmaze.layout("large")["goal"], v=(1.0, 0.0),
                                                           goal=pointmaze.layout("large")["goal"])})
    assert reach.unwrapped._is_success(reach.unwrapped) and reach.spec.max_episode_steps == 800


def test_a_bad_maze_or_parking_speed_is_refused():
    with pytest.raises(ValueError, match=r"maze must be one of \['large', 'medium', 'umaze'\]; got 'huge'"):
        pointmaze.make_env(maze="huge")
    with pytest.raises(ValueError, match=r"park_speed must be None or > 0; got -1"):
        pointmaze.make_env(park_speed=-1)
