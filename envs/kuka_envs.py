"""KUKA iiwa grasp, door-opening and key-insertion tasks (PRCG Sec. 5.1) with the RCG start-state API.

Dependencies: numpy, pybullet, pybullet_data, gymnasium (no project modules; this file stands alone, and the
door and keyhole geometry is built here with createMultiBody, so copying this file alone is enough).

One episode (T_max = 10 comes from the registration's TimeLimit, see envs/__init__.py):

    obs (19, float32) = [q (7), ee position (3), ee Euler (3), target - ee (3), Euler(R_ee^T R_target) (3)]
    step(a):  a in [-1, 1]^7 (clipped), q' = clip(q + 0.2 a, joint limits)           (Sec. 5.1: +-0.2 rad)
              kinematic: q' is set directly; if the gripper or the wrist would hit the table or the
                         target (sphere-vs-box tests), the move is SHORTENED to 1/2 or 1/4 of its length,
                         or rejected (the arm stays at q) if those collide too
                         (not modelled: self-collisions of the arm, the tray, the door frame's post)
              physics:   q' through the same collision filter (so the motors are never told to push
                         into the table or the target), then PyBullet position control towards it for
                         `substeps` simulation steps
              if attempt_condition(ee pose):            (grasp: low enough; door: close to the door;
                  success = attempt()                    key: low enough over the hole)
                  reward = 1.0 if success else 0.0, terminated = True
              else reward = 0, terminated = False
    attempt():  kinematic: a geometric predicate in the gripper frame, calibrated on physics outcomes
                physics:   stand still 0.1 s, then close the gripper and lift (grasp) / grasp the knob and
                           pull along the door's arc (door) / let go of the key (key), all simulated

batch_step(starts (N, d), actions (N, 7)) runs the kinematic step for N states at once as a pure function
of the start vectors (what RCG's walks and rollouts step many lanes with, prcg_minimal/lanes.py); step() is the same
code on one row.

The ee frame is the last arm link (lbr_iiwa_link_7) turned by pi about its y axis, so that a gripper
pointing straight down reads Euler (0, 0, 0) rather than sitting on the +-pi wrap of the roll angle. The ee
position is the tool point between the open fingertips. Forward kinematics is numpy (`fk`), built from the
link poses of kuka_with_gripper2.sdf; tests check it against PyBullet's getLinkState.

Start vector (float64): grasp (10) = q (7) + cube x, y, yaw; door (7) = q; key (7) = q (the door starts
closed, the key starts in the gripper, door frame and keyhole are fixed). The grasp cube is drawn anew at
every reset (uniform in the paper's 10 cm square, uniform yaw; KukaConfig.random_object), so a start fixes
the arm, not the cube: a curriculum start's return is its success rate over cube poses. reset(options={"start":
s, "keep_object": True}) plays exactly the cube that s carries (tests, plots, and the test episodes, whose cubes
eval_start draws from the evaluation's own generator); draw_objects(starts, rng) is the same draw for the
batched lanes (prcg_minimal/lanes.py), which never call reset(). A kinematic step never leaves a
state that reset() would refuse (colliding moves are shortened or rejected, joints clipped), so SampleNearby
can walk with step() and record get_start(). In physics mode contacts can leave the gripper inside the
collision spheres plus their 5 mm margin, and reset() refuses such a start as infeasible (docs/design.md gives
how often random walks from the goal starts hit this): walk in the kinematic fidelity.
Our geometry puts the table top at z = -0.19 (the authors' cube z = -0.1 leaves the fingertips of the goal
pose inside the table).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import gymnasium as gym
import numpy as np
import pybullet as p
import pybullet_data
from gymnasium import spaces

# ----- robot model: kuka_with_gripper2.sdf ------------------------------------------------------------
# link poses (x, y, z, roll, pitch, yaw) in the model frame at q = 0, lbr_iiwa_link_0 .. _7; every joint
# turns its child link about the child's own z axis. The base is placed like pybullet's kuka.py.
_LINK_POSES = [(0, 0, 0, 0, 0, 0), (0, 0, 0.1575, 0, 0, 0), (0, 0, 0.36, 1.5708, 0, -3.14159),
               (0, 0, 0.5645, 0, 0, 0), (0, 0, 0.78, 1.5708, 0, 0), (0, 0, 0.9645, 0, 0, -3.14159),
               (0, 0, 1.18, 1.5708, 0, -3.14159), (0, 0, 1.261, 0, 0, 0)]
Q_LOW = np.array([-2.96706, -2.0944, -2.96706, -2.0944, -2.96706, -2.0944, -3.05433])
Q_HIGH = -Q_LOW
FINGERS_OPEN = {7: 0.0, 8: -0.3, 9: 0.0, 10: 0.0, 11: 0.3, 12: 0.0, 13: 0.0}  # kuka.py's open gripper
FINGERS_CLOSED = dict.fromkeys(FINGERS_OPEN, 0.0)
TOOL = np.array([0.0, 0.022, 0.24])  # between the open fingertips, in the link-7 frame
# collision spheres (link-7 frame, radius): fingertips, finger bases, gripper body, wrist flange
_GRIPPER_SPHERES = np.array([[-0.068, 0.022, 0.255, 0.018], [0.068, 0.022, 0.255, 0.018],
                             [-0.068, 0.022, 0.222, 0.018], [0.068, 0.022, 0.222, 0.018],
                             [-0.045, 0.022, 0.185, 0.02], [0.045, 0.022, 0.185, 0.02],
                             [0.0, 0.0, 0.07, 0.035], [0.0, 0.0, 0.0, 0.06]])
ACTION_SCALE = 0.2  # rad per unit action (PRCG Sec. 5.1)
TABLE_TOP = -0.19
MARGIN = 0.005  # added to every sphere radius: physical contact starts a few mm before the spheres touch
SETTLE = 24  # physics: simulation steps of standing still before an attempt
RY_PI = np.diag([-1.0, 1.0, -1.0])  # link-7 frame -> ee frame


def _rpy(r: float, pi_: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(pi_), math.sin(pi_), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def euler(R: np.ndarray) -> np.ndarray:
    """(..., 3) = (roll, pitch, yaw) of rotations R (..., 3, 3) = Rz(yaw) Ry(pitch) Rx(roll), as PyBullet."""
    out = np.empty((*R.shape[:-2], 3))  # filled in place
    out[..., 0] = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    out[..., 1] = np.arcsin(np.minimum(np.maximum(-R[..., 2, 0], -1.0), 1.0))
    out[..., 2] = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return out


def _rz(yaw) -> np.ndarray:
    """(..., 3, 3) rotations about z for yaw angles of shape (...)."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((*np.shape(yaw), 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _angle(cos) -> np.ndarray:
    return np.arccos(np.minimum(np.maximum(cos, -1.0), 1.0))


