"""The start-state API of RCG for any Gymnasium MuJoCo env: reset to a given state, read it back, sparse reward.

Project dependencies: none (gymnasium and numpy; copy this file alone into another project).

RCG (rcg.py) and the six experiments (evaluate.py) need from an env: reset(options={"start": s}), get_start(),
goal_starts(), is_feasible(s), info["is_success"], and for the experiments eval_start(level, variable, rng). A
MuJoCo env's state is its qpos and qvel, and set_state(qpos, qvel) puts the simulator anywhere, so one class gives
them to every such env:

    import gymnasium as gym, numpy as np
    from start_state import StartStateEnv

    base = gym.make("InvertedPendulum-v5").unwrapped
    upright = np.zeros(base.model.nq + base.model.nv)                  # a start: qpos, then qvel
    env = gym.wrappers.TimeLimit(StartStateEnv(
        base, goal_states=[upright],
        is_success=lambda env: abs(env.state()[1]) < 0.05,             # the pole upright
        perturb_scale=0.05), max_episode_steps=50)
    obs, info = env.reset(seed=0, options={"start": upright})
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert info["is_success"] == bool(reward)                          # the sparse 0/1 reward
    # rcg.RCGLearner(lambda: env, ppo_cfg, rcg_cfg, seed_seq) now grows a curriculum from `upright`

The class is the outermost env itself (not a gym.Wrapper), because rcg.py and evaluate.py reach the start-state API
through env.unwrapped. Decisions, each a parameter a user can change:
- A start is the vector [qpos, qvel] plus `extra_dim` numbers that get_extra / set_extra read and write (e.g. a
  goal-conditioned task's goal position). reset(options={"start": s}) resets the inner env (seeding it), then
  puts the simulator at s through set_state; without a start it draws one from `start_sampler(np_random)`
  (default: one of goal_states), which is how plain PPO trains from a chosen start distribution.
- The reward is the sparse indicator of is_success(self), and a success ends the episode (terminated) when
  terminate_on_success: RCG's R(pi, s0) is then the discounted probability of reaching the goal. The inner env's
  own termination (a fallen hopper) also ends it, with reward 0.
- Goal regions and SampleNearby: a success ends the episode, but rcg.sample_nearby's walks pass through it
  (rcg.RCGConfig.walk_through_success, on by default), so a success region wider than one step does not trap the
  walks at the goal; the env keeps its one rule (the first success ends the episode and pays 1), so a return
  stays at most 1.
- Where the simulator state lives: `sim` is the MujocoEnv whose qpos and qvel make the start (default
  env.unwrapped; a Gymnasium-Robotics maze keeps its point in env.unwrapped.point_env), and `observe(self)`
  builds the observation after a start is set (default sim._get_obs()).
- A goal-conditioned env's dict observation is flattened into one Box: observation, then desired goal.
- Feasible: finite, the right length, and qpos inside the model's joint ranges where they are limited, and
  is_feasible(s) where one is given; reset refuses a start outside a limited joint's range. A bad argument is
  refused at construction in one line naming it: every goal state and eval start is checked there, and each goal
  state must satisfy is_success (RCG grows its curriculum from them), which also tries the predicate's signature.
- info: the inner env's keys that start with "reward" (its dense reward terms, which the sparse task ignores)
  are dropped; info["is_success"] is the task's success.
- reset() without a start and without start_sampler begins at a goal state; the first step of such an episode
  warns (once): a baseline trained so succeeds at once and learns nothing.
- eval_start(level, variable, rng) needs eval_starts={"near": s, "mid": s, "far": s}: the fixed experiments start
  there, the variable ones add a uniform perturbation of +-perturb_scale to qpos.
"""
from __future__ import annotations

import numbers
import warnings
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

LEVELS = ("near", "mid", "far")  # the distances of the six experiments' starts (eval_starts' keys)


