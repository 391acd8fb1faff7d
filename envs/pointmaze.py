"""The reverse-curriculum paper's point-mass U-maze as an RCG task: Gymnasium-Robotics' PointMaze_UMaze-v3 with the
start-state API of envs/start_state.py.

Project dependencies: envs.start_state (and gymnasium-robotics for the maze itself).

    env = gym.make("prcg/PointMaze-v0")            # import envs first; alone: TimeLimit(make_env(), 300)
    env.reset(options={"start": env.unwrapped.eval_start("far", False, rng)})

The maze (MAP: Gymnasium-Robotics' U-maze, cells of side 1, the point's x, y in [-2.5, 2.5]) is a U: the top
corridor, the bend on the right, the bottom corridor. The goal is the bottom-left cell's centre, the far test
start the top-left cell's, so the way round is about five cells.
- A start is [qpos (x, y), qvel (vx, vy), goal (x, y)]: the goal stays the maze's one goal, carried in the start
  so that the observation (observation, then desired goal) is the maze's own.
- Success: the point within the maze's success radius (0.45) of the goal. The episode ends there and pays 1; the
  maze's time limit (300 steps) truncates it otherwise. The maze itself never terminates (continuing_task, with
  the goal fixed).
- Feasible: the point in a free cell at least MARGIN from every wall, speed within the maze's limit (5).
- The six experiments start at the centres of the near (bottom corridor, middle), mid (the bend) and far
  (top-left) cells; the variable ones add +-0.3 to x and y.
- Walks: from the goal starts every first step of a SampleNearby walk lands inside the success disc, where the
  episode ends; the walks pass through a success (rcg.RCGConfig.walk_through_success, the default).
"""
from __future__ import annotations

import numpy as np

try:
    from envs.start_state import StartStateEnv
except ImportError:  # copied beside start_state.py
    from start_state import StartStateEnv

MAP = [[1, 1, 1, 1, 1], [1, 0, 0, 0, 1], [1, 1, 1, 0, 1], [1, 0, 0, 0, 1], [1, 1, 1, 1, 1]]  # row 0 is the top
GOAL = np.array([-1.0, -1.0])
EVAL_XY = {"near": (0.0, -1.0), "mid": (1.0, 0.0), "far": (-1.0, 1.0)}
RADIUS, MARGIN, MAX_SPEED, PERTURB = 0.45, 0.15, 5.0, 0.3


def _start(xy, v=(0.0, 0.0)) -> np.ndarray:
    """The start vector of the point at xy with velocity v."""
    return np.concatenate([np.asarray(xy, float), np.asarray(v, float), GOAL])


def make_env(start: str = "goal") -> StartStateEnv:
    """The maze with the start-state API, without its time limit (the registration adds the maze's 300 steps).

    start: where an episode begins when reset names no start: "goal" (a goal start, RCG's default), "far" (the far
    test start perturbed by +-PERTURB, the distribution of Experiment 6) or "uniform" (uniform over the feasible
    positions of the free cells, at rest); the last two are how plain PPO trains without a curriculum."""
    if start not in ("goal", "far", "uniform"):
        raise ValueError(f"start must be 'goal', 'far' or 'uniform'; got {start!r}")
    import contextlib
    import io

    import gymnasium as gym
    with contextlib.redirect_stderr(io.StringIO()):  # its import prints a notice about the Adroit envs, unused here
        import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    inner = gym.make("PointMaze_UMaze-v3", continuing_task=True, reset_target=False).unwrapped
    maze = inner.maze

    def free(xy) -> bool:
        for dx in (-MARGIN, MARGIN):
            for dy in (-MARGIN, MARGIN):
                r, c = maze.cell_xy_to_rowcol(np.array([xy[0] + dx, xy[1] + dy]))
                if not (0 <= r < maze.map_length and 0 <= c < maze.map_width) or maze.maze_map[r][c] == 1:
                    return False
        return True

    def feasible(s) -> bool:
        return bool(free(s[:2]) and np.linalg.norm(s[2:4]) <= MAX_SPEED and np.allclose(s[4:6], GOAL))

    def set_goal(env, g):
        inner.goal = np.asarray(g, float).copy()
        inner.update_target_site_pos()

    def uniform(rng):
        while True:  # rejection sampling over the square that holds the free cells
            xy = rng.uniform(-1.5, 1.5, 2)
            if free(xy):
                return _start(xy)

    offsets = [(0, 0), (0.2, 0), (-0.2, 0), (0, 0.2), (0, -0.2)]
    env = StartStateEnv(
        inner, goal_states=[_start(GOAL + o) for o in offsets],
        is_success=lambda w: bool(np.linalg.norm(w.sim.data.qpos[:2] - inner.goal) <= RADIUS),
        is_feasible=feasible, perturb_scale=PERTURB, eval_starts={k: _start(v) for k, v in EVAL_XY.items()},
        extra_dim=2, get_extra=lambda w: inner.goal.copy(), set_extra=set_goal,
        sim=inner.point_env, observe=lambda w: inner._get_obs(inner.point_env._get_obs()[0]))
    # "far" is Experiment 6's own start distribution, drawn by eval_start
    env.start_sampler = {"goal": None, "far": lambda rng: env.eval_start("far", True, rng), "uniform": uniform}[start]
    return env