# fixed parent -> child transforms F_i = inv(T0_{i-1}) T0_i, so that T_i(q) = T_{i-1}(q) F_i Rz(q_i)
_T0 = [(_rpy(*lp[3:]), np.array(lp[:3], float)) for lp in _LINK_POSES]
_F = [(Ra.T @ Rb, Ra.T @ (pb - pa)) for (Ra, pa), (Rb, pb) in zip(_T0[:-1], _T0[1:], strict=True)]
_FR = np.array([f[0] for f in _F])  # (7, 3, 3)
_LT = np.zeros((7, 4, 4))  # template of the local transforms F_i Rz(q_i); columns 0 and 1 depend on q
_LT[:, :3, 2], _LT[:, :3, 3], _LT[:, 3, 3] = _FR[:, :, 2], np.array([f[1] for f in _F]), 1.0


def fk(q: np.ndarray) -> np.ndarray:
    """(N, 7, 4, 4) world frames of the 7 arm links for joint angles q (N, 7); [:, 6]: link 7, the flange."""
    q = np.atleast_2d(q)
    c, s = np.cos(q)[..., None], np.sin(q)[..., None]  # (N, 7, 1)
    L = np.empty((len(q), 7, 4, 4))  # all local transforms at once, then a chain of products
    L[:] = _LT
    L[:, :, :3, 0] = _FR[:, :, 0] * c + _FR[:, :, 1] * s
    L[:, :, :3, 1] = _FR[:, :, 1] * c - _FR[:, :, 0] * s
    T = L.copy()
    for i in range(1, 7):
        T[:, i] = T[:, i - 1] @ L[:, i]
    return T


def spheres_clear(centers: np.ndarray, radii: np.ndarray, boxes) -> np.ndarray:
    """(N,) True where no sphere (N, S, 3), (S,) touches a box; boxes = (C, R, H): (n, B, 3), (n, B, 3, 3),
    (n, B, 3) with n = N or 1 (boxes shared by all rows)."""
    C, R, H = boxes
    local = np.matmul(centers[:, None] - C[:, :, None], R)  # (N, B, S, 3): sphere centres in each box frame
    gap = np.maximum(np.abs(local) - H[:, :, None], 0.0)
    return ((gap * gap).sum(-1) > radii * radii).all(axis=(1, 2))


def _stack(boxes: list) -> tuple:
    """[(centre, R, half)] -> the (1, B, .) arrays of spheres_clear."""
    return tuple(np.array([b[i] for b in boxes], dtype=np.float64)[None] for i in range(3))


@dataclass(frozen=True)
class KukaConfig:
    """Settings shared by the three KUKA tasks."""

    fidelity: str = "kinematic"
    """'kinematic' (joints set, geometric success predicate; fast) or 'physics' (PyBullet dynamics)."""
    substeps: int = 48
    """Physics mode: 240 Hz simulation steps per env step (0.2 s: long enough for position control to finish a
    0.2 rad move, so that the two fidelities' episodes stay together; docs/design.md gives the measurement)."""
    perturbation: float = 0.1
    """Half-width (rad) of the uniform joint perturbation of the variable (V) test experiments."""
    random_object: bool = True
    """Grasp: draw the cube's pose anew at every reset, uniform in a 10 cm x 10 cm square with uniform yaw (PRCG
    Sec. 2, the grasping example); False keeps the pose a start carries (door and key have fixed targets)."""
    render_size: tuple[int, int] = (240, 320)
    """(height, width) of rgb_array frames (TinyRenderer)."""

    def __post_init__(self):
        if self.fidelity not in ("kinematic", "physics"):
            raise ValueError(f"fidelity must be 'kinematic' or 'physics', got {self.fidelity!r}")
        if not 1 <= self.substeps <= 1000:
            raise ValueError(f"substeps must be in [1, 1000], got {self.substeps}")
        if not 0.0 <= self.perturbation <= 0.5:
            raise ValueError(f"perturbation must be in [0, 0.5], got {self.perturbation}")
        if len(self.render_size) != 2 or min(self.render_size) < 16:
            raise ValueError(f"render_size must be (height >= 16, width >= 16), got {self.render_size}")


