"""PointEnv: a tiny 2-D point-mass reaching task with the reverse-curriculum start-state API.

Dependencies: numpy, gymnasium (no project modules; this file stands alone).

The task (a stand-in for the KUKA tasks of PRCG Sec. 5.1, thousands of times faster):

    world  W = [-1, 1]^2; a wall x in [-0.05, 0.05], y in [-1, 0.4]; the gap is y in (0.4, 1]
    goal   G = disc of radius 0.12 around (0.6, -0.6), right of the wall
    state  s = (x, y) in W \\ wall                          (start_dim = 2)
    step(a):  a in [-1, 1]^2 (clipped), q = s + max_step * a   (max_step = 0.35)
              q is clipped to W (slides along the border);
              if the segment s -> q enters the wall, the point STOPS just before the contact
              (no sliding along the wall), so every step leaves a feasible state
              r = 1, terminated = True  if  |q - g| <= goal_radius,  else r = 0
    obs    (x, y, g_x - x, g_y - y) as float32

An optimal policy reaches the goal from the far evaluation start (-0.7, -0.7) in 7 steps around the top
of the wall (path length ~2.4 / 0.35 per step), i.e. a return of gamma^6 = 0.94 with gamma = 0.99, inside
the paper's filter band R_min = 0.93, R_max = 0.96; random actions from there almost never succeed within
the registered limit T_max = 10 (`prcg/Point-v0`, max_episode_steps=10; the class has no time limit).

Start-state API (shared by every env of the project; RCG assumptions of Florensa et al. 2017):
    get_start()                  -> float64 (2,), the current state; reset(options={"start": s}) reproduces it
    reset(options={"start": s})  resets exactly at s (ValueError if wrong shape, non-finite or infeasible)
    set_start_distribution(S)    later plain reset() draws uniformly from the rows of S with self.np_random
                                 (None restores the default: uniform over the feasible world outside the goal)
    goal_starts()                -> (G, 2) starts inside the goal region
    eval_start(level, variable)  the near / mid / far test starts (PRCG Sec. 5.2, Table 2), fixed or perturbed
    is_feasible(s)               inside W and not in the wall
    batch_step(S, A), batch_obs(S)  many states at once (the batched stepping of prcg_minimal/lanes.py)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces


@dataclass(frozen=True)
class PointEnvConfig:
    """Geometry and dynamics of the point task (our own design; sized for T_max = 10, see the docstring)."""

    max_step: float = 0.35
    """Largest displacement per step (world units); an action of norm-inf 1 moves this far per axis."""
    goal: tuple[float, float] = (0.6, -0.6)
    """Centre of the goal disc."""
    goal_radius: float = 0.12
    """Radius of the goal disc; success when the point ends a step within it."""
    wall: tuple[float, float, float, float] = (-0.05, 0.05, -1.0, 0.4)
    """The obstacle as (x_min, x_max, y_min, y_max); the gap is above y_max."""
    perturbation: float = 0.1
    """Half-width of the uniform box around a level's start for the variable (V) experiments."""

    def __post_init__(self):
        if not 0.0 < self.max_step <= 1.0:
            raise ValueError(f"max_step must be in (0, 1], got {self.max_step}")
        if not 0.0 < self.goal_radius <= 0.5:
            raise ValueError(f"goal_radius must be in (0, 0.5], got {self.goal_radius}")
        if len(self.goal) != 2 or not all(-1.0 < g < 1.0 for g in self.goal):
            raise ValueError(f"goal must be 2 numbers in (-1, 1), got {self.goal}")
        x0, x1, y0, y1 = self.wall
        if not (-1.0 <= x0 < x1 <= 1.0 and -1.0 <= y0 < y1 <= 1.0):
            raise ValueError(f"wall must be (x_min < x_max, y_min < y_max) inside [-1, 1]^2, got {self.wall}")
        if not 0.0 <= self.perturbation <= 0.5:
            raise ValueError(f"perturbation must be in [0, 0.5], got {self.perturbation}")

    @classmethod
    def tiny(cls) -> PointEnvConfig:
        """The default task is already tiny; kept for the project's config convention."""
        return cls()


# Fixed starts of the six test experiments (near/mid/far; PRCG Table 2): optimal steps 2, 4, 7.
EVAL_STARTS = {"near": (0.6, -0.1), "mid": (0.55, 0.6), "far": (-0.7, -0.7)}
_CONTACT_GAP = 1e-6  # a blocked move stops this far (world units) before the wall


