"""Lockstep fast path of rcg.py: SampleNearby walks and PPO rollouts for many states at once.

Project dependencies: prcg_minimal.rcg, .ppo and .fast.folded (copy the three beside this file; the imports fall
back to `rcg` / `ppo` / `folded`).

An env that offers `batch_step(starts (N, d), actions (N, a)) -> (next_starts, obs, reward, terminated,
success)` and `batch_obs(starts) -> obs`, pure functions of the start vectors (the kinematic KUKA tasks and
the point task), can move many walks and episodes with one numpy call:
    SampleNearby   W = ceil(M / T_B) walkers move at once; a walker that terminates or reaches T_B restarts
                   from a seed drawn anew; the first M visited states count (Procedure 1's M)
    rollouts       LANES episodes side by side, each from a start drawn uniformly, truncated at T_max; they
                   are stored in the order they end and the one that crosses n_steps is cut there
    the policy     the actor's mean folded into fewer numpy layers, on all lanes at once (folded.py)
Same distributions as rcg.sample_nearby and ppo.collect, in another order of random draws (tests compare the
start distributions, the returns per start and the success rates against the plain path). Where the task draws
its object anew at every reset (the grasp cube), a walk or an episode draws it at its start here
(env.draw_objects), since batch_step never resets.

LockstepLearner is rcg.RCGLearner with these two methods in place of the plain ones (it falls back to them
for an env without batch_step, such as the physics fidelity).
"""
from __future__ import annotations

import math

import numpy as np
import torch

if __package__:  # imported from the package
    from prcg_minimal import ppo, rcg
    from prcg_minimal.fast.folded import folded_mean
else:  # a copy beside its dependencies: their copies, even where the package is installed
    import ppo
    import rcg
    from folded import folded_mean

LANES = 64  # episodes run side by side by collect_lockstep (a speed setting: any value gives the same distribution)


def supports(env) -> bool:
    """True if the (unwrapped) env offers the batched, state-free step of the lockstep fast path."""
    return callable(getattr(env, "batch_step", None)) and bool(getattr(env, "batched", True))


