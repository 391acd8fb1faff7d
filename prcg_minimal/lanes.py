"""Lanes: many walks or episodes side by side, the batched stepping RCG's walks and rollouts run on.

Project dependencies: prcg_minimal.ppo (copy ppo.py beside this file; the import falls back to
`ppo`).

SampleNearby's walks (rcg.sample_nearby, Procedure 1) and RCG's rollouts (collect_from_starts, Alg.
1 l. 8-9) each need many short runs from given starts. Both run them in waves:

    while the budget (M visited states, or n_steps env steps) is not reached:
      W <- enough runs for what is left, at the mean length so far           (wave_size)
      reset W lanes at W starts drawn uniformly                               (Lanes.reset)
      step every lane still running (one call where the env has batch_step)  (Lanes.step)
        (a lane stops early once its steps lie past the budget: budget_left)
      append the W runs in lane order
    cut the sequence at the budget

The runs are independent draws, so the sequence cut at the budget has the law of the one-lane loop's
(which runs them one after the other and stops at the budget), whatever the wave sizes; with one
lane it is that loop. Taking runs in the order they END would not: short runs end first, and the
long ones still running at the budget would be dropped (a bias toward states near the goal, and
toward short episodes).

An env with batch_step (the kinematic KUKA tasks, the point task, a MuJoCo task wrapped by
envs/start_state.py with is_terminal) steps any number of lanes in one call; any other env steps one
lane per copy of it (Lanes).
"""
from __future__ import annotations

import math

import numpy as np

if __package__:  # imported from the package
    from prcg_minimal import ppo
else:  # a copy beside its dependencies: their copies, even where the package is installed
    import ppo


def time_limit(env) -> int | None:
    """T_max of env: the max_episode_steps of its TimeLimit wrapper; None if it has none."""
    while env is not None:
        if getattr(env, "_max_episode_steps", None):
            return int(env._max_episode_steps)
        env = getattr(env, "env", None)
    return None