class KukaEnv(gym.Env):
    """Base of the three tasks: arm model, both fidelities, the start-state API. Subclasses set the task.

    All geometry works on batches (rows = states): step() runs it on one row, batch_step() on many.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 10}
    start_dim = 7
    start_layout = "7 joint angles"
    CAMERA: ClassVar[tuple] = ([0.4, 0.0, 0.15], 1.4, 60, -25)  # rendering: target, distance, yaw, pitch
    SPHERES: ClassVar[np.ndarray] = _GRIPPER_SPHERES  # (S, 4); the last (the flange) meets only the table
    GOAL_JOINTS: ClassVar[tuple] = (0, 5)  # goal starts: GOAL_Q and +-0.03 rad on these two joints
    GOAL_Q: ClassVar[np.ndarray]
    HOME_Q: ClassVar[np.ndarray]
    EVAL_Q: ClassVar[dict]

    def __init__(self, fidelity: str | None = None, render_mode: str | None = None,
                 cfg: KukaConfig | None = None):
        if cfg is not None and fidelity is not None and fidelity != cfg.fidelity:
            raise ValueError(f"fidelity={fidelity!r} contradicts cfg.fidelity={cfg.fidelity!r}; "
                             "pass one of them")
        self.cfg = cfg if cfg is not None else KukaConfig(fidelity=fidelity or "kinematic")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array' (GUI would kill a headless process), "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.batched = self.cfg.fidelity == "kinematic"  # batch_step is a pure function of the starts
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float32)
        self.observation_space = spaces.Box(-10.0, 10.0, (19,), np.float32)
        self.q = self.HOME_Q.copy()
        self.obj = self._default_obj()
        self._g = self._geom(self.q[None])
        self._cid: int | None = None  # PyBullet client: built at once in physics mode, lazily for render
        if self.cfg.fidelity == "physics":
            self._build_world()

    # ----- task hooks (batched: obj (N, k), R7 (N, 3, 3), tool (N, 3); results (N,) or (N, .)) ------------
    def _default_obj(self) -> np.ndarray:
        return np.zeros(0)

    def _obstacles(self, obj: np.ndarray) -> tuple:
        """Boxes the gripper must not touch besides the table, as spheres_clear wants them."""
        raise NotImplementedError

    def target_pose(self, obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def attempt_condition(self, R7: np.ndarray, tool: np.ndarray, obj: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def success_predicate(self, R7: np.ndarray, tool: np.ndarray, obj: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _obj_ok(self, obj: np.ndarray) -> bool:
        return True

    @property
    def random_object(self) -> bool:
        """Whether every reset draws the object's pose anew (the grasp cube; door and key are fixed)."""
        return False

    def draw_objects(self, starts: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """starts (N, d) with the object part drawn anew where the task randomizes its object (else unchanged)."""
        return starts

    def _build_objects(self) -> None:
        pass

    def _pose_objects(self) -> None:
        pass

    def _read_objects(self) -> None:
        pass

    def _physics_attempt(self) -> bool:
        raise NotImplementedError

    # ----- geometry (batched) -----------------------------------------------------------------------------
    @staticmethod
    def _geom(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(link frames (N, 7, 4, 4), flange rotation R7 (N, 3, 3), tool point (N, 3)) for q (N, 7)."""
        T = fk(q)
        R7 = T[:, 6, :3, :3]
        return T, R7, T[:, 6, :3, 3] + R7 @ TOOL

    def _collision_free(self, T: np.ndarray, obj: np.ndarray) -> np.ndarray:
        R7, p7 = T[:, 6, :3, :3], T[:, 6, :3, 3]
        sph = self.SPHERES[:, :3] @ R7.transpose(0, 2, 1) + p7[:, None]  # (N, S, 3) in the world
        r = self.SPHERES[:, 3] + MARGIN
        # the elbow and the wrist links (frames 3..5) must also stay above the table (radius 0.07)
        above = (T[:, 3:6, 2, 3].min(1) - 0.07 >= TABLE_TOP) & ((sph[..., 2] - r).min(1) >= TABLE_TOP)
        return above & spheres_clear(sph[:, :-1], r[:-1], self._obstacles(obj))

    def _kin_move(self, q: np.ndarray, target: np.ndarray, obj: np.ndarray):
        """The kinematic move q -> target (N, 7): the largest collision-free fraction of it among 1, 1/2 and
        1/4, else none (the arm stays), roughly where a physical arm would stop on contact.
        Returns (new q (N, 7), its geometry)."""
        T, R7, tool = self._geom(target)
        new, todo = target.copy(), ~self._collision_free(T, obj)
        for f in (0.5, 0.25, 0.0):  # 0: stay (q itself is feasible)
            if not todo.any():
                break
            idx = np.flatnonzero(todo)
            cand = q[idx] + f * (target[idx] - q[idx])
            g = self._geom(cand)
            ok = self._collision_free(g[0], obj[idx]) if f > 0 else np.ones(len(idx), bool)
            sel = idx[ok]
            new[sel], T[sel], R7[sel], tool[sel] = cand[ok], g[0][ok], g[1][ok], g[2][ok]
            todo[sel] = False
        return new, (T, R7, tool)

    def _obs_rows(self, q, R7, tool, obj) -> np.ndarray:
        """(N, 19) float32 observations, Sec. 5.1 "State"."""
        Ree = R7 @ RY_PI
        pt, Rt = self.target_pose(obj)
        rel = Ree.transpose(0, 2, 1) @ Rt
        return np.concatenate([q, tool, euler(Ree), pt - tool, euler(rel)], axis=1).astype(np.float32)

    def _split(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return s[..., :7], s[..., 7:]

    def is_feasible(self, start) -> bool:
        s = np.asarray(start, dtype=np.float64)
        if s.shape != (self.start_dim,) or not np.all(np.isfinite(s)):
            return False
        q, obj = self._split(s)
        current = np.array_equal(q, self.q) and np.array_equal(obj, self.obj)
        if current and self.cfg.fidelity == "kinematic":
            return True  # the current kinematic state was checked when it was set (SampleNearby asks often)
        if np.any(q < Q_LOW) or np.any(q > Q_HIGH) or not self._obj_ok(obj):
            return False
        return bool(self._collision_free(fk(q), obj[None])[0])

    # ----- start-state API --------------------------------------------------------------------------------
    def _check_start(self, start) -> np.ndarray:
        s = np.asarray(start, dtype=np.float64)
        if s.shape != (self.start_dim,):
            raise ValueError(f"start must have shape ({self.start_dim},) = {self.start_layout}, "
                             f"got {s.shape}")
        if not np.all(np.isfinite(s)):
            raise ValueError(f"start must be finite, got {s}")
        if not self.is_feasible(s):
            raise ValueError(f"start {np.round(s, 4)} is infeasible: a joint outside its limits, the object "
                             f"off its region, or the gripper in collision with the table or the target")
        return s

    def get_start(self) -> np.ndarray:
        return np.concatenate([self.q, self.obj]).astype(np.float64)

    def goal_starts(self) -> np.ndarray:
        qs = [self.GOAL_Q.copy()]
        for j in self.GOAL_JOINTS:
            for d in (-0.03, 0.03):
                qs.append(self.GOAL_Q.copy())
                qs[-1][j] += d
        return np.array([np.concatenate([q, self._default_obj()]) for q in qs])

    def eval_start(self, level: str, variable: bool, rng: np.random.Generator | None = None) -> np.ndarray:
        """A test start: the level's arm pose (perturbed if variable) and, where the task randomizes its object,
        an object pose drawn from rng. Fixed experiments fix the arm, not the grasp cube. Reset with
        options={"start": s, "keep_object": True} to play exactly this episode (evaluate.py does)."""
        if level not in self.EVAL_Q:
            raise ValueError(f"level must be one of {sorted(self.EVAL_Q)}, got {level!r}")
        base = np.concatenate([self.EVAL_Q[level], self._default_obj()])
        rng = rng if rng is not None else self.np_random
        if not variable:
            return self.draw_objects(base[None], rng)[0]
        for _ in range(1000):  # rejection: the perturbed arm must stay feasible
            s = base.copy()
            s[:7] += rng.uniform(-self.cfg.perturbation, self.cfg.perturbation, size=7)
            if self.is_feasible(s):
                return self.draw_objects(s[None], rng)[0]
        raise RuntimeError("no feasible perturbation of the eval start found in 1000 draws")

    def _default_start(self) -> np.ndarray:
        return np.concatenate([self.HOME_Q, self._default_obj()])

    # ----- Gymnasium API ------------------------------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        _, R7, tool = self._g  # cached geometry of the current q, (1, .) rows
        return self._obs_rows(self.q[None], R7, tool, self.obj[None])[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        if options.get("start") is not None:
            s = self._check_start(options["start"])
        else:
            s = self._default_start()
        if self.random_object and not options.get("keep_object", False):
            s = self.draw_objects(s[None], self.np_random)[0]  # the curriculum fixes the arm, not the cube
        self.q, self.obj = (v.copy() for v in self._split(s))
        self._g = self._geom(self.q[None])
        if self.cfg.fidelity == "physics":
            self._pose_world()
        return self._obs(), {"is_success": False}

    def _check_action(self, a: np.ndarray, shape: tuple) -> np.ndarray:
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape}, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a}")
        return np.minimum(np.maximum(a, -1.0), 1.0)  # np.clip, without its per-call overhead on 7 numbers

    def step(self, action):
        a = self._check_action(np.asarray(action, dtype=np.float64), (7,))
        target = np.minimum(np.maximum(self.q + ACTION_SCALE * a, Q_LOW), Q_HIGH)
        obj = self.obj[None]
        if self.cfg.fidelity == "kinematic":
            q, self._g = self._kin_move(self.q[None], target[None], obj)
            self.q = q[0]
        else:  # the same collision filter on the command, then the dynamics: the motors never push into
            # the table or the target on purpose (a rejected command holds the measured joints)
            safe, _ = self._kin_move(self.q[None], target[None], obj)
            self._physics_move(safe[0])
            obj = self.obj[None]
            self._g = self._geom(self.q[None])
        _, R7, tool = self._g
        success, terminated = False, False
        if self.attempt_condition(R7, tool, obj)[0]:
            terminated = True
            success = self.attempt()
        return self._obs(), float(success), terminated, False, {"is_success": success}

    def attempt(self) -> bool:
        """The attempt from the current state (close-and-lift / grasp-and-pull / release)."""
        if self.cfg.fidelity == "kinematic":
            _, R7, tool = self._g
            return bool(self.success_predicate(R7, tool, self.obj[None])[0])
        # the arm first comes to rest where it is (0.1 s): the attempt starts still, as it does from a reset
        self._motor(self._read_q(), FINGERS_OPEN)
        self._sim(SETTLE)
        ok = self._physics_attempt()
        self._pose_world()  # the attempt moved the arm and the object: back to the state before it
        return ok

    # ----- the batched interface (prcg_minimal/lanes.py): kinematic steps of many states at once -------------------
    def batch_obs(self, starts: np.ndarray) -> np.ndarray:
        """(N, 19) observations of the start vectors (N, start_dim); the env's own state is untouched."""
        s = np.asarray(starts, dtype=np.float64)
        q, obj = self._split(s)
        _, R7, tool = self._geom(q)
        return self._obs_rows(q, R7, tool, obj)

    def batch_step(self, starts: np.ndarray, actions: np.ndarray):
        """step() for N states at once, kinematic fidelity only, as a pure function of the start vectors:
        (next starts (N, d), obs (N, 19), reward (N,), terminated (N,), success (N,)). Same rules as step():
        a colliding move is shortened or rejected, so every returned state is feasible (the given starts
        are trusted, not re-checked)."""
        if not self.batched:
            raise RuntimeError("batch_step needs fidelity='kinematic' (physics states live in PyBullet)")
        s = np.asarray(starts, dtype=np.float64)
        if s.ndim != 2 or s.shape[1] != self.start_dim:
            raise ValueError(f"starts must have shape (N, {self.start_dim}), got shape {s.shape}")
        a = self._check_action(np.asarray(actions, dtype=np.float64), (len(s), 7))
        q, obj = self._split(s)
        target = np.minimum(np.maximum(q + ACTION_SCALE * a, Q_LOW), Q_HIGH)
        q, (_, R7, tool) = self._kin_move(q, target, obj)
        term = self.attempt_condition(R7, tool, obj)
        succ = term & self.success_predicate(R7, tool, obj)
        nxt = np.concatenate([q, obj], axis=1)
        return nxt, self._obs_rows(q, R7, tool, obj), succ.astype(np.float64), term, succ

    # ----- PyBullet world (physics mode; rendering) -------------------------------------------------------
    def _build_world(self) -> None:
        cid = p.connect(p.DIRECT)
        self._cid = cid
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=cid)
        p.setGravity(0, 0, -10, physicsClientId=cid)
        p.setTimeStep(1.0 / 240.0, physicsClientId=cid)
        self._robot = p.loadSDF("kuka_iiwa/kuka_with_gripper2.sdf", physicsClientId=cid)[0]
        p.resetBasePositionAndOrientation(self._robot, [-0.1, 0, 0.07], [0, 0, 0, 1], physicsClientId=cid)
        self._table = p.loadURDF("table/table.urdf", [0.5, 0, TABLE_TOP - 0.625], physicsClientId=cid)
        tray = p.loadURDF("tray/traybox.urdf", [0.8, 0.32, TABLE_TOP], globalScaling=0.5, physicsClientId=cid)
        p.setCollisionFilterGroupMask(tray, -1, 0, 0, physicsClientId=cid)  # decoration only
        self._build_objects()
        self._pose_world()

    def _pose_world(self) -> None:
        cid = self._cid
        for j in range(7):
            p.resetJointState(self._robot, j, self.q[j], physicsClientId=cid)
        for j, v in FINGERS_OPEN.items():
            p.resetJointState(self._robot, j, v, physicsClientId=cid)
        self._motor(self.q, FINGERS_OPEN)  # resetJointState keeps old motor targets: set them too
        self._pose_objects()

    def _motor(self, q: np.ndarray, fingers: dict, finger_force: float = 10.0) -> None:
        cid = self._cid
        p.setJointMotorControlArray(self._robot, list(range(7)), p.POSITION_CONTROL, targetPositions=list(q),
                                    forces=[200.0] * 7, physicsClientId=cid)
        p.setJointMotorControlArray(self._robot, list(fingers), p.POSITION_CONTROL,
                                    targetPositions=list(fingers.values()),
                                    forces=[finger_force] * len(fingers), physicsClientId=cid)

    def _sim(self, n: int) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self._cid)

    def _read_q(self) -> np.ndarray:
        return np.array([s[0] for s in p.getJointStates(self._robot, range(7), physicsClientId=self._cid)])

    def _physics_move(self, target: np.ndarray) -> None:
        self._motor(target, FINGERS_OPEN)
        self._sim(self.cfg.substeps)
        self.q = np.clip(self._read_q(), Q_LOW, Q_HIGH)
        self._read_objects()

    def _close_gripper(self):
        """The first half of the grasp and door attempts: close the fingers for 0.25 s, arm held still.
        Returns link 7's world pose (position, quaternion) for the motion that follows."""
        self._motor(self.q, FINGERS_CLOSED, finger_force=30.0)
        self._sim(60)
        return p.getLinkState(self._robot, 6, physicsClientId=self._cid)[4:6]

    def _ik(self, pos: np.ndarray, orn) -> np.ndarray:
        sol = p.calculateInverseKinematics(self._robot, 6, list(pos), orn, lowerLimits=list(Q_LOW),
                                           upperLimits=list(Q_HIGH), jointRanges=list(Q_HIGH - Q_LOW),
                                           restPoses=list(self.q), maxNumIterations=100,
                                           physicsClientId=self._cid)
        return np.array(sol[:7])

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._cid is None:
            self._build_world()
        elif self.cfg.fidelity == "kinematic":
            self._pose_world()  # the kinematic state lives in numpy: copy it into the PyBullet world
        h, w = self.cfg.render_size
        target, dist, yaw, pitch = self.CAMERA
        view = p.computeViewMatrixFromYawPitchRoll(target, dist, yaw, pitch, 0, 2, physicsClientId=self._cid)
        proj = p.computeProjectionMatrixFOV(60, w / h, 0.05, 5.0, physicsClientId=self._cid)
        img = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=self._cid)[2]
        return np.asarray(img, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()  # RGBA -> RGB

    def close(self):
        if self._cid is not None:
            p.disconnect(physicsClientId=self._cid)
            self._cid = None



def _with_j26(q: np.ndarray, j2: float, j6: float) -> np.ndarray:
    out = q.copy()
    out[1], out[5] = j2, j6
    return out


def _lerp_levels(goal: np.ndarray, home: np.ndarray) -> dict:
    """near / mid / far test starts: a quarter, half and all of the joint-space way from goal to home."""
    return {lv: goal + f * (home - goal) for lv, f in (("near", 0.25), ("mid", 0.5), ("far", 1.0))}


def _box_shape(cid: int, color, offsets) -> tuple[int, int]:
    """A compound collision shape and its visual from boxes [(half extents, position)]."""
    halves, poss = [list(h) for h, _ in offsets], [list(q) for _, q in offsets]
    col = p.createCollisionShapeArray([p.GEOM_BOX] * len(offsets), halfExtents=halves,
                                      collisionFramePositions=poss, physicsClientId=cid)
    vis = p.createVisualShapeArray([p.GEOM_BOX] * len(offsets), halfExtents=halves, visualFramePositions=poss,
                                   rgbaColors=[color] * len(offsets), physicsClientId=cid)
    return col, vis


# ----- grasp: pick up a 5 cm cube ------------------------------------------------------------------------
class KukaGraspEnv(KukaEnv):
    """Pick up the cube: the attempt closes the gripper, lifts 0.25 m; success if the cube rose 0.1 m."""

    start_dim = 10
    start_layout = "7 joint angles + cube x, y, yaw"
    GOAL_Q = np.array([0.006418, 1.134464, -0.011401, -1.589317, 0.005379, 0.436332, -0.006539])
    HOME_Q = np.array([0.006418, 0.413184, -0.011401, -1.589317, 0.005379, 1.137684, -0.006539])
    # near / mid / far: joints 2 and 6 between the goal and the home pose (the authors' environment code)
    EVAL_Q: ClassVar[dict] = {"near": _with_j26(GOAL_Q, 0.916298, 0.654498),
                              "mid": _with_j26(GOAL_Q, 0.785398, 0.785398), "far": HOME_Q.copy()}
    HALF = 0.025  # cube half size (cube_small.urdf)
    # the cube's region, (x, y, yaw): PRCG Sec. 2, 0.45 <= x <= 0.55, -0.05 <= y <= 0.05, random yaw. The goal
    # pose's tool point, where goal starts put the cube, lies inside it at (0.537, 0.018).
    OBJ_LOW, OBJ_HIGH = np.array([0.45, -0.05, -math.pi]), np.array([0.55, 0.05, math.pi])
    TRIGGER_HEIGHT = 0.08  # attempt when the tool point is this close to the table top
    # success predicate tolerances (m, rad), link-7 frame: fitted to the physics outcomes of the attempts trained
    # policies make (seed-0 runs' attempt states on calibration starts, `python benchmarks/fidelity_agreement.py
    # --calibrate grasp --from-attempts CSV --fit-seeds 0`) and checked on the seed-1 runs' attempts (docs/design.md)
    TOL: ClassVar[dict] = {"x": 0.0575, "y": 0.0473, "z_hi": 0.0525, "tilt": 0.2175}

    def _default_obj(self) -> np.ndarray:
        tool = self._geom(self.GOAL_Q[None])[2][0]  # the cube sits under the goal pose's tool point
        return np.array([tool[0], tool[1], 0.0])

    @property
    def random_object(self) -> bool:
        return self.cfg.random_object

    def draw_objects(self, starts: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The cube of each start (N, 10) drawn anew: centre uniform in the paper's 10 cm square, yaw uniform in
        [-pi, pi). A cube that would overlap the gripper of
        that arm pose is drawn again (up to 50 times; a start whose arm leaves no room keeps its own cube, which
        was feasible): near the table, cubes under the fingers are therefore a little rarer than elsewhere."""
        if not self.random_object:
            return starts
        out = np.array(starts, dtype=np.float64)  # (N, 10), a copy
        T = fk(out[:, :7])
        lo, hi = self.OBJ_LOW, self.OBJ_HIGH
        todo = np.arange(len(out))
        for _ in range(50):
            cand = rng.uniform(lo, hi, size=(len(todo), 3))
            ok = self._collision_free(T[todo], cand)
            out[todo[ok], 7:] = cand[ok]
            todo = todo[~ok]
            if not len(todo):
                break
        return out

    def goal_starts(self) -> np.ndarray:
        offsets = np.array([[0, 0, 0], [0.01, 0, 0], [-0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.2]])
        return np.concatenate([np.tile(self.GOAL_Q, (5, 1)), self._default_obj() + offsets], axis=1)

    def _obj_ok(self, obj: np.ndarray) -> bool:
        return 0.3 <= obj[0] <= 0.8 and -0.3 <= obj[1] <= 0.3 and -math.pi <= obj[2] <= math.pi

    def _cube(self, obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cube centres (N, 3) resting on the table and rotations (N, 3, 3) for obj rows (x, y, yaw);
        the last result is cached (a step asks three times)."""
        key = obj.tobytes()
        if getattr(self, "_cube_key", None) != key:
            c = np.empty((len(obj), 3))
            c[:, :2], c[:, 2] = obj[:, :2], TABLE_TOP + self.HALF
            self._cube_key, self._cube_val = key, (c, _rz(obj[:, 2]))
        return self._cube_val

    def _obstacles(self, obj):
        c, R = self._cube(obj)
        return c[:, None], R[:, None], np.full((1, 1, 3), self.HALF)

    def target_pose(self, obj):
        return self._cube(obj)

    def attempt_condition(self, R7, tool, obj):
        return tool[:, 2] < TABLE_TOP + self.TRIGGER_HEIGHT

    def success_predicate(self, R7, tool, obj):
        c, _ = self._cube(obj)
        d = ((c - tool)[:, None] @ R7)[:, 0]  # cube centre in the link-7 frame: x closes, z approaches
        tilt = _angle(-R7[:, 2, 2])  # approach axis vs straight down
        rel = np.arctan2(R7[:, 1, 0], R7[:, 0, 0]) - obj[:, 2]  # closing direction vs a cube face normal
        e = np.abs(np.mod(rel + math.pi / 4, math.pi / 2) - math.pi / 4)  # in [0, pi/4]
        ext = self.HALF * (np.cos(e) + np.sin(e))  # the turned cube's half extent along x and y
        t = self.TOL
        return ((np.abs(d[:, 0]) + ext < t["x"]) & (np.abs(d[:, 1]) + ext < t["y"]) & (d[:, 2] < t["z_hi"])
                & (tilt < t["tilt"]))

    def _build_objects(self) -> None:
        self._cube_id = p.loadURDF("cube_small.urdf", physicsClientId=self._cid)

    def _pose_objects(self) -> None:
        c = self._cube(self.obj[None])[0][0]
        orn = p.getQuaternionFromEuler([0, 0, self.obj[2]])
        p.resetBasePositionAndOrientation(self._cube_id, list(c), orn, physicsClientId=self._cid)
        p.resetBaseVelocity(self._cube_id, [0, 0, 0], [0, 0, 0], physicsClientId=self._cid)

    def _read_objects(self) -> None:
        pos, orn = p.getBasePositionAndOrientation(self._cube_id, physicsClientId=self._cid)
        self.obj = np.array([pos[0], pos[1], p.getEulerFromQuaternion(orn)[2]])

    def _physics_attempt(self) -> bool:
        cid = self._cid
        pos, orn = self._close_gripper()
        z0 = p.getBasePositionAndOrientation(self._cube_id, physicsClientId=cid)[0][2]
        for k in range(1, 11):  # lift 0.25 m in 10 IK waypoints, keeping the gripper's orientation
            q = self._ik(np.array(pos) + [0, 0, 0.025 * k], orn)
            self._motor(q, FINGERS_CLOSED, finger_force=30.0)
            self._sim(24)
        self._sim(30)
        z1 = p.getBasePositionAndOrientation(self._cube_id, physicsClientId=cid)[0][2]
        return z1 - z0 > 0.1



# ----- door: pull a hinged door open by its handle ---------------------------------------------------------
class KukaDoorEnv(KukaEnv):
    """Open the door past 15 degrees: the attempt closes the gripper on the handle and pulls along the arc.

    Our door: a 0.4 x 0.5 x 0.02 panel on a vertical hinge, a horizontal 0.12 m handle bar 0.07 m in front of
    it, placed so that the goal pose (the authors' environment code) holds the handle between the open fingers.
    """

    GOAL_Q = np.array([0.610865, 0.523599, -0.011401, -1.308997, 0.005379, 0.0, -0.006539])
    HOME_Q = KukaGraspEnv.HOME_Q.copy()
    EVAL_Q = _lerp_levels(GOAL_Q, HOME_Q)
    OPEN_ANGLE = 0.2618  # success: hinge beyond 15 degrees (the authors' environment code)
    CAMERA: ClassVar[tuple] = ([0.45, 0.3, 0.25], 1.5, -20, -20)
    STANDOFF, W, H, T = 0.07, 0.4, 0.5, 0.02  # handle-to-panel gap, panel width, height, thickness
    # calibrated like KukaGraspEnv.TOL (fit on the seed-0 and seed-1 runs' attempts, checked on seeds 3 and 4); a
    # low z_hi: physics loses most handles held near the fingertips
    TOL: ClassVar[dict] = {"x": 0.048, "y": 0.065, "z_lo": -0.04, "z_hi": 0.0229, "align": 0.5}

    def __init__(self, *args, **kwargs):
        _, R7, knob = self._geom(self.GOAL_Q[None])
        R7, self.knob = R7[0], knob[0]  # handle centre = the goal pose's tool point
        n = np.array([R7[0, 2], R7[1, 2], 0.0])
        self.n = n / np.linalg.norm(n)  # door normal, pointing away from the robot
        self.u = np.array([-self.n[1], self.n[0], 0.0])  # along the panel, towards the hinge
        self.R_door = np.stack([self.n, self.u, [0.0, 0.0, 1.0]], axis=1)  # door frame: columns n, u, z
        self.panel_c = self.knob + self.n * (self.STANDOFF + self.T / 2) + self.u * (self.W / 2 - 0.08)
        self.hinge = self.panel_c + self.u * self.W / 2
        # the closed door's boxes in the world, for the kinematic collisions
        self._boxes = _stack([(self.hinge + self.R_door @ c, self.R_door, h) for h, c in self._parts()])
        super().__init__(*args, **kwargs)

    def _parts(self) -> list:
        """The panel link's boxes (half extents, centre), door frame at the hinge: panel, bar, 2 posts."""
        pc, kb = self.R_door.T @ (self.panel_c - self.hinge), self.R_door.T @ (self.knob - self.hinge)
        hs = self.STANDOFF
        post = (hs / 2, 0.008, 0.008)
        return [((self.T / 2, self.W / 2, self.H / 2), pc), ((0.01, 0.06, 0.01), kb),
                (post, kb + [hs / 2, 0.05, 0]), (post, kb + [hs / 2, -0.05, 0])]

    def _obstacles(self, obj):
        return self._boxes

    def target_pose(self, obj):
        return self.knob[None], self.R_door[None]

    def attempt_condition(self, R7, tool, obj):
        rel = (tool - self.panel_c) @ self.R_door  # tool in the door frame: rel[:, 0] < 0 in front of it
        return ((rel[:, 0] > -self.STANDOFF - self.T / 2 - 0.02) & (np.abs(rel[:, 1]) < self.W / 2)
                & (np.abs(rel[:, 2]) < self.H / 2))

    def success_predicate(self, R7, tool, obj):
        d = ((self.knob - tool)[:, None] @ R7)[:, 0]  # handle centre in the link-7 frame
        align = _angle(np.abs(R7[:, :, 1] @ self.u))  # handle bar vs the fingers' width axis
        t = self.TOL
        return ((np.abs(d[:, 0]) < t["x"]) & (np.abs(d[:, 1]) < t["y"]) & (t["z_lo"] < d[:, 2])
                & (d[:, 2] < t["z_hi"]) & (align < t["align"]))

    def _build_objects(self) -> None:
        cid = self._cid
        parts = self._parts()  # the panel link's frame sits on the hinge with the door frame's axes
        col, vis = _box_shape(cid, [0.6, 0.4, 0.2, 1], parts)
        grey = [0.3, 0.3, 0.3, 1]
        post_c, post_v = _box_shape(cid, grey, [((0.02, 0.02, self.H / 2 + 0.02), (0, 0.02, 0))])
        orn = p.getQuaternionFromEuler([0, 0, math.atan2(self.n[1], self.n[0])])
        # hinge axis -z in the door frame, so that a positive angle swings the panel towards the robot
        self._door = p.createMultiBody(0, post_c, post_v, list(self.hinge), orn, linkMasses=[1.0],
                                       linkCollisionShapeIndices=[col], linkVisualShapeIndices=[vis],
                                       linkPositions=[[0, 0, 0]], linkOrientations=[[0, 0, 0, 1]],
                                       linkInertialFramePositions=[list(parts[0][1])],
                                       linkInertialFrameOrientations=[[0, 0, 0, 1]], linkParentIndices=[0],
                                       linkJointTypes=[p.JOINT_REVOLUTE], linkJointAxis=[[0, 0, -1]],
                                       physicsClientId=cid)
        # the door stop: a fixed bar behind the free edge, so pushing cannot open the door away from the robot
        stop_c, stop_v = _box_shape(cid, grey, [((0.01, 0.02, self.H / 2), (0, 0, 0))])
        stop = self.panel_c + self.n * (self.T / 2 + 0.012) - self.u * (self.W / 2 - 0.02)
        p.createMultiBody(0, stop_c, stop_v, list(stop), orn, physicsClientId=cid)

    def _pose_objects(self) -> None:
        p.resetJointState(self._door, 0, 0.0, 0.0, physicsClientId=self._cid)
        # a weak velocity motor as hinge friction, so the door does not swing freely
        p.setJointMotorControl2(self._door, 0, p.VELOCITY_CONTROL, targetVelocity=0, force=0.5,
                                physicsClientId=self._cid)

    def _physics_attempt(self) -> bool:
        cid = self._cid
        pos, orn = self._close_gripper()
        for k in range(1, 13):  # pull along the handle's arc about the hinge, to 0.48 rad in 12 waypoints
            th = -0.04 * k  # about +z; the hinge joint axis is -z
            Rz = _rz(th)
            tgt = self.hinge + Rz @ (np.array(pos) - self.hinge)
            o = p.multiplyTransforms([0, 0, 0], p.getQuaternionFromEuler([0, 0, th]), [0, 0, 0], orn)[1]
            self._motor(self._ik(tgt, o), FINGERS_CLOSED, finger_force=30.0)
            self._sim(24)
        self._sim(24)
        return p.getJointState(self._door, 0, physicsClientId=cid)[0] > self.OPEN_ANGLE


# ----- key: insert the key held in the gripper into the keyhole ---------------------------------------------
class KukaKeyEnv(KukaEnv):
    """Insert the key: the attempt lets go of the key above the hole; success if it drops in.

    Our key: a 0.014 x 0.014 x 0.12 bar fixed in the gripper along its approach axis, tip 0.1 m beyond the
    tool point. Our keyhole: a 0.2 x 0.2 x 0.1 block on the table with a 0.04 m square hole, under the key
    at the goal pose. Success (the authors' environment code): key tip within 0.05 of the hole in x-y and below its rim.
    """

    GOAL_Q = np.array([-0.03, 0.8848, -0.01, -1.4973, 0.0113, 0.7595, -0.0445])  # found by IK, gripper down
    HOME_Q = KukaGraspEnv.HOME_Q.copy()
    EVAL_Q = _lerp_levels(GOAL_Q, HOME_Q)
    GOAL_JOINTS = (4, 6)  # the wrist: moving the shoulder by 0.03 rad already misses the hole
    KEY_TIP, KEY_HALF, HOLE_HALF, DEPTH = 0.1, 0.007, 0.02, 0.1
    INSERTED = 0.08  # physics success: the key tip this far below the rim (the hole is 0.1 deep)
    TRIGGER_HEIGHT = 0.02  # attempt when the key tip is this close above the rim
    TOL: ClassVar[dict] = {"xy": 0.014, "tilt": 0.15, "h": 0.11}  # calibrated, see KukaGraspEnv.TOL
    # the gripper's spheres plus 8 along the key bar (link-7 frame x, y, z, r), from the fingers to the tip
    _KEY_BAR = [[0.0, TOOL[1], TOOL[2] + z, 0.0085] for z in np.linspace(0.0, 0.093, 8)]
    SPHERES = np.concatenate([_GRIPPER_SPHERES[:-1], _KEY_BAR, _GRIPPER_SPHERES[-1:]])

    def __init__(self, *args, **kwargs):
        _, R7, tool = self._geom(self.GOAL_Q[None])
        tip = self._tip(R7, tool)[0]
        self.hole = np.array([tip[0], tip[1], tip[2] - 0.005])  # centre of the hole's rim
        self._boxes = _stack([(c, np.eye(3), h) for c, h in self._walls()])
        super().__init__(*args, **kwargs)

    def _walls(self) -> list:
        """The block as 4 walls around the hole (the table is its floor): (centre, half extents)."""
        a, h, hz = self.HOLE_HALF, 0.1, self.DEPTH / 2
        c = self.hole - [0, 0, hz]
        w = (h - a) / 2
        return [(c + [a + w, 0, 0], (w, h, hz)), (c - [a + w, 0, 0], (w, h, hz)),
                (c + [0, a + w, 0], (a, w, hz)), (c - [0, a + w, 0], (a, w, hz))]

    def _obstacles(self, obj):
        return self._boxes

    def _tip(self, R7, tool) -> np.ndarray:
        return tool + R7[:, :, 2] * self.KEY_TIP

    def target_pose(self, obj):
        return self.hole[None], np.eye(3)[None]

    def attempt_condition(self, R7, tool, obj):
        return self._tip(R7, tool)[:, 2] < self.hole[2] + self.TRIGGER_HEIGHT

    def success_predicate(self, R7, tool, obj):
        tip = self._tip(R7, tool)
        off = np.abs(tip[:, :2] - self.hole[:2]).max(1)  # the hole is square: both offsets in the clearance
        t = self.TOL
        return (off < t["xy"]) & (_angle(-R7[:, 2, 2]) < t["tilt"]) & (tip[:, 2] - self.hole[2] < t["h"])

    def _build_objects(self) -> None:
        cid = self._cid
        col, vis = _box_shape(cid, [0.2, 0.3, 0.6, 1], [(h, c - self.hole) for c, h in self._walls()])
        p.createMultiBody(0, col, vis, list(self.hole), physicsClientId=cid)
        kc, kv = _box_shape(cid, [0.9, 0.8, 0.1, 1], [((self.KEY_HALF, self.KEY_HALF, 0.06), (0, 0, 0))])
        self._key = p.createMultiBody(0.05, kc, kv, physicsClientId=cid)
        for j in range(-1, 14):  # the key is held by a constraint, not by finger contacts
            p.setCollisionFilterPair(self._robot, self._key, j, -1, 0, physicsClientId=cid)
        self._grip = None

    def _key_pose(self):
        _, R7, tool = self._g
        c = tool[0] + R7[0, :, 2] * (self.KEY_TIP - 0.06)  # the bar's centre
        return c, p.getQuaternionFromEuler(euler(R7[0]).tolist())

    def _pose_objects(self) -> None:
        cid = self._cid
        if self._grip is not None:
            p.removeConstraint(self._grip, physicsClientId=cid)
        c, orn = self._key_pose()
        p.resetBasePositionAndOrientation(self._key, list(c), orn, physicsClientId=cid)
        p.resetBaseVelocity(self._key, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        com = p.getLinkState(self._robot, 6, computeForwardKinematics=True, physicsClientId=cid)[0:2]
        inv = p.invertTransform(*com)
        rel = p.multiplyTransforms(inv[0], inv[1], list(c), orn)  # key pose in link 7's inertial frame
        self._grip = p.createConstraint(self._robot, 6, self._key, -1, p.JOINT_FIXED, [0, 0, 0], rel[0],
                                        [0, 0, 0], rel[1], physicsClientId=cid)
        p.changeConstraint(self._grip, maxForce=500, physicsClientId=cid)

    def _physics_attempt(self) -> bool:
        cid = self._cid
        p.removeConstraint(self._grip, physicsClientId=cid)
        self._grip = None
        self._sim(120)  # let go: the key falls for 0.5 s
        pos, orn = p.getBasePositionAndOrientation(self._key, physicsClientId=cid)
        R = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        ends = np.array(pos) + np.outer([1.0, -1.0], R[:, 2] * 0.06)
        tip = ends[np.argmin(ends[:, 2])]  # the lower end of the bar
        # inserted: within 0.05 of the hole in x-y (the authors' environment code) and nearly at the bottom of the
        # hole; a key lying on the block top also reads "below the rim" by its contact penetration: needs a depth
        return float(np.hypot(*(tip[:2] - self.hole[:2]))) < 0.05 and tip[2] < self.hole[2] - self.INSERTED
