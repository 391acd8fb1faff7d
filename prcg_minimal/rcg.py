"""Reverse curriculum generation (RCG, Florensa et al. 2017) for one actor-critic learner.

Project dependencies: prcg_minimal.lanes and .ppo (copy lanes.py and ppo.py beside this file; the
imports fall back to `lanes` / `ppo`). Environment contract (the start-state API of envs/):
reset(options={"start": s}), get_start(), goal_starts(), is_feasible(s), and an action_space Box.

PRCG (Chiu et al. 2018), Algorithm 1, lines 2-3 and 6-12, for learner n; Procedure 1 is
SampleNearby:

    starts_old <- s^g ; starts <- s^g                                    (l. 2-3: goal starts)
    each iteration:
      starts   <- SampleNearby(starts, N_new)                           (l. 6)
      starts   += sample(starts_old, N_old)                             (l. 7)
      run the actor with starts ~ Unif(starts)                          (l. 8-9: lanes.py)
      rews     <- R(pi, s0) per start                                   (l. 10)
      starts   <- {s0 : R_min < R(pi, s0) < R_max}                      (l. 11: the filter)
      starts_old.append(starts)                                         (l. 12: the pool)
      PPO update of actor and critic                                    (l. 13-14, all learners)

    SampleNearby(starts, N_new):                                        (Procedure 1)
      while fewer than M states are visited:
        s ~ Unif(starts); reset there
        for up to T_B steps (until terminated): a ~ N(0, Sigma); s <- step(s, a); visited.append(s)
        (walk_through_success: a termination that is a success does not stop the walk)
      return N_new states drawn uniformly from the visited ones

The walks and the rollouts run many side by side (lanes.py), in waves taken in lane order, so that
they draw what the one-at-a-time loop above draws (tests/test_lanes.py): in one call where the env
has batch_step (the kinematic KUKA tasks, the point task, a wrapped MuJoCo task given is_terminal),
else one lane per copy (copies).

Decisions where the papers are loose (docs/design.md, "Decided ambiguities"):
- Noise: Procedure 1's a ~ N(0, Sigma) (Florensa's code drew uniform actions) with std `sigma` times
  each action dimension's half-range, clipped to the action box.
- R(pi, s0) "is calculated based on the rewards and the values outputted by the critic" (PRCG Sec.
  4.1): the mean, over the episodes that started at s0, of the lambda-return at t = 0 under the
  learner's current critic (before this iteration's update). This is what makes a swapped critic
  change the curriculum. `return_estimate="mc"` uses the discounted Monte Carlo return instead.
- T_max is the task's horizon: R(pi, s0) = E[sum_{t<=T} gamma^t r_t] (PRCG Sec. 5.1), so RCG runs
  use ppo.PPOConfig(bootstrap_truncation=False): no V(s_T) beyond the time limit.
- A state where the walk terminates (an attempt, or the goal) is recorded too, then the walk stops:
  near the grasp goal nearly every state is an attempt state, and each is a valid start (its episode
  begins with an action). In physics mode get_start() after an attempt describes the state after
  it, so SampleNearby trains in kinematic mode. A walk keeps only the feasible states it reaches
  (Lanes.feasible: env.is_feasible, or the batched env's own check).
- Goal regions wider than a step (the U-maze's disc of radius 0.45): a walk that stopped at a
  success would never leave the goal, so walks go on through a success (`walk_through_success`, as
  Florensa's Brownian walks do); episodes still end and pay at the first success, so R stays in
  [0, 1]. PAPER_FILTER turns it off on the KUKA tasks, where a success comes with an attempt.
- A stalled curriculum says why: after `stall_iterations` iterations without a new pool start, one
  warning names the likeliest cause (stall_reason).
- If the filter keeps no start, the next SampleNearby grows from starts drawn from the pool.
- Starts that no episode used get no estimate and are not kept. The episode the batch end cuts is
  estimated like the others (its lambda-return bootstraps), or dropped with the Monte Carlo one.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
import torch

if __package__:  # imported from the package
    from prcg_minimal import lanes, ppo
else:  # a copy beside its dependencies: their copies, even where the package is installed
    import lanes
    import ppo


# PRCG's filter for the KUKA tasks (PRCG Sec. 5.1; experiments/registry.py, for the point task too):
# a 10-step horizon, where R ~ gamma^(t-1) of a success at step t, so (0.93, 0.96) keeps the starts
# solved for sure in 6-8 steps (gamma^5 to gamma^7); their walks stop at a success (an attempt).
PAPER_FILTER = {"r_min": 0.93, "r_max": 0.96, "walk_through_success": False}


@dataclass(frozen=True)
class RCGConfig:
    """Reverse-curriculum settings; defaults are Florensa et al. (2017), which suit a task of your
    own (docs/own_task.md); PAPER_FILTER holds PRCG's departures for the KUKA tasks.

    The unit of R (r_min, r_max): a discounted success probability. With the sparse 0/1 reward of a
    success, R(pi, s0) ~ P(success from s0) * gamma^(t - 1) for a success at step t; while t stays
    well under 1 / (1 - gamma) (100 steps at gamma 0.99) R reads as the share of episodes from s0
    that succeed, so the default band keeps the starts solved between 10% and 90% of the time. A
    start solved for sure in t steps has R = gamma^(t - 1): the band keeps it from t = 1 + ln(r_max)
    / ln(gamma) (11.5 steps at 0.9 and 0.99) to t = 1 + ln(r_min) / ln(gamma) (230 steps)."""

    n_new: int = 200
    """N_new: starts drawn from SampleNearby per iteration (Florensa et al. 2017)."""
    n_old: int = 100
    """N_old: starts replayed from the pool per iteration (Florensa et al. 2017)."""
    r_min: float = 0.1
    """R_min of the filter R_min < R < R_max (Florensa et al. 2017; PRCG Sec. 5.1 used 0.93,
    PAPER_FILTER)."""
    r_max: float = 0.9
    """R_max of the filter (Florensa et al. 2017; PRCG Sec. 5.1 used 0.96, PAPER_FILTER)."""
    n_visited: int = 10_000
    """M: states visited by the Brownian walks of one SampleNearby call (Florensa et al. 2017)."""
    horizon: int = 50
    """T_B: the longest Brownian walk from one seed (Florensa et al. 2017)."""
    sigma: float = 0.3
    """Std of the Gaussian walk actions as a fraction of each action dimension's half-range (high -
    low) / 2, so the same number suits an action box of any scale (ours, chosen on the grasp task,
    docs/design.md; the paper gives no value; Florensa drew uniform actions)."""
    return_estimate: str = "critic"
    """How R(pi, s0) is estimated: 'critic' (lambda-return at t=0, see the module docstring) or 'mc'
    (Monte Carlo)."""
    start_lam: float | None = None
    """Lambda of the critic's estimate of R(pi, s0), the lambda-return at t = 0: None takes
    PPOConfig.lam (the paper's "rewards and the values outputted by the critic"); 0 leaves the most
    to the critic, r_0 + gamma V(s_1), 1 the least (the episode's discounted return, bootstrapped
    only where the batch end cuts it)."""
    walk_through_success: bool = True
    """Whether a SampleNearby walk goes on through a termination that is a success (see the module
    docstring; PAPER_FILTER: False on the KUKA tasks, where a success comes with an attempt)."""
    copies: int = 8
    """Lanes of an env without batch_step (a MuJoCo task wrapped by envs/start_state.py without
    is_terminal): this many copies of it run the walks and episodes side by side, so the policy and
    the bookkeeping are paid once per step of all (1: the env alone). Ignored where batch_step
    steps any number."""
    dedup_decimals: int = 6
    """Starts equal after rounding to this many decimals count as one in the pool (near-dupes)."""
    stall_iterations: int = 5
    """After this many iterations without a new start in the pool, a warning says why (0: never)."""

    def __post_init__(self):
        def need(ok, name, rng):
            if not ok:
                raise ValueError(f"RCGConfig.{name} must be {rng}; got {getattr(self, name)!r}")

        need(self.n_new >= 1, "n_new", ">= 1")
        need(self.n_old >= 0, "n_old", ">= 0")
        need(math.isfinite(self.r_min) and math.isfinite(self.r_max), "r_min",
             "finite (and r_max too)")
        need(self.r_min < self.r_max, "r_min", f"< r_max = {self.r_max}")
        need(0 <= self.r_min and self.r_max <= 1, "r_min",
             "in [0, r_max) and r_max <= 1 (R is a discounted success probability; "
             f"r_max = {self.r_max})")
        need(self.n_visited >= self.n_new, "n_visited", f">= n_new = {self.n_new}")
        need(self.horizon >= 1, "horizon", ">= 1")
        need(self.sigma > 0, "sigma", "> 0")
        need(self.return_estimate in ("critic", "mc"), "return_estimate", "'critic' or 'mc'")
        need(self.start_lam is None or 0 <= self.start_lam <= 1, "start_lam", "None or in [0, 1]")
        need(self.copies >= 1, "copies", ">= 1")
        need(0 <= self.dedup_decimals <= 12, "dedup_decimals", "in [0, 12]")
        need(self.stall_iterations >= 0, "stall_iterations", ">= 0")

    @classmethod
    def tiny(cls, **kw) -> RCGConfig:
        """A seconds-long preset for tests."""
        return cls(**{"n_new": 20, "n_old": 10, "n_visited": 200, "horizon": 10, **kw})


# --------------------------------------------------------------------------------------------------
# The pool of good starts (starts_old), with the iteration each was found
# --------------------------------------------------------------------------------------------------
class StartPool:
    """Good starts found so far. Near-duplicates (equal after rounding) are stored once."""

    def __init__(self, start_dim: int, decimals: int = 6):
        self.decimals = decimals
        self.starts = np.zeros((0, start_dim))          # (N, start_dim)
        self.found = np.zeros(0, dtype=np.int64)        # (N,) iteration found (0: goal starts)
        self._keys: set = set()

    def __len__(self) -> int:
        return len(self.starts)

    def add(self, starts: np.ndarray, iteration: int) -> int:
        """Append the starts not already present; returns how many were new."""
        fresh = []
        for s in np.asarray(starts, dtype=np.float64).reshape(-1, self.starts.shape[1]):
            key = tuple(np.round(s, self.decimals).tolist())
            if key not in self._keys:
                self._keys.add(key)
                fresh.append(s)
        if fresh:
            self.starts = np.concatenate([self.starts, np.stack(fresh)])
            found = np.full(len(fresh), iteration, dtype=np.int64)
            self.found = np.concatenate([self.found, found])
        return len(fresh)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n starts drawn uniformly with replacement; (0, start_dim) if the pool is empty."""
        if n == 0 or len(self) == 0:
            return self.starts[:0]
        return self.starts[rng.integers(len(self), size=n)]

    def state_dict(self) -> dict:
        return {"starts": torch.as_tensor(self.starts), "found": torch.as_tensor(self.found)}

    def load_state_dict(self, sd: dict) -> None:
        self.starts, self.found = sd["starts"].numpy().copy(), sd["found"].numpy().copy()
        self._keys = {tuple(np.round(s, self.decimals).tolist()) for s in self.starts}


# --------------------------------------------------------------------------------------------------
# Procedure 1: SampleNearby
# --------------------------------------------------------------------------------------------------
def walk_scale(space, sigma: float) -> np.ndarray:
    """(act_dim,) std of the walk actions: sigma times each dimension's half-range (float64, so that
    a [-1, 1] box gives sigma itself)."""
    return sigma * (space.high.astype(np.float64) - space.low.astype(np.float64)) / 2.0


MAX_WALK_STEPS = 20  # SampleNearby gives up after this many walk steps per state it must record


def sample_nearby(env, starts: np.ndarray, cfg: RCGConfig, rng: np.random.Generator,
                  stats: dict | None = None) -> np.ndarray:
    """(n_new, start_dim) feasible states reached by Gaussian random walks from `starts` (Procedure
    1).

    env: the unwrapped env, or a list of copies (a walk of T_B = 50 steps outlives the registered
    T_max = 10); the walks run in waves of many lanes (lanes.py), which visit the states of the
    one-walk-at-a-time loop in law. stats: if given, filled with the walks' counts ({"walks",
    "first_step_ends", "steps", "infeasible"}) for the stall warning.
    """
    ln = lanes.Lanes(env)
    space = ln.envs[0].action_space
    scale, T, M = walk_scale(space, cfg.sigma), cfg.horizon, cfg.n_visited
    visited, count, walks, walked, first, steps, infeasible = [], 0, 0, 0, 0, 0, 0
    while count < M:
        if steps > MAX_WALK_STEPS * M:
            raise RuntimeError(f"SampleNearby: {steps} walk steps found only {count} feasible "
                               f"states of the {M} it needs ({infeasible} infeasible): check "
                               "env.is_feasible on the states your env's step reaches")
        W = lanes.wave_size(M - count, walks, count / max(1, walks), T, ln.capacity)
        ln.reset(starts[rng.integers(len(starts), size=W)], rng)  # s ~ Unif(starts); reset there
        path = np.zeros((W, T, starts.shape[1]))                  # (W, T_B, d): each walk's states
        ok = np.zeros((W, T), bool)                               # which of them are feasible
        kept, walking = np.zeros(W, np.int64), np.ones(W, bool)   # feasible states so far, per lane
        for t in range(T):
            rows = np.flatnonzero(walking & lanes.budget_left(count, kept, M))
            if len(rows) == 0:
                break
            a = np.clip(rng.normal(0.0, scale, size=(len(rows), *space.shape)), space.low,
                        space.high)
            _, _, term, _, success = ln.step(rows, a.astype(space.dtype), read_states=True)
            s = ln.states[rows]
            feasible = ln.feasible(rows)  # batch_feasible, or env.is_feasible per stepped lane
            path[rows, t], ok[rows, t] = s, feasible             # terminating states too (above)
            kept[rows] += feasible
            stop = term & ~(cfg.walk_through_success & success)  # Proc. 1: walk until terminated
            walking[rows] &= ~stop
            if t == 0:  # the lanes that walk at all: the budget may leave a wave's last ones idle
                first, walked = first + int(np.sum(stop)), walked + len(rows)
            steps, infeasible = steps + len(rows), infeasible + int(np.sum(~feasible))
        walks += W
        visited += [path[i][ok[i]] for i in range(W)]           # in lane order: the walks' sequence
        count += int(kept.sum())
    if stats is not None:
        stats.update(walks=walked, first_step_ends=first, steps=steps, infeasible=infeasible)
    visited = np.concatenate(visited)[:M]
    return visited[rng.choice(len(visited), size=cfg.n_new, replace=False)]


def stall_reason(returns: np.ndarray, cfg: RCGConfig, walk: dict | None,
                 episodes: dict | None = None) -> str:
    """Why a filter keeps nothing new, in the user's terms, from the last iteration's walks,
    estimates and episodes (episodes: {"n", "successes", "instant"}: how many, how many succeeded,
    how many succeeded at their first step). Where the success predicate itself is the likely cause,
    it says so before blaming the band."""
    if walk and walk["walks"] and walk["first_step_ends"] >= 0.9 * walk["walks"]:
        return (f"{walk['first_step_ends']} of {walk['walks']} walks ended at their first step: "
                "the goal states lie in a region where the episode terminates (a success region "
                "wider than one step?); RCGConfig(walk_through_success=True) lets walks pass "
                "through a success")
    if walk and walk["steps"] and walk["infeasible"] >= 0.5 * walk["steps"]:
        return (f"{walk['infeasible']} of {walk['steps']} walk states were infeasible "
                "(env.is_feasible): the walks leave the feasible set; check is_feasible, or "
                "shorten the walks (horizon, sigma)")
    r = returns[np.isfinite(returns)]
    if len(r) == 0:
        return ("no candidate start was evaluated (no episode began at one): raise "
                "PPOConfig.batch_steps")
    hi, lo = float(np.mean(r >= cfg.r_max)), float(np.mean(r <= cfg.r_min))
    if episodes and episodes["n"] and episodes["instant"] >= 0.9 * episodes["n"] and hi >= 0.9:
        return (f"{episodes['instant']} of {episodes['n']} episodes succeeded at their first step: "
                "the candidate starts lie in the success region already, so either the walks do "
                "not leave it (walk further: horizon, sigma) or the success predicate (is_success) "
                "holds almost everywhere; check both first")
    if episodes and episodes["n"] and episodes["successes"] == 0 and lo >= 0.9:
        return (f"none of {episodes['n']} episodes from the goal's neighbourhood succeeded: check "
                "that the success predicate (is_success) holds at and near the goal states before "
                "lowering r_min")
    if hi >= 0.9:
        return (f"{hi:.0%} of the candidate starts scored R >= R_max = {cfg.r_max} (too easy: "
                "solved at once); raise r_max, or walk further (horizon, sigma) so that the "
                "candidates get harder")
    if lo >= 0.9:
        return (f"{lo:.0%} of the candidate starts scored R <= R_min = {cfg.r_min} (too hard: "
                "hardly ever solved); lower r_min, or walk less far (horizon, sigma); R ~ "
                "P(success) * gamma^(t-1) for a success at step t, so a task of long episodes "
                "needs a lower band")
    return (f"no new start in R_min = {cfg.r_min} < R < R_max = {cfg.r_max}: {hi:.0%} of the "
            f"candidates above, {lo:.0%} below, the rest already in the pool")


# --------------------------------------------------------------------------------------------------
# Alg. 1, l. 10-11: per-start return estimate and the filter
# --------------------------------------------------------------------------------------------------
def returns_per_start(batch: ppo.Batch, n_starts: int, gamma: float, lam: float,
                      monte_carlo: bool = False) -> np.ndarray:
    """(n_starts,) mean estimated return of the episodes that began at each start; NaN where none
    did."""
    if not monte_carlo and batch.values is None:
        # Trap: without the critic's values every lambda-return would be NaN and the filter would
        # keep nothing
        raise ValueError("returns_per_start: the batch has no critic values; call "
                         "ppo.evaluate_values(critic, batch) first (or pass monte_carlo=True)")
    r_ep = ppo.episode_returns_at_t0(batch, gamma, lam, monte_carlo)
    idx = np.asarray(batch.ep_start, dtype=np.int64)
    ok = (idx >= 0) & np.isfinite(r_ep)
    total = np.bincount(idx[ok], weights=r_ep[ok], minlength=n_starts)
    count = np.bincount(idx[ok], minlength=n_starts)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def select_starts(starts: np.ndarray, returns: np.ndarray, r_min: float,
                  r_max: float) -> np.ndarray:
    """Alg. 1, l. 11: the starts with R_min < R < R_max (strict; NaN, i.e. not evaluated, is
    dropped)."""
    with np.errstate(invalid="ignore"):
        keep = (returns > r_min) & (returns < r_max)
    return starts[keep]


# --------------------------------------------------------------------------------------------------
# One learner: actor-critic + its curriculum state
# --------------------------------------------------------------------------------------------------
class RCGLearner:
    """One actor-critic pair with its curriculum: `starts` (Alg. 1's starts[n], what the next
    SampleNearby grows from) and `pool` (starts_old[n]); `good` is the last filter's result, `batch`
    the last rollouts."""

    def __init__(self, env_fn, ppo_cfg: ppo.PPOConfig, rcg_cfg: RCGConfig,
                 seed_seq: np.random.SeedSequence):
        self.env = env_fn()
        self.ppo_cfg, self.cfg = ppo_cfg, rcg_cfg
        ss_torch, ss_np, ss_env = seed_seq.spawn(3)
        torch_seed = int(ss_torch.generate_state(1, np.uint64)[0] >> np.uint64(1))
        self.gen = torch.Generator().manual_seed(torch_seed)
        self.rng = np.random.default_rng(ss_np)
        self.env.reset(seed=int(ss_env.generate_state(1)[0]))
        base = self.env.unwrapped
        n = 1 if lanes.Lanes(self.env).batched else rcg_cfg.copies  # the lanes' envs, this first
        self.envs = [self.env] + [env_fn() for _ in range(n - 1)]
        for e, ss in zip(self.envs[1:], ss_env.spawn(n - 1)):
            e.reset(seed=int(ss.generate_state(1)[0]))
        obs_dim, act_dim = self.env.observation_space.shape[0], self.env.action_space.shape[0]
        self.agent = ppo.make_agent(obs_dim, act_dim, ppo_cfg, self.gen)
        goal = np.asarray(base.goal_starts(), dtype=np.float64)      # Alg. 1, l. 2-3
        self.pool = StartPool(goal.shape[1], rcg_cfg.dedup_decimals)
        self.pool.add(goal, 0)
        self.starts = goal.copy()
        self.good, self.batch = goal[:0], None  # this iteration's good starts; its rollouts
        self.walk_stats: dict | None = None        # the last SampleNearby's counts
        self.stalled = 0                           # iterations in a row without a new pool start
        self.name = ""                             # how a warning names it ("learner 2" of m > 1)

    def collect(self, iteration: int) -> dict:
        """Alg. 1, l. 6-12 for this learner; the PPO update is left to `update` (l. 13-14)."""
        cfg = self.cfg
        t0 = time.perf_counter()
        starts = self.sample_nearby(self.starts)                                 # l. 6
        starts = np.concatenate([starts, self.pool.sample(cfg.n_old, self.rng)]) # l. 7
        t1 = time.perf_counter()
        batch = self.rollouts(starts)                                            # l. 8-9
        t2 = time.perf_counter()
        # the critic *before* this iteration's update
        ppo.evaluate_values(self.agent.critic, batch, self.ppo_cfg.bootstrap_truncation)
        lam = self.ppo_cfg.lam if cfg.start_lam is None else cfg.start_lam
        mc = cfg.return_estimate == "mc"
        rews = returns_per_start(batch, len(starts), self.ppo_cfg.gamma, lam, mc)   # l. 10
        good = select_starts(starts, rews, cfg.r_min, cfg.r_max)                 # l. 11
        n_added = self.pool.add(good, iteration)                                 # l. 12
        self.stalled = 0 if n_added else self.stalled + 1
        if cfg.stall_iterations and self.stalled == cfg.stall_iterations:
            instant = sum(n == 1 and s for n, s in zip(batch.ep_len, batch.ep_success))
            eps = {"n": len(batch.ep_t0), "successes": int(np.sum(batch.ep_success)),
                   "instant": int(instant)}
            who = f"RCG {self.name}" if self.name else "RCG"
            why = stall_reason(rews, cfg, self.walk_stats, eps)
            warnings.warn(f"{who}: no new start in {self.stalled} iterations (pool "
                          f"{len(self.pool)}; a pool can stall and grow again): {why}",
                          RuntimeWarning, stacklevel=2)
        # An empty filter result would leave SampleNearby nothing to grow from: draw from the pool.
        self.starts = good if len(good) else self.pool.sample(max(1, cfg.n_old), self.rng)
        self.good, self.batch = good, batch
        evaluated = np.isfinite(rews)
        extra = {}
        if cfg.start_lam is not None and cfg.return_estimate == "critic":  # and at PPO's lambda
            r_ppo = returns_per_start(batch, len(starts), self.ppo_cfg.gamma, self.ppo_cfg.lam)
            kept = select_starts(starts, r_ppo, cfg.r_min, cfg.r_max)
            extra["good_frac_ppo_lam"] = float(len(kept) / max(1, np.isfinite(r_ppo).sum()))
        return {"pool": len(self.pool), "good": len(good), "added": n_added, **extra,
                "good_frac": float(len(good) / max(1, evaluated.sum())),
                "train_success": float(np.mean(batch.ep_success)), "episodes": len(batch.ep_t0),
                "steps": int(batch.obs.shape[0]),
                "mean_R": float(np.nanmean(rews)) if evaluated.any() else 0.0,
                "nearby_s": t1 - t0, "rollout_s": t2 - t1, "filter_s": time.perf_counter() - t2}

    def sample_nearby(self, starts: np.ndarray) -> np.ndarray:
        """Alg. 1, l. 6: Procedure 1 from these starts."""
        self.walk_stats = {}
        return sample_nearby([e.unwrapped for e in self.envs], starts, self.cfg, self.rng,
                             self.walk_stats)

    def rollouts(self, starts: np.ndarray) -> ppo.Batch:
        """Alg. 1, l. 8-9: exactly batch_steps env steps from starts ~ Unif(starts); the episode the
        batch end cuts is bootstrapped (lanes.collect_from_starts). Equal batch lengths let
        update_learners update the m models in one pass."""
        return lanes.collect_from_starts(self.agent, self.envs, self.ppo_cfg.batch_steps, self.rng,
                                         starts)

    def update(self, lr_frac: float) -> dict:
        """Alg. 1, l. 13-14: the PPO update on this iteration's batch (update_learners of this
        learner alone)."""
        return update_learners([self], lr_frac)[0]

    # --- checkpointing: tensors and plain Python values (torch.load(..., weights_only=True)) ---
    def state_dict(self) -> dict:
        return {"agent": self.agent.state_dict(), "pool": self.pool.state_dict(),
                "starts": torch.as_tensor(self.starts), "gen": self.gen.get_state(),
                "rng": self.rng.bit_generator.state,
                "env_rng": [e.unwrapped.np_random.bit_generator.state for e in self.envs]}

    def load_state_dict(self, sd: dict) -> None:
        self.agent.load_state_dict(sd["agent"])
        self.pool.load_state_dict(sd["pool"])
        self.starts = sd["starts"].numpy().copy()
        self.gen.set_state(sd["gen"])
        self.rng.bit_generator.state = sd["rng"]
        for e, st in zip(self.envs, sd["env_rng"]):
            e.unwrapped.np_random.bit_generator.state = st


def update_learners(learners: list, lr_frac: float) -> list:
    """Alg. 1, l. 13-14 for these learners at once (m = 1 included): ppo.ppo_update on their batches
    and minibatch generators, all m models in one batched pass. -> their m statistics dicts."""
    ups = ppo.ppo_update([ln.agent for ln in learners], [ln.batch for ln in learners],
                         learners[0].ppo_cfg, [ln.gen for ln in learners], lr_frac)
    for ln in learners:
        ln.batch = None
    return ups