def _fresh(env, starts: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """What reset() does to a start where the task draws its object anew (the grasp cube): batch_step never
    resets, so the lockstep walks and episodes draw it here, from the learner's generator."""
    draw = getattr(env, "draw_objects", None)
    return draw(starts, rng) if draw is not None and getattr(env, "random_object", False) else starts


class _InOrder:
    """Walks or episodes run side by side but kept in the order they START, so that the result has the plain
    path's distribution. The plain loops run them one after another until a budget is reached (M states, or
    n_steps) and cut the last one. Taking them in the order they END instead would favour short ones (they end
    first) and drop the long ones still running when the budget is reached: a bias toward states near the goal
    (SampleNearby) and toward short episodes (rollouts). Here lane i runs the item numbered index[i]; finished
    items wait in `done` until every item with a smaller number has finished; lanes get new items only while
    the finished ones hold less than the budget, and the run ends once the items 0, 1, 2, ... in order do."""

    def __init__(self, lanes: int, budget: int):
        self.index, self.next, self.budget = np.arange(lanes), lanes, budget
        self.done, self.finished, self.prefix, self.prefix_len = {}, 0, 0, 0

    def finish(self, lane: int, item, length: int) -> None:
        self.done[int(self.index[lane])] = item
        self.finished += length
        while self.prefix in self.done and self.prefix_len < self.budget:
            self.prefix_len += len_of(self.done[self.prefix])
            self.prefix += 1

    def more(self) -> bool:
        """Whether a lane that just finished should start a new item."""
        return self.finished < self.budget

    def start(self, lane: int) -> None:
        self.index[lane] = self.next
        self.next += 1

    def end(self, rows: np.ndarray, lane: np.ndarray, n_rows: int, items: list) -> tuple[np.ndarray, list]:
        """The items of these rows have ended: items[j] = (the stored item, its length) of rows[j]. Returns (which
        of the n_rows lanes keep running (n_rows,), the rows that start a new item)."""
        keep, restart = np.ones(n_rows, bool), []
        for r, (item, length) in zip(rows, items):
            self.finish(lane[r], item, length)
            if self.more():
                self.start(lane[r])
                restart.append(r)
            else:
                keep[r] = False
        return keep, restart

    def complete(self) -> bool:
        return self.prefix_len >= self.budget

    def items(self) -> list:
        return [self.done[i] for i in range(self.prefix)]


def len_of(item) -> int:
    return len(item[0])


def sample_nearby_lockstep(env, starts: np.ndarray, cfg: rcg.RCGConfig, rng: np.random.Generator) -> np.ndarray:
    """Procedure 1 with W = ceil(M / T_B) walkers moving at once; walks are taken in the order they start, and
    the first M states of that sequence count (as in the one-env loop)."""
    space = env.action_space
    W = math.ceil(cfg.n_visited / cfg.horizon)
    s = _fresh(env, starts[rng.integers(len(starts), size=W)], rng)  # (W, start_dim) of the lanes still walking
    lane = np.arange(W)                                             # which lane each row is
    buf = np.zeros((W, cfg.horizon, s.shape[1]))                    # (W, T_B, d): the walk so far, per lane
    age = np.zeros(W, dtype=np.int64)
    order = _InOrder(W, cfg.n_visited)
    while not order.complete():
        a = np.clip(rng.normal(0.0, rcg.walk_scale(space, cfg.sigma), size=(len(s), *space.shape)), space.low,
                    space.high)
        s, _, _, term, success = env.batch_step(s, a.astype(space.dtype))
        if cfg.walk_through_success:
            term = term & ~np.asarray(success, dtype=bool)
        buf[lane, age[lane]] = s                                    # terminating states too (see rcg.py)
        age[lane] += 1
        ended = term | (age[lane] >= cfg.horizon)
        if ended.any():
            s, rows = s.copy(), np.flatnonzero(ended)
            walks = [((buf[i, :age[i]].copy(),), int(age[i])) for i in lane[rows]]
            keep, restart = order.end(rows, lane, len(s), walks)
            age[lane[rows]] = 0
            if restart:  # one draw for all restarting walkers (one draw_objects call per row costs far more)
                s[restart] = _fresh(env, starts[rng.integers(len(starts), size=len(restart))], rng)
            s, lane = s[keep], lane[keep]
    visited = np.concatenate([w[0] for w in order.items()])[:cfg.n_visited]
    return visited[rng.choice(len(visited), size=cfg.n_new, replace=False)]


def collect_lockstep(agent: ppo.Agent, env, n_steps: int, rng: np.random.Generator, starts: np.ndarray,
                     t_max: int, lanes: int) -> ppo.Batch:
    """ppo.collect(..., starts=starts) for a batch_step env: `lanes` episodes at once, each from a start drawn
    uniformly, truncated at t_max; episodes are stored in the order they start, and the one that crosses
    n_steps is cut there (bootstrapped), so the batch holds exactly n_steps, as the one-env loop's does."""
    space = env.action_space
    policy, std = folded_mean(agent.actor), agent.actor.log_std.detach().exp().numpy()
    k = rng.integers(len(starts), size=lanes)
    s = _fresh(env, starts[k], rng)
    obs = env.batch_obs(s)
    lane = np.arange(lanes)
    t = np.zeros(lanes, dtype=np.int64)
    # per-lane buffers of the running episode: (lanes, t_max, .)
    B = {"obs": np.zeros((lanes, t_max, obs.shape[1]), np.float32), "act": np.zeros((lanes, t_max, *space.shape),
         np.float32), "rew": np.zeros((lanes, t_max)), "next": np.zeros((lanes, t_max, obs.shape[1]), np.float32)}
    order = _InOrder(lanes, n_steps)
    while not order.complete():
        a = (policy(obs) + std * rng.standard_normal((len(s), *space.shape))).astype(np.float32)
        s, obs2, r, term, succ = env.batch_step(s, np.clip(a, space.low, space.high))
        ti = t[lane]
        B["obs"][lane, ti], B["act"][lane, ti], B["rew"][lane, ti], B["next"][lane, ti] = obs, a, r, obs2
        t[lane] += 1
        ended = term | (t[lane] >= t_max)
        if ended.any():
            s, obs2, rows = s.copy(), obs2.copy(), np.flatnonzero(ended)

            eps = []  # each ended lane's episode: its n steps, how it ended, the index of its start
            for row, i in zip(rows, lane[rows]):
                n = int(t[i])
                eps.append(((B["obs"][i, :n].copy(), B["act"][i, :n].copy(), B["rew"][i, :n].copy(),
                             B["next"][i, :n].copy(), bool(term[row]), bool(succ[row]), int(k[i])), n))
            keep, restart = order.end(rows, lane, len(s), eps)
            t[lane[rows]] = 0
            if restart:  # new episodes for all restarting lanes at once
                li = lane[restart]
                k[li] = rng.integers(len(starts), size=len(restart))
                s[restart] = _fresh(env, starts[k[li]], rng)
                obs2[restart] = env.batch_obs(s[restart])
            s, obs2, lane = s[keep], obs2[keep], lane[keep]
        obs = obs2
    return _episodes_to_batch(agent, order.items(), n_steps)


def _time_limit(env) -> int:
    """T_max of a wrapped env: the max_episode_steps of its TimeLimit wrapper."""
    e = env
    while e is not None:
        if getattr(e, "_max_episode_steps", None):
            return int(e._max_episode_steps)
        e = getattr(e, "env", None)
    raise ValueError("lockstep rollouts need the env wrapped in a TimeLimit (gymnasium.make with max_episode_steps)")


def _episodes_to_batch(agent: ppo.Agent, eps: list, n_steps: int) -> ppo.Batch:
    obs, act, rew, nxt = [], [], [], []
    ep_t0, ep_len, ep_return, ep_success, ep_start, ep_complete = [], [], [], [], [], []
    t0, last, last_term, last_cut = 0, [], [], []  # each episode's last step: its index, terminated, cut
    for o, a, r, nx, terminated, success, k in eps:
        n = min(len(o), n_steps - t0)
        cut = n < len(o)
        obs.append(o[:n])
        act.append(a[:n])
        rew.append(r[:n])
        nxt.append(nx[:n])
        last.append(t0 + n - 1)
        last_term.append(terminated and not cut)
        last_cut.append(cut)
        ep_t0.append(t0)
        ep_len.append(n)
        ep_return.append(float(r[:n].sum()))
        ep_success.append(success and not cut)
        ep_start.append(k)
        ep_complete.append(not cut)
        t0 += n
        if t0 >= n_steps:
            break
    obs_t, act_t = torch.as_tensor(np.concatenate(obs)), torch.as_tensor(np.concatenate(act))
    with torch.no_grad():
        logp = agent.actor.log_prob(obs_t, act_t)
    term, ends, cuts = (np.zeros(t0, bool) for _ in range(3))  # (T,) flags, set at episode ends only
    term[last], ends[last], cuts[last] = last_term, True, last_cut
    return ppo.Batch(obs_t, act_t, logp, torch.as_tensor(np.concatenate(rew), dtype=torch.float32),
                     torch.as_tensor(term), torch.as_tensor(ends), torch.as_tensor(np.concatenate(nxt)),
                     torch.as_tensor(cuts), ep_t0=ep_t0, ep_len=ep_len, ep_return=ep_return, ep_success=ep_success,
                     ep_start=ep_start, ep_complete=ep_complete)


class LockstepLearner(rcg.RCGLearner):
    """An RCG learner whose SampleNearby and rollouts run in lockstep where the env allows it."""

    lanes = LANES

    def sample_nearby(self, starts: np.ndarray) -> np.ndarray:
        base = self.env.unwrapped
        if not supports(base):
            return super().sample_nearby(starts)
        return sample_nearby_lockstep(base, starts, self.cfg, self.rng)

    def rollouts(self, starts: np.ndarray) -> ppo.Batch:
        base = self.env.unwrapped
        if not supports(base):
            return super().rollouts(starts)
        return collect_lockstep(self.agent, base, self.ppo_cfg.batch_steps, self.rng, starts,
                                _time_limit(self.env), self.lanes)