class StartStateEnv(gym.Env):
    """A MuJoCo env with the start-state API (see the module docstring for every parameter's meaning)."""

    def __init__(self, env, goal_states, is_success: Callable, is_feasible: Callable | None = None,
                 perturb_scale: float = 0.05, eval_starts: dict | None = None, terminate_on_success: bool = True,
                 extra_dim: int = 0, get_extra: Callable | None = None,
                 set_extra: Callable | None = None, sim=None, observe: Callable | None = None,
                 start_sampler: Callable | None = None):
        if not isinstance(getattr(env, "unwrapped", None), gym.Env):
            raise ValueError(f"env must be a Gymnasium env (gym.make(...)); got {type(env).__name__}")
        base = env.unwrapped if sim is None else sim
        if not callable(getattr(base, "set_state", None)) or not hasattr(base, "data"):
            raise ValueError(f"StartStateEnv needs a MuJoCo env with set_state(qpos, qvel); "
                             f"{type(base).__name__} has none")
        if not callable(is_success):
            raise ValueError(f"is_success must be a function env -> bool (your success predicate); got {is_success!r}")
        for name, fn in (("is_feasible", is_feasible), ("start_sampler", start_sampler), ("observe", observe)):
            if fn is not None and not callable(fn):
                raise ValueError(f"{name} must be a function or None; got {fn!r}")
        # one row per goal state, each checked on its own (a ragged list gets its row named, not numpy's error)
        rows = [] if goal_states is None else list(np.atleast_2d(goal_states)) if isinstance(
            goal_states, np.ndarray) else list(goal_states)
        if rows and all(np.isscalar(x) for x in rows):  # one start given as a flat list
            rows = [rows]
        if not rows or all(np.size(r) == 0 for r in rows):
            raise ValueError("goal_states must hold at least one start (a list of [qpos, qvel] vectors); got "
                             f"{goal_states!r}")
        if not (isinstance(perturb_scale, numbers.Real) and not isinstance(perturb_scale, bool)
                and np.isfinite(perturb_scale) and perturb_scale >= 0):
            raise ValueError(f"perturb_scale must be a finite number >= 0; got {perturb_scale!r}")
        if eval_starts is not None and (not isinstance(eval_starts, dict) or set(eval_starts) != set(LEVELS)):
            raise ValueError(f"eval_starts must be None or a dict of one start per level {LEVELS}; got "
                             f"{eval_starts!r}")
        if extra_dim and (get_extra is None or set_extra is None):
            raise ValueError("extra_dim > 0 needs both get_extra(env) and set_extra(env, values)")
        self.inner, self.sim = env, base
        self.nq, self.nv, self.extra_dim = base.model.nq, base.model.nv, int(extra_dim)
        self.start_dim = self.nq + self.nv + self.extra_dim
        self.start_layout = f"qpos ({self.nq}), qvel ({self.nv})" + (f", extra ({extra_dim})" if extra_dim else "")
        self.goal = np.stack([self._check_start(s, f"goal_states[{i}]") for i, s in enumerate(rows)])
        self._warned_goal_reset, self._unasked_goal = False, False
        self._is_success, self._is_feasible = is_success, is_feasible
        self.perturb_scale, self.eval_starts = float(perturb_scale), eval_starts
        self.terminate_on_success = terminate_on_success
        self._get_extra, self._set_extra, self._observe = get_extra, set_extra, observe
        self.start_sampler = start_sampler
        self.action_space = env.action_space
        obs_space = env.observation_space
        if isinstance(obs_space, spaces.Dict):  # observation, then desired goal
            dim = obs_space["observation"].shape[0] + obs_space["desired_goal"].shape[0]
            obs_space = spaces.Box(-np.inf, np.inf, (dim,), np.float64)
        self.observation_space = obs_space
        self.metadata = getattr(env, "metadata", {})
        for level in eval_starts or {}:
            self._check_start(eval_starts[level], f"eval_starts[{level!r}]")
        for i, g in enumerate(self.goal):  # RCG grows its curriculum from the goal states: each must be a success
            self._put(g)
            try:
                ok = self._is_success(self)
            except Exception as err:
                raise ValueError(f"is_success must be a function env -> bool, called with this StartStateEnv; at "
                                 f"goal_states[{i}] it raised {type(err).__name__}: {err}") from err
            if not ok:
                raise ValueError(f"goal_states[{i}] does not satisfy is_success: RCG grows its curriculum from the "
                                 "goal states, so each must count as a success (check the predicate, or the state)")

    # --- the start vector ---------------------------------------------------------------------------------
    def state(self) -> np.ndarray:
        """The current [qpos, qvel, extra] (what get_start returns)."""
        parts = [self.sim.data.qpos, self.sim.data.qvel]
        if self.extra_dim:
            parts.append(np.asarray(self._get_extra(self), dtype=np.float64).reshape(-1))
        return np.concatenate(parts).astype(np.float64)

    def get_start(self) -> np.ndarray:
        return self.state()

    def goal_starts(self) -> np.ndarray:
        return self.goal.copy()

    def _put(self, s: np.ndarray) -> None:
        """The simulator at the (checked) start s: qpos and qvel through set_state, the extra through set_extra."""
        self.sim.set_state(s[:self.nq], s[self.nq:self.nq + self.nv])
        if self.extra_dim:
            self._set_extra(self, s[self.nq + self.nv:])

    def _check_start(self, s, name: str = "start") -> np.ndarray:
        s = np.asarray(s, dtype=np.float64).reshape(-1)
        if len(s) != self.start_dim:
            raise ValueError(f"{name} must have {self.start_dim} numbers ({self.start_layout}); got {len(s)}")
        if not np.isfinite(s).all():
            raise ValueError(f"{name} must be finite; got {np.round(s, 4).tolist()}")
        out = self._outside_joint_range(s)
        if out:
            raise ValueError(f"{name} puts {out}")
        return s

    def _outside_joint_range(self, s) -> str:
        """'' where every limited joint's qpos lies inside its range, else which joint leaves it and where."""
        model = self.sim.model
        for j in np.flatnonzero(model.jnt_limited.astype(bool)):
            if model.jnt_type[j] not in (2, 3):  # slide and hinge joints carry one qpos with a range
                continue
            q, (lo, hi) = s[model.jnt_qposadr[j]], model.jnt_range[j]
            if not lo <= q <= hi:
                name = model.joint(j).name or f"#{j}"
                return f"joint {name!r} at {q:.4g}, outside its range [{lo:.4g}, {hi:.4g}]"
        return ""

    def is_feasible(self, s) -> bool:
        """Finite, the right length, every limited joint inside its range, and is_feasible(s) where one is given."""
        s = np.asarray(s, dtype=np.float64).reshape(-1)
        if len(s) != self.start_dim or not np.isfinite(s).all() or self._outside_joint_range(s):
            return False
        return bool(self._is_feasible(s)) if self._is_feasible is not None else True

    def eval_start(self, level: str, variable: bool, rng: np.random.Generator) -> np.ndarray:
        if not self.eval_starts or level not in self.eval_starts:
            raise ValueError(f"eval_start needs eval_starts={{'near': s, 'mid': s, 'far': s}}; got {self.eval_starts}")
        s = self._check_start(self.eval_starts[level], f"eval_starts[{level!r}]").copy()
        if variable:
            s[:self.nq] += rng.uniform(-self.perturb_scale, self.perturb_scale, self.nq)
        return s

    # --- the Gymnasium API --------------------------------------------------------------------------------
    def _obs(self, obs) -> np.ndarray:
        if isinstance(obs, dict):
            return np.concatenate([obs["observation"], obs["desired_goal"]]).astype(np.float64)
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = dict(options or {})
        obs, info = self.inner.reset(seed=seed)
        start = options.get("start")
        # RCG and the experiments always name a start; plain PPO does not, and would train at the goal (step warns)
        self._unasked_goal = start is None and self.start_sampler is None
        if start is None:
            start = (self.start_sampler(self.np_random) if self.start_sampler is not None
                     else self.goal[self.np_random.integers(len(self.goal))])
        self._put(self._check_start(start))
        if self._observe is not None:
            obs = self._observe(self)
        elif hasattr(self.sim, "_get_obs"):
            obs = self.sim._get_obs()
        obs = self._obs(obs)
        return obs, {**info, "is_success": bool(self._is_success(self))}

    def step(self, action):
        if self._unasked_goal and not self._warned_goal_reset:
            warnings.warn("StartStateEnv: an episode began at a goal state (reset() without a start and without "
                          "start_sampler): a policy trained this way succeeds at once and learns nothing; pass "
                          "start_sampler for a baseline", RuntimeWarning, stacklevel=2)
            self._warned_goal_reset = True
        obs, _, terminated, truncated, info = self.inner.step(action)
        success = bool(self._is_success(self))
        if success and self.terminate_on_success:
            terminated = True
        info = {k: v for k, v in info.items() if not k.startswith("reward")}  # the inner env's dense reward terms
        return self._obs(obs), float(success), bool(terminated), bool(truncated), {**info, "is_success": success}

    def render(self):
        return self.inner.render()

    def close(self):
        self.inner.close()