class Lanes:
    """Copies of one task side by side, each lane at a state of its own: what RCG's walks and
    rollouts step.

    An env that offers batch_step(states (k, d), actions (k, a)) -> (states, obs, reward,
    terminated, success) and batch_obs(states) -> obs, pure functions of the states (the kinematic
    KUKA tasks, the point task, a wrapped MuJoCo task through mujoco.rollout), moves any number of
    lanes in one call, and may offer batch_feasible(states) where a step can leave the feasible
    set. Any other env gives one lane per copy (`env` a list of copies; one env, one lane), each
    stepped through its own step(). A lane is reset at a start as reset(options={"start": s})
    does; step() reports the states the lanes reach (get_start()) where asked.

    Trap: batch_step never resets, so where the task draws its object anew at every reset (the grasp
    cube, env.random_object), reset() draws it here with env.draw_objects, from the caller's
    generator.
    """

    def __init__(self, env):
        self.envs = list(env) if isinstance(env, (list, tuple)) else [env]
        self.base = self.envs[0].unwrapped
        self.batched = (callable(getattr(self.base, "batch_step", None))
                        and bool(getattr(self.base, "batched", True)))
        self.capacity = math.inf if self.batched else len(self.envs)  # lanes that can run at once
        # a wrapped env's time limit (the walks step the unwrapped env: none)
        self.t_max = time_limit(self.envs[0])

    def reset(self, starts: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Lane i at starts[i] (k <= capacity lanes); -> their observations (k, obs_dim)."""
        self.age = np.zeros(len(starts), dtype=np.int64)
        if self.batched:
            draw = (getattr(self.base, "random_object", False)
                    and getattr(self.base, "draw_objects", None))
            self.states = draw(starts, rng) if draw else np.array(starts, dtype=np.float64)
            return np.asarray(self.base.batch_obs(self.states), dtype=np.float32)
        self.states = np.array(starts, dtype=np.float64)
        obs = [e.reset(options={"start": s})[0] for e, s in zip(self.envs, starts)]
        return np.stack(obs).astype(np.float32)

    def step(self, rows: np.ndarray, actions: np.ndarray, read_states: bool = False):
        """Lanes `rows` take `actions` (len(rows), act_dim): -> (obs, reward, terminated, truncated,
        success), each with len(rows) rows; read_states also stores the states they reach in
        self.states[rows]."""
        self.age[rows] += 1
        if self.batched:
            self.states[rows], obs, r, term, succ = self.base.batch_step(self.states[rows], actions)
            trunc = self.age[rows] >= self.t_max if self.t_max else np.zeros(len(rows), bool)
            return (np.asarray(obs, np.float32), r, np.asarray(term, bool), trunc,
                    np.asarray(succ, bool))
        out = []
        for i, a in zip(rows, actions):
            o, r, te, tr, info = self.envs[i].step(a)
            out.append((np.asarray(o, np.float32), float(r), bool(te), bool(tr),
                        bool(info.get("is_success", False))))
            if read_states:
                self.states[i] = self.envs[i].unwrapped.get_start()
        obs, r, term, trunc, succ = zip(*out)
        return np.stack(obs), np.array(r), np.array(term), np.array(trunc), np.array(succ)

    def feasible(self, rows: np.ndarray) -> np.ndarray:
        """(len(rows),) whether the states lanes `rows` reached are feasible starts: the env's
        batch_feasible where it has one (a MuJoCo step can leave a joint's range), else True where
        batch_step steps them (the kinematic steps never leave the feasible set), else
        env.is_feasible per state (a guard)."""
        check = getattr(self.base, "batch_feasible", None)
        if check is not None:
            return np.asarray(check(self.states[rows]), dtype=bool)
        if self.batched:
            return np.ones(len(rows), bool)
        return np.array([self.base.is_feasible(x) for x in self.states[rows]], dtype=bool)


def wave_size(remaining: int, done: int, per_item: float, longest: int, capacity: float) -> int:
    """How many walks or episodes the next wave runs side by side: enough for the `remaining` budget
    at the mean length so far (`done` items of `per_item` on average; none yet: all as long as
    `longest`); at least 1, at most `capacity`. Not more: the runs of a wave step side by side, so a
    run past the budget is stepped before the cut drops it (steps taken for nothing), while a short
    last wave costs only its few lanes' steps."""
    n = math.ceil(remaining / max(per_item if done else longest, 1e-9))
    return int(max(1, min(capacity, n)))


def budget_left(filled: int, length: np.ndarray, budget: int) -> np.ndarray:
    """(k,) which lanes of a wave may still take a step: lane i's next step would land at row filled
    + sum_{j < i} length_j + length_i of the result, where the lanes before it only grow, so once
    that reaches the budget every further step of lane i lies past it (a lane of the one-lane loop
    stops at the budget the same way)."""
    return filled + np.cumsum(length) < budget


def collect_from_starts(agent: ppo.Agent, env, n_steps: int, rng: np.random.Generator,
                        starts: np.ndarray) -> ppo.Batch:
    """RCG's rollout (Alg. 1, l. 8-9): exactly n_steps env steps of episodes that each begin at a
    start drawn uniformly from `starts` (N, start_dim), truncated at the env's time limit; the
    episode the budget cuts is bootstrapped. env: the env or a list of copies (see Lanes). -> the
    batch, ep_start the index of each start.

    Episodes run in waves, side by side, each to its end; a wave's episodes join the batch in lane
    order, so the batch is the one-lane loop's sequence of independent episodes cut at n_steps,
    whatever the wave sizes (one lane: that loop itself). Drawing the episodes in the order they END
    instead would favour short ones.
    """
    lanes = Lanes(env)
    space = lanes.envs[0].action_space
    t_max = lanes.t_max or n_steps
    policy, std = ppo.numpy_policy(agent.actor), agent.actor.log_std.detach().exp().numpy()
    # eps: (obs, act, rew, next obs, terminated, ended, success, start) per episode, in order
    eps, filled = [], 0
    while filled < n_steps:
        W = wave_size(n_steps - filled, len(eps), filled / max(1, len(eps)), t_max, lanes.capacity)
        k = rng.integers(len(starts), size=W)                          # each lane's start
        obs = lanes.reset(starts[k], rng)                              # (W, obs_dim)
        L = min(t_max, n_steps)
        buf_o, buf_n = (np.zeros((W, L, obs.shape[1]), np.float32) for _ in range(2))  # (W, L, obs)
        buf_a, buf_r = np.zeros((W, L, *space.shape), np.float32), np.zeros((W, L))
        length = np.zeros(W, np.int64)
        term, ended, succ = (np.zeros(W, bool) for _ in range(3))
        for t in range(L):
            rows = np.flatnonzero(~ended & budget_left(filled, length, n_steps))
            if len(rows) == 0:
                break
            noise = rng.standard_normal((len(rows), *space.shape))
            a = (policy(obs[rows]) + std * noise).astype(np.float32)
            # Trap: the log-prob is of the unclipped sample a; only the env sees the clipped action.
            o2, r, te, tr, su = lanes.step(rows, np.clip(a, space.low, space.high))
            buf_o[rows, t], buf_a[rows, t], buf_r[rows, t], buf_n[rows, t] = obs[rows], a, r, o2
            length[rows] += 1
            term[rows], ended[rows], succ[rows] = te, te | tr, su
            obs[rows] = o2
        for i in np.flatnonzero(length):
            n = length[i]
            eps.append((buf_o[i, :n], buf_a[i, :n], buf_r[i, :n], buf_n[i, :n], term[i], ended[i],
                        succ[i], k[i]))
            filled += n
    return _cut_batch(agent, eps, n_steps)


def _cut_batch(agent: ppo.Agent, eps: list, n_steps: int) -> ppo.Batch:
    """The episodes in order, cut at n_steps: an episode the budget stops before its end is cut
    (bootstrapped)."""
    parts, info, t0 = [], {k: [] for k in ("ep_t0", "ep_len", "ep_return", "ep_success", "ep_start",
                                           "ep_complete")}, 0
    for o, a, r, nx, term, ended, succ, k in eps:
        n = min(len(o), n_steps - t0)
        # Trap: plain Python bools here; `~True` is the int -2, which would turn the flags into
        # integer arrays that torch then reads as row indices, not masks
        complete = bool(ended) and n == len(o)
        end = np.zeros(n, bool)
        end[-1] = True
        parts.append((o[:n], a[:n], r[:n], end & bool(term) & complete, end, nx[:n],
                      end & (not complete)))
        values = (t0, n, float(r[:n].sum()), bool(succ and complete), int(k), bool(complete))
        for key, v in zip(info, values):
            info[key].append(v)
        t0 += n
        if t0 == n_steps:
            break
    obs, act, rew, term, ends, nxt, cut = (np.concatenate(x) for x in zip(*parts))
    return ppo.batch_of(agent, obs, act, rew, term, ends, nxt, cut, **info)