class PointEnv(gym.Env):
    """2-D point mass, wall with a gap, sparse goal reward; see the module docstring."""

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 10}
    start_dim = 2

    def __init__(self, cfg: PointEnvConfig | None = None, render_mode: str | None = None):
        self.cfg = cfg if cfg is not None else PointEnvConfig()
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Box(np.array([-1, -1, -2, -2], np.float32),
                                            np.array([1, 1, 2, 2], np.float32), dtype=np.float32)
        self._gx, self._gy = (float(v) for v in self.cfg.goal)
        self._x, self._y = -0.7, -0.7
        self._starts: np.ndarray | None = None  # (N, 2) curriculum, or None for the default distribution

    # ----- start-state API ---------------------------------------------------------------------------
    def is_feasible(self, start) -> bool:
        s = np.asarray(start, dtype=np.float64)
        if s.shape != (2,) or not np.all(np.isfinite(s)):
            return False
        return self._free(float(s[0]), float(s[1]))

    def _free(self, x: float, y: float) -> bool:
        x0, x1, y0, y1 = self.cfg.wall
        in_world = -1.0 <= x <= 1.0 and -1.0 <= y <= 1.0
        return in_world and not (x0 <= x <= x1 and y0 <= y <= y1)

    def _check_start(self, start) -> np.ndarray:
        s = np.asarray(start, dtype=np.float64)
        if s.shape != (2,):
            raise ValueError(f"start must have shape (2,) = (x, y), got shape {s.shape}")
        if not np.all(np.isfinite(s)):
            raise ValueError(f"start must be finite, got {s}")
        if not self._free(float(s[0]), float(s[1])):
            raise ValueError(f"start {s} is infeasible: outside [-1, 1]^2 or inside the wall {self.cfg.wall}")
        return s

    def get_start(self) -> np.ndarray:
        return np.array([self._x, self._y], dtype=np.float64)

    def set_start_distribution(self, starts) -> None:
        if starts is None:
            self._starts = None
            return
        s = np.asarray(starts, dtype=np.float64)
        if s.ndim != 2 or s.shape[1] != 2 or s.shape[0] < 1:
            raise ValueError(f"starts must have shape (N >= 1, 2), got shape {s.shape}")
        for row in s:
            self._check_start(row)
        self._starts = s.copy()

    def goal_starts(self) -> np.ndarray:
        # the centre and four points at half the radius: all inside the goal, all feasible
        h = 0.5 * self.cfg.goal_radius
        offsets = np.array([[0, 0], [h, 0], [-h, 0], [0, h], [0, -h]], dtype=np.float64)
        return np.array([self._gx, self._gy]) + offsets

    def eval_start(self, level: str, variable: bool, rng: np.random.Generator | None = None) -> np.ndarray:
        if level not in EVAL_STARTS:
            raise ValueError(f"level must be one of {sorted(EVAL_STARTS)}, got {level!r}")
        base = np.array(EVAL_STARTS[level], dtype=np.float64)
        if not variable:
            return base
        rng = rng if rng is not None else self.np_random
        while True:  # rejection: the perturbed start must stay feasible (the wall is far from all three)
            s = base + rng.uniform(-self.cfg.perturbation, self.cfg.perturbation, size=2)
            if self._free(float(s[0]), float(s[1])):
                return s

    def _default_start(self) -> np.ndarray:
        # uniform over the feasible world outside the goal disc (rejection sampling, ~90% acceptance)
        while True:
            s = self.np_random.uniform(-1.0, 1.0, size=2)
            if self._free(float(s[0]), float(s[1])) and not self._in_goal(float(s[0]), float(s[1])):
                return s

    # ----- Gymnasium API -----------------------------------------------------------------------------
    def _in_goal(self, x: float, y: float) -> bool:
        return (x - self._gx) ** 2 + (y - self._gy) ** 2 <= self.cfg.goal_radius ** 2

    def _obs(self) -> np.ndarray:
        return np.array([self._x, self._y, self._gx - self._x, self._gy - self._y], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options is not None and options.get("start") is not None:
            s = self._check_start(options["start"])
        elif self._starts is not None:
            s = self._starts[self.np_random.integers(len(self._starts))]
        else:
            s = self._default_start()
        self._x, self._y = float(s[0]), float(s[1])
        return self._obs(), {"is_success": self._in_goal(self._x, self._y)}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got shape {a.shape}")
        ax, ay = float(a[0]), float(a[1])
        if not (math.isfinite(ax) and math.isfinite(ay)):
            raise ValueError(f"action must be finite, got {a}")
        d = self.cfg.max_step
        x, y = self._x, self._y
        # target, clipped to the world: the world is convex, so the clipped segment stays inside it
        qx = min(1.0, max(-1.0, x + d * min(1.0, max(-1.0, ax))))
        qy = min(1.0, max(-1.0, y + d * min(1.0, max(-1.0, ay))))
        t = self._wall_entry(x, y, qx - x, qy - y)
        if t is not None:  # blocked: stop just before the contact point (no slide)
            length = math.hypot(qx - x, qy - y)
            t = max(0.0, t - _CONTACT_GAP / length)
            qx, qy = x + t * (qx - x), y + t * (qy - y)
        self._x, self._y = qx, qy
        success = self._in_goal(qx, qy)
        return self._obs(), float(success), success, False, {"is_success": success}

    def _wall_entry(self, x: float, y: float, dx: float, dy: float) -> float | None:
        """Slab test: the fraction t in [0, 1] at which the segment (x, y) + t (dx, dy) enters the wall."""
        x0, x1, y0, y1 = self.cfg.wall
        t_in, t_out = 0.0, 1.0
        for p, dp, lo, hi in ((x, dx, x0, x1), (y, dy, y0, y1)):
            if dp == 0.0:
                if p < lo or p > hi:
                    return None
                continue
            ta, tb = (lo - p) / dp, (hi - p) / dp
            if ta > tb:
                ta, tb = tb, ta
            t_in, t_out = max(t_in, ta), min(t_out, tb)
            if t_in > t_out:
                return None
        return t_in

    # ----- the batched interface (prcg_minimal/lanes.py): many states at once, a pure function of the starts ------
    batched = True

    def batch_obs(self, starts: np.ndarray) -> np.ndarray:
        """(N, 4) observations of the states (N, 2); the env's own state is untouched."""
        s = np.asarray(starts, dtype=np.float64)
        return np.concatenate([s, np.array([self._gx, self._gy]) - s], axis=1).astype(np.float32)

    def batch_step(self, starts: np.ndarray, actions: np.ndarray):
        """step() for N states at once: (next states (N, 2), obs (N, 4), reward (N,), terminated (N,),
        success (N,)). The vectorized twin of step() and _wall_entry; a parity test holds them together."""
        s = np.asarray(starts, dtype=np.float64)
        a = np.asarray(actions, dtype=np.float64)
        if s.ndim != 2 or s.shape[1] != 2 or a.shape != s.shape:
            raise ValueError(f"starts and actions must both have shape (N, 2), got {s.shape} and {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("actions must be finite")
        q = np.clip(s + self.cfg.max_step * np.clip(a, -1.0, 1.0), -1.0, 1.0)
        d = q - s
        x0, x1, y0, y1 = self.cfg.wall
        lo, hi = np.array([x0, y0]), np.array([x1, y1])
        with np.errstate(divide="ignore", invalid="ignore"):  # d == 0 rows are handled just below
            ta, tb = (lo - s) / d, (hi - s) / d
        t1, t2 = np.minimum(ta, tb), np.maximum(ta, tb)
        inside = (s >= lo) & (s <= hi)  # per axis; where d == 0 the slab is all or nothing
        t1 = np.where(d == 0.0, np.where(inside, -np.inf, np.inf), t1)
        t2 = np.where(d == 0.0, np.where(inside, np.inf, -np.inf), t2)
        t_in, t_out = np.maximum(t1.max(1), 0.0), np.minimum(t2.min(1), 1.0)
        hit = t_in <= t_out
        length = np.hypot(d[:, 0], d[:, 1])
        t = np.where(hit, np.maximum(0.0, t_in - _CONTACT_GAP / np.where(hit, length, 1.0)), 1.0)
        q = s + t[:, None] * d
        succ = ((q - [self._gx, self._gy]) ** 2).sum(1) <= self.cfg.goal_radius ** 2
        return q, self.batch_obs(q), succ.astype(np.float64), succ, succ

    def render(self):
        """A 64 x 64 top view (uint8 RGB): free space white, wall grey, goal green, point red."""
        if self.render_mode != "rgb_array":
            return None
        n = 64
        c = (np.arange(n) + 0.5) / n * 2.0 - 1.0  # pixel centres in world coordinates
        xs, ys = np.meshgrid(c, c[::-1])  # row 0 is the top (y = 1)
        img = np.full((n, n, 3), 255, dtype=np.uint8)
        x0, x1, y0, y1 = self.cfg.wall
        img[(xs >= x0 - 1 / n) & (xs <= x1 + 1 / n) & (ys >= y0) & (ys <= y1)] = (128, 128, 128)
        img[(xs - self._gx) ** 2 + (ys - self._gy) ** 2 <= self.cfg.goal_radius ** 2] = (40, 180, 60)
        img[(xs - self._x) ** 2 + (ys - self._y) ** 2 <= (2.5 / n) ** 2] = (220, 30, 30)
        return img
