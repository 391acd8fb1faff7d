"""The reverse-curriculum paper's point-mass U-maze as an RCG task: Gymnasium-Robotics' PointMaze_UMaze-v3 with the
start-state API of envs/start_state.py; and the same for its Medium and Large mazes, where success may also ask the
point to stop in the goal disc (parking).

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
- The Medium and Large mazes (MAZES): the goal is the top-left cell's centre, the far start the bottom-right
  cell's, near and mid the cells a third and two thirds of the way along the shortest path of cells between them.
  `park_speed`: success also needs the point's speed below it (it must stop in the disc, not pass through).
- Walks: from the goal starts every first step of a SampleNearby walk lands inside the success disc, where the
  episode ends; the walks pass through a success (rcg.RCGConfig.walk_through_success, the default).
"""
from __future__ import annotations

import numpy as np

if __package__:  # imported from the package
    from envs.start_state import StartStateEnv
else:  # a copy beside its dependencies: their copies, even where the package is installed
    from start_state import StartStateEnv

MAP = [[1, 1, 1, 1, 1], [1, 0, 0, 0, 1], [1, 1, 1, 0, 1], [1, 0, 0, 0, 1], [1, 1, 1, 1, 1]]  # row 0 is the top
GOAL = np.array([-1.0, -1.0])
EVAL_XY = {"near": (0.0, -1.0), "mid": (1.0, 0.0), "far": (-1.0, 1.0)}
RADIUS, MARGIN, MAX_SPEED, PERTURB = 0.45, 0.15, 5.0, 0.3
# maze: (Gymnasium-Robotics env id, its time limit, goal cell, far cell) as (row, col), row 0 the top
MAZES = {"umaze": ("PointMaze_UMaze-v3", 300, (3, 1), (1, 1)), "medium": ("PointMaze_Medium-v3", 600, (1, 1), (6, 6)),
         "large": ("PointMaze_Large-v3", 800, (1, 1), (7, 10))}


def maze_map(maze: str) -> list:
    """The maze's cells (1: wall), row 0 the top, as Gymnasium-Robotics draws it."""
    if maze not in MAZES:
        raise ValueError(f"maze must be one of {sorted(MAZES)}; got {maze!r}")
    from gymnasium_robotics.envs.maze import maps

    return {"umaze": maps.U_MAZE, "medium": maps.MEDIUM_MAZE, "large": maps.LARGE_MAZE}[maze]


def cell_xy(maze: str, cell) -> np.ndarray:
    """The centre of cell (row, col) in the point's x, y (cells of side 1, the map centred on 0)."""
    m = maze_map(maze)
    return np.array([cell[1] + 0.5 - len(m[0]) / 2, len(m) / 2 - (cell[0] + 0.5)])


def _path(m: list, a, b) -> list:
    """The shortest path of free cells from a to b (breadth-first, neighbours in the order down, up, right, left)."""
    prev, todo = {tuple(a): None}, [tuple(a)]
    while todo:
        cur = todo.pop(0)
        if cur == tuple(b):
            break
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nxt = (cur[0] + dr, cur[1] + dc)
            if m[nxt[0]][nxt[1]] == 0 and nxt not in prev:
                prev[nxt] = cur
                todo.append(nxt)
    path, cur = [], tuple(b)
    while cur is not None:
        path.append(cur)
        cur = prev[cur]
    return path[::-1]


def layout(maze: str) -> dict:
    """{"goal": xy, "near": xy, "mid": xy, "far": xy} of a maze (the U-maze: GOAL and EVAL_XY)."""
    if maze == "umaze":
        return {"goal": GOAL.copy(), **{k: np.array(v) for k, v in EVAL_XY.items()}}
    _, _, goal, far = MAZES[maze]
    path = _path(maze_map(maze), goal, far)
    n = len(path) - 1
    return {"goal": cell_xy(maze, goal), "near": cell_xy(maze, path[round(n / 3)]),
            "mid": cell_xy(maze, path[round(2 * n / 3)]), "far": cell_xy(maze, far)}


def _start(xy, v=(0.0, 0.0), goal=GOAL) -> np.ndarray:
    """The start vector of the point at xy with velocity v."""
    return np.concatenate([np.asarray(xy, float), np.asarray(v, float), goal])


def make_env(start: str = "goal", maze: str = "umaze", park_speed: float | None = None) -> StartStateEnv:
    """The maze with the start-state API, without its time limit (the registration adds the maze's own).

    start: where an episode begins when reset names no start: "goal" (a goal start, RCG's default), "far" (the far
    test start perturbed by +-PERTURB, the distribution of Experiment 6) or "uniform" (uniform over the feasible
    positions of the free cells, at rest); the last two are how plain PPO trains without a curriculum.
    maze: one of MAZES. park_speed: None (success: inside the goal disc) or the speed the point must be below there."""
    if start not in ("goal", "far", "uniform"):
        raise ValueError(f"start must be 'goal', 'far' or 'uniform'; got {start!r}")
    if maze not in MAZES:
        raise ValueError(f"maze must be one of {sorted(MAZES)}; got {maze!r}")
    if park_speed is not None and not park_speed > 0:
        raise ValueError(f"park_speed must be None or > 0; got {park_speed!r}")
    spots = layout(maze)
    goal_xy = spots["goal"]
    import contextlib
    import io

    import gymnasium as gym
    with contextlib.redirect_stderr(io.StringIO()):  # its import prints a notice about the Adroit envs, unused here
        import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    inner = gym.make(MAZES[maze][0], continuing_task=True, reset_target=False).unwrapped
    maze = inner.maze

    def free(xy) -> bool:
        for dx in (-MARGIN, MARGIN):
            for dy in (-MARGIN, MARGIN):
                r, c = maze.cell_xy_to_rowcol(np.array([xy[0] + dx, xy[1] + dy]))
                if not (0 <= r < maze.map_length and 0 <= c < maze.map_width) or maze.maze_map[r][c] == 1:
                    return False
        return True

    def feasible(s) -> bool:
        return bool(free(s[:2]) and np.linalg.norm(s[2:4]) <= MAX_SPEED and np.allclose(s[4:6], goal_xy))

    def set_goal(env, g):
        inner.goal = np.asarray(g, float).copy()
        inner.update_target_site_pos()

    half = np.array([maze.map_width, maze.map_length]) / 2 - 1  # the free cells lie within the outer walls

    def uniform(rng):
        while True:  # rejection sampling over the rectangle that holds the free cells
            xy = rng.uniform(-half, half)
            if free(xy):
                return _start(xy, goal=goal_xy)

    def success(w) -> bool:
        near = np.linalg.norm(w.sim.data.qpos[:2] - inner.goal) <= RADIUS
        return bool(near and (park_speed is None or np.linalg.norm(w.sim.data.qvel[:2]) < park_speed))

    offsets = [(0, 0), (0.2, 0), (-0.2, 0), (0, 0.2), (0, -0.2)]
    env = StartStateEnv(
        inner, goal_states=[_start(goal_xy + o, goal=goal_xy) for o in offsets], is_success=success,
        is_feasible=feasible, perturb_scale=PERTURB,
        eval_starts={k: _start(spots[k], goal=goal_xy) for k in ("near", "mid", "far")},
        extra_dim=2, get_extra=lambda w: inner.goal.copy(), set_extra=set_goal,
        sim=inner.point_env, observe=lambda w: inner._get_obs(inner.point_env._get_obs()[0]))
    # "far" is Experiment 6's own start distribution, drawn by eval_start
    env.start_sampler = {"goal": None, "far": lambda rng: env.eval_start("far", True, rng), "uniform": uniform}[start]
    return env
