"""The start-state API of RCG for any Gymnasium MuJoCo env: reset to a given state, read it back, sparse reward.

Project dependencies: none (gymnasium, numpy and mujoco; copy this file alone into another project).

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
- Many states at once: given `is_terminal`, the inner env's own termination as a function env -> bool (its
  step() computes it inline, so the wrapper cannot read it off a state), the env offers batch_step(states,
  actions) and batch_obs(states): one mujoco.rollout call moves every lane frame_skip physics steps, then the
  termination, the success and the observation are read at each returned state. RCG's walks and rollouts
  (lanes.py) then step hundreds of states per call instead of one copy of the env per lane. It holds only where
  the inner step() is MuJoCo's physics and nothing more, so construction compares batch_step with step() on
  random walks from the goal states and refuses a mismatch in one line (a velocity clip in step(), actuator
  activations the start vector does not carry, an is_terminal unlike the env's own). extra_dim must be 0 there.
"""
from __future__ import annotations

import numbers
import warnings
from collections.abc import Callable

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from mujoco import rollout

LEVELS = ("near", "mid", "far")  # the distances of the six experiments' starts (eval_starts' keys)


class StartStateEnv(gym.Env):
    """A MuJoCo env with the start-state API (see the module docstring for every parameter's meaning)."""

    def __init__(self, env, goal_states, is_success: Callable, is_feasible: Callable | None = None,
                 perturb_scale: float = 0.05, eval_starts: dict | None = None, terminate_on_success: bool = True,
                 extra_dim: int = 0, get_extra: Callable | None = None,
                 set_extra: Callable | None = None, sim=None, observe: Callable | None = None,
                 start_sampler: Callable | None = None, is_terminal: Callable | None = None):
        if not isinstance(getattr(env, "unwrapped", None), gym.Env):
            raise ValueError(f"env must be a Gymnasium env (gym.make(...)); got {type(env).__name__}")
        base = env.unwrapped if sim is None else sim
        if not callable(getattr(base, "set_state", None)) or not hasattr(base, "data"):
            raise ValueError(f"StartStateEnv needs a MuJoCo env with set_state(qpos, qvel); "
                             f"{type(base).__name__} has none")
        if not callable(is_success):
            raise ValueError(f"is_success must be a function env -> bool (your success predicate); got {is_success!r}")
        for name, fn in (("is_feasible", is_feasible), ("start_sampler", start_sampler), ("observe", observe),
                         ("is_terminal", is_terminal)):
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
        if extra_dim and is_terminal is not None:
            raise ValueError("is_terminal (batched stepping) needs extra_dim 0: mujoco.rollout carries qpos and qvel "
                             "only")
        self.inner, self.sim = env, base
        self.nq, self.nv, self.extra_dim = base.model.nq, base.model.nv, int(extra_dim)
        self.start_dim = self.nq + self.nv + self.extra_dim
        self.start_layout = f"qpos ({self.nq}), qvel ({self.nv})" + (f", extra ({extra_dim})" if extra_dim else "")
        model = base.model  # the limited slide and hinge joints (one qpos each): joint ids, qpos addresses, ranges
        j = np.array([j for j in np.flatnonzero(model.jnt_limited.astype(bool)) if model.jnt_type[j] in (2, 3)], int)
        self._limits = (j, model.jnt_qposadr[j], model.jnt_range[j, 0], model.jnt_range[j, 1])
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
        self._is_terminal, self.batched = is_terminal, is_terminal is not None  # lanes.py reads `batched`
        if self.batched:
            self._check_batching()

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
        joints, addr, lo, hi = self._limits
        q = s[addr]
        bad = np.flatnonzero((q < lo) | (q > hi))
        if not len(bad):
            return ""
        k = bad[0]
        name = self.sim.model.joint(int(joints[k])).name or f"#{joints[k]}"
        return f"joint {name!r} at {q[k]:.4g}, outside its range [{lo[k]:.4g}, {hi[k]:.4g}]"

    def is_feasible(self, s) -> bool:
        """Finite, the right length, every limited joint inside its range, and is_feasible(s) where one is given."""
        s = np.asarray(s, dtype=np.float64).reshape(-1)
        return len(s) == self.start_dim and bool(self.batch_feasible(s[None])[0])

    def batch_feasible(self, states: np.ndarray) -> np.ndarray:
        """(k,) is_feasible of each of k states (k, start_dim), the joint ranges checked for all rows at once
        (a MuJoCo step can leave a joint's range: its limits are soft)."""
        states = np.asarray(states, dtype=np.float64)
        _, addr, lo, hi = self._limits
        q = states[:, addr]
        ok = np.isfinite(states).all(axis=1) & ((q >= lo) & (q <= hi)).all(axis=1)
        if self._is_feasible is not None:
            ok &= np.array([bool(ok_i) and bool(self._is_feasible(s)) for ok_i, s in zip(ok, states)], dtype=bool)
        return ok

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

    # --- many states at once (lanes.py): batch_obs, batch_step (batch_feasible: above) -------------------------
    def _observe_now(self) -> np.ndarray:
        obs = self._observe(self) if self._observe is not None else self.sim._get_obs()
        return self._obs(obs)

    def batch_obs(self, starts: np.ndarray) -> np.ndarray:
        """(k, obs_dim) the observation at each of the starts (k, start_dim), as reset() gives it."""
        out = []
        for s in np.asarray(starts, dtype=np.float64):
            self._put(s)
            out.append(self._observe_now())
        return np.stack(out)

    def batch_step(self, starts: np.ndarray, actions: np.ndarray):
        """One step of each of k states (k, start_dim) under actions (k, act_dim), in one mujoco.rollout call:
        -> (states, obs, reward, terminated, success), each with k rows, as step() gives them from there.
        Needs is_terminal (construction checked it against step())."""
        if not self.batched:
            raise RuntimeError("batch_step needs is_terminal (the inner env's own termination), given at construction")
        model, n_frames = self.sim.model, self.sim.frame_skip
        if not hasattr(self, "_scratch"):  # rollout's scratch MjData (the loop below moves the sim's own)
            self._scratch = mujoco.MjData(model)
            spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
            self._template = np.zeros(mujoco.mj_stateSize(model, spec))
            mujoco.mj_getState(model, self.sim.data, self._template, spec)  # time, act, mocap: as the sim has them
            self._q0 = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME)  # qpos, then qvel, after time
        starts = np.asarray(starts, dtype=np.float64)
        q0, qv = self._q0, self.nq + self.nv
        init = np.tile(self._template, (len(starts), 1))
        init[:, q0:q0 + qv] = starts[:, :qv]
        # Gymnasium's step holds the action for frame_skip physics steps (do_simulation): (k, frame_skip, nu)
        ctrl = np.repeat(np.asarray(actions, dtype=np.float64).reshape(len(starts), 1, -1), n_frames, axis=1)
        state, _ = rollout.rollout(model, self._scratch, init, ctrl)       # (k, frame_skip, nstate)
        new = state[:, -1, q0:q0 + qv].copy()
        obs, term, succ = [], np.zeros(len(starts), bool), np.zeros(len(starts), bool)
        data = self.sim.data
        for i, s in enumerate(new):  # the predicates read the simulator: put it at each returned state
            # what set_state does (qpos, qvel, mj_forward), without its per-call checks
            data.qpos[:], data.qvel[:] = s[:self.nq], s[self.nq:]
            mujoco.mj_forward(model, data)
            obs.append(self._observe_now())
            term[i], succ[i] = bool(self._is_terminal(self)), bool(self._is_success(self))
        term |= succ & self.terminate_on_success
        return new, np.stack(obs), succ.astype(np.float64), term, succ

    def _check_batching(self, walks: int = 4, steps: int = 50) -> None:
        """batch_step against step() on random walks from the goal states, their actions from a generator of its
        own (seed 0, not the env's); a mismatch is refused in one line. The inner env's reset here is overwritten by
        the start, as in every reset()."""
        rng, low, high = np.random.default_rng(0), self.action_space.low, self.action_space.high
        self.inner.reset()  # a wrapped inner env refuses step() before its first reset
        for w in range(walks):
            s = self.goal[w % len(self.goal)]
            for t in range(steps):
                a = rng.uniform(low, high).astype(self.action_space.dtype)
                b_state, b_obs, _, b_term, b_succ = (x[0] for x in self.batch_step(s[None], a[None]))
                self._put(s)
                obs, _, term, _, info = self.step(a)
                state, where = self.state(), f"on a random walk from goal_states[{w % len(self.goal)}], step {t}"
                if not np.allclose(b_state, state, rtol=1e-7, atol=1e-9) or not np.allclose(
                        b_obs, obs, rtol=1e-6, atol=1e-8):
                    raise ValueError(f"is_terminal given, but batch_step (mujoco.rollout) reached another state or "
                                     f"observation than step() {where}: the inner step() does more than MuJoCo's "
                                     "physics, or the state holds more than qpos and qvel; leave is_terminal out")
                if (b_term, b_succ) != (term, info["is_success"]):
                    raise ValueError(f"is_terminal given, but it says terminated={b_term} where step() says "
                                     f"{term} {where}: is_terminal must be the inner env's own termination")
                if term and not info["is_success"]:  # through a success (the goal region), as RCG's walks go
                    break
                s = state

    def render(self):
        return self.inner.render()

    def close(self):
        self.inner.close()
