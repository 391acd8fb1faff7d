"""PRCG: m RCG learners trained side by side, swapping critics every K iterations (Alg. 1, l. 4-17).

Project dependencies: prcg_minimal.rcg and, through it, prcg_minimal.lanes and .ppo; copy rcg.py,
lanes.py and ppo.py beside this file and the imports fall back to `rcg` / `ppo`.

    M = {(A_1, C_1), ..., (A_m, C_m)}, each with its own starts[n] and starts_old[n]   (l. 1-3)
    for iteration = 1 .. I:
        for n = 1 .. m: RCG l. 6-12 for learner n (rcg.RCGLearner.collect)           (l. 5-12)
        for n = 1 .. m: PPO update of A_n, C_n (rcg.RCGLearner.update)               (l. 13-14)
        if iteration % K == 0:                                                      (l. 15)
            a random perfect matching of the m models into m/2 pairs (i, j)         (l. 16)
            swap C_i and C_j                                                        (l. 17)
    the final policy: the best of the m actors in the environment (Sec. 4.2; evaluate.select_best,
                      on selection episodes: copy evaluate.py too, it needs numpy alone)

A critic travels with its Adam state and its observation normalizer (the normalizer is a buffer of
the critic module), so after a swap actor A_i trains next to the critic that C_j's history shaped,
and that critic's lambda-returns now decide which starts A_i's filter keeps (rcg.py, l. 10-11).

Strategies (PRCG Sec. 4.3):
    none            m independent learners; m = 1 is plain RCG
    critics         PRCG(m, K): swap critics
    pools           PRCG(m, K)-i: swap start pools (starts and starts_old) instead of critics
    common-critics  PRCG(m, K)-ci: one start pool shared by all learners, and critics swapped
    common-none     RCG(m)-ci: one shared pool, no swap
With a common pool every learner adds to and replays from the same starts_old, and the next
SampleNearby of every learner grows from the union of all learners' good starts of this iteration.

The learners collect one after the other (each runs its walks and rollouts many side by side,
lanes.py); the m PPO updates run in one batched pass (rcg.update_learners). `train(...,
make_team=workers.team(W))` places the learners in W worker processes instead, the same computation.
Resume, checkpoints, evaluation and progress are the harness's: it hands train a Hooks object
(experiments/checkpoints.RunFolder).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

if __package__:  # imported from the package
    from prcg_minimal import ppo, rcg
else:  # a copy beside its dependencies: their copies, even where the package is installed
    import ppo
    import rcg

STRATEGIES = ("none", "critics", "pools", "common-critics", "common-none")
SWAPPING = ("critics", "pools", "common-critics")


@dataclass(frozen=True)
class PRCGConfig:
    """Parallel training settings; defaults are PRCG(4, 20) on the grasping task (PRCG Sec. 5)."""

    m: int = 4
    """Number of actor-critic models trained side by side (PRCG Sec. 5.2: 2 or 4)."""
    K: int = 20
    """Exchange rate: swap every K iterations (PRCG Sec. 5.2: 20, searched over 5, 10, 20, 50)."""
    strategy: str = "critics"
    """What is swapped or shared: one of STRATEGIES (PRCG Sec. 4.3)."""
    iterations: int = 500
    """Training iterations I (PRCG Sec. 5.1: grasp 500, door and key 200)."""

    def __post_init__(self):
        def need(ok, name, rng):
            if not ok:
                raise ValueError(f"PRCGConfig.{name} must be {rng}; got {getattr(self, name)!r}")

        need(self.strategy in STRATEGIES, "strategy", f"one of {STRATEGIES}")
        need(self.m >= 1, "m", ">= 1")
        if self.strategy in SWAPPING:
            need(self.m >= 2 and self.m % 2 == 0, "m",
                 f"even and >= 2 for strategy {self.strategy!r}")
        need(self.K >= 1, "K", ">= 1")
        need(self.iterations >= 1, "iterations", ">= 1")

    @classmethod
    def tiny(cls, **kw) -> PRCGConfig:
        """A seconds-long preset for tests: PRCG(2, 2) for 4 iterations."""
        return cls(**{"m": 2, "K": 2, "iterations": 4, **kw})


# --------------------------------------------------------------------------------------------------
# Alg. 1, l. 16-17: the random perfect matching and the swaps
# --------------------------------------------------------------------------------------------------
def random_pairing(m: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """m/2 disjoint pairs covering 0 .. m-1 (a uniformly random perfect matching)."""
    if m % 2:
        raise ValueError(f"a perfect matching needs an even m; got m={m}")
    perm = rng.permutation(m).tolist()
    return [(min(perm[k], perm[k + 1]), max(perm[k], perm[k + 1])) for k in range(0, m, 2)]


def swap_critics(a: ppo.Agent, b: ppo.Agent) -> None:
    """Exchange critics with their Adam state and normalizer; the actors stay."""
    a.critic, b.critic = b.critic, a.critic
    a.critic_opt, b.critic_opt = b.critic_opt, a.critic_opt


def swap_pools(a: rcg.RCGLearner, b: rcg.RCGLearner) -> None:
    """Exchange start pools (starts_old) and current starts; networks stay (the -i variant)."""
    a.pool, b.pool = b.pool, a.pool
    a.starts, b.starts = b.starts, a.starts


# --------------------------------------------------------------------------------------------------
# Training: Alg. 1, l. 1-17
# --------------------------------------------------------------------------------------------------
def make_learner(n: int, cfg: PRCGConfig, env_fn, seed: int, rcg_cfg: rcg.RCGConfig,
                 ppo_cfg: ppo.PPOConfig):
    """Learner n of m, with its own env and generators: child n of the run's seed sequence. The
    child does not depend on m or on the method, so learner 0 of every method run with one seed
    starts from the same streams: such runs are paired, not independent (docs/design.md, "Provenance
    and the planned run counts")."""
    child = np.random.SeedSequence(seed).spawn(cfg.m + 1)[n]
    learner = rcg.RCGLearner(env_fn, ppo_cfg, rcg_cfg, child)
    learner.name = f"learner {n}" if cfg.m > 1 else ""
    return learner


def make_learners(cfg: PRCGConfig, env_fn, seed: int, rcg_cfg: rcg.RCGConfig,
                  ppo_cfg: ppo.PPOConfig):
    """Alg. 1, l. 1-3: the m learners (each with its own env and generators, all from one seed) and
    the team's generator (child m of the seed): it draws the random matchings (l. 16) and a common
    pool's fallback starts."""
    learners = [make_learner(n, cfg, env_fn, seed, rcg_cfg, ppo_cfg) for n in range(cfg.m)]
    link_common_pool(cfg, learners)
    return learners, np.random.default_rng(np.random.SeedSequence(seed).spawn(cfg.m + 1)[cfg.m])


def link_common_pool(cfg: PRCGConfig, learners) -> None:
    """-ci strategies: every learner adds to and replays from learner 0's pool (one starts_old for
    all)."""
    if cfg.strategy.startswith("common"):
        for ln in learners[1:]:
            ln.pool = learners[0].pool


def step(learners: list, it: int, frac: float, cfg: PRCGConfig, rcg_cfg: rcg.RCGConfig,
         team_rng: np.random.Generator):
    """Alg. 1, l. 5-14 for these learners: each collects (RCG l. 6-12), then the PPO updates of all
    of them in one batched pass (rcg.update_learners). -> (rows, ups, update seconds)."""
    rows = [ln.collect(it) for ln in learners]                                   # l. 5-12
    if cfg.strategy.startswith("common"):
        # a common pool grows from the union of this iteration's good starts: that set replaces the
        # starts each learner's collect just chose (its own draws from the pool, where its filter
        # kept none, stay drawn)
        good = np.concatenate([ln.good for ln in learners])
        starts = good if len(good) else learners[0].pool.sample(max(1, rcg_cfg.n_old), team_rng)
        for ln in learners:
            ln.starts = starts
    t_up = time.perf_counter()
    ups = rcg.update_learners(learners, frac)                                    # l. 13-14
    return rows, ups, time.perf_counter() - t_up


def swap_pair(a: rcg.RCGLearner, b: rcg.RCGLearner, strategy: str) -> None:
    """Alg. 1, l. 17 for one pair: critics (PRCG, -ci) or start pools (-i)."""
    if strategy == "pools":
        swap_pools(a, b)
    else:
        swap_critics(a.agent, b.agent)


class Team:
    """The m learners, all in this process. It exists because workers.ProcessTeam holds them in
    worker processes instead, behind the same four methods."""

    def __init__(self, cfg: PRCGConfig, learners: list, rcg_cfg: rcg.RCGConfig, team_rng):
        self.cfg, self.learners, self.rcg_cfg, self.team_rng = cfg, learners, rcg_cfg, team_rng

    def step(self, it: int, frac: float):
        return step(self.learners, it, frac, self.cfg, self.rcg_cfg, self.team_rng)

    def swap(self, pairs: list) -> None:
        for i, j in pairs:
            swap_pair(self.learners[i], self.learners[j], self.cfg.strategy)

    def local(self) -> list:
        """The learners, up to date (ProcessTeam fetches them from its workers)."""
        return self.learners

    def close(self) -> None:
        """Nothing to release here (ProcessTeam ends its workers)."""


class Hooks:
    """What train calls around Alg. 1's loop; these do nothing. The harness's run folder
    (experiments/checkpoints.RunFolder) resumes, evaluates, prints progress and writes checkpoints
    through them."""

    def begin(self, learners: list, team_rng, exchange) -> list:
        """Before the first iteration: the history so far ([] for a new run; a resumed run restores
        its learners, team_rng and exchange here and returns its history)."""
        return []

    def end_iteration(self, history: list, team, team_rng, exchange) -> bool:
        """After each iteration (history[-1] is its row, team.local() its learners): True stops the
        run."""
        return False


def log_row(it: int, event: str, rows: list, ups: list, update_s: float) -> dict:
    """One iteration's history row: the swaps (or exchange) and every learner's statistics, suffixed
    _n."""
    row = {"iteration": it, "swaps": event, "env_steps": sum(r["steps"] for r in rows)}
    for n, (r, u) in enumerate(zip(rows, ups)):
        row.update({f"{k}_{n}": v for k, v in {**r, **u}.items()})
    row["update_s"] = update_s
    return row


def progress_line(row: dict, cfg: PRCGConfig, seconds: float, eta_s: float | None = None) -> str:
    """One iteration in one short line: every learner's pool size, good starts kept and training
    success, the swaps, the iteration's seconds and env steps per second, and (eta_s given) the time
    left."""
    per = lambda k, f: "/".join(format(row[f"{k}_{n}"], f) for n in range(cfg.m))  # noqa: E731
    width = len(str(cfg.iterations))
    swaps = f" swap [{row['swaps']}]" if row["swaps"] else ""
    eta = "" if eta_s is None else f" ETA {int(eta_s) // 60}m{int(eta_s) % 60:02d}s"
    return (f"it {row['iteration']:{width}d}/{cfg.iterations} pool {per('pool', 'd')} "
            f"good {per('good', 'd')} success {per('train_success', '.2f')}{swaps} "
            f"({seconds:.1f} s, "
            f"{row['env_steps'] / max(seconds, 1e-9):.0f} steps/s){eta}")


def train(cfg: PRCGConfig, env_fn, seed: int, rcg_cfg: rcg.RCGConfig | None = None,
          ppo_cfg: ppo.PPOConfig | None = None, hooks: Hooks | None = None, exchange=None,
          make_team=None, verbose: bool = False):
    """Alg. 1: train cfg.m RCG learners with cfg.strategy. Returns (history: one dict per iteration,
    learners).

    env_fn() -> an env with the start-state API (one per learner). hooks: see Hooks (None: none).
    exchange: replaces the swap (baselines.AsyncExchange, ARCG): exchange.start(learners) before a
    new run, then exchange(it, learners) -> event text every iteration. make_team(cfg, env_fn, seed,
    rcg_cfg, ppo_cfg, learners, team_rng, exchange) -> the team that holds the learners (None: Team,
    all in this process; workers.team(W): W worker processes, the same computation). verbose: print
    progress_line after every iteration. A learner whose pool stops growing warns why (rcg.py).
    ppo_cfg None: PPOConfig(bootstrap_truncation=False), the time limit as the task's horizon, as
    R(pi, s0) assumes.
    """
    rcg_cfg, hooks = rcg_cfg or rcg.RCGConfig(), hooks or Hooks()
    ppo_cfg = ppo_cfg or ppo.PPOConfig(bootstrap_truncation=False)
    learners, team_rng = make_learners(cfg, env_fn, seed, rcg_cfg, ppo_cfg)          # l. 1-3
    history = hooks.begin(learners, team_rng, exchange)
    if not history and exchange is not None:
        exchange.start(learners)
    team = (make_team(cfg, env_fn, seed, rcg_cfg, ppo_cfg, learners, team_rng, exchange)
            if make_team else Team(cfg, learners, rcg_cfg, team_rng))
    try:
        for it in range(len(history) + 1, cfg.iterations + 1):                        # l. 4
            t_it = time.perf_counter()
            frac = 1.0 - (it - 1) / cfg.iterations if ppo_cfg.lr_schedule == "linear" else 1.0
            rows, ups, update_s = team.step(it, frac)                                 # l. 5-14
            pairs = []
            if cfg.strategy in SWAPPING and it % cfg.K == 0:                          # l. 15
                pairs = random_pairing(cfg.m, team_rng)                               # l. 16
                team.swap(pairs)                                                      # l. 17
            event = " ".join(f"{i}-{j}" for i, j in pairs)
            if exchange is not None:
                event = exchange(it, team.local())
            history.append(log_row(it, event, rows, ups, update_s))
            if verbose:
                print(progress_line(history[-1], cfg, time.perf_counter() - t_it), flush=True)
            if hooks.end_iteration(history, team, team_rng, exchange):
                break
        return history, team.local()
    finally:
        team.close()


# --------------------------------------------------------------------------------------------------
# A run's state, for checkpoints (tensors and plain Python values only)
# --------------------------------------------------------------------------------------------------
def state(history: list, learners: list, team_rng, exchange) -> dict:
    """Everything a resumed run needs to end bit-identical to an uninterrupted one."""
    return {"iteration": len(history), "history": history, "team_rng": team_rng.bit_generator.state,
            "learners": [ln.state_dict() for ln in learners],
            "exchange": exchange.state_dict() if exchange is not None else {}}


def restore(st: dict, cfg: PRCGConfig, learners: list, team_rng, exchange) -> list:
    """Load `state(...)` into fresh learners, team_rng and exchange; returns the history."""
    for ln, sd in zip(learners, st["learners"]):
        ln.load_state_dict(sd)
    link_common_pool(cfg, learners)
    team_rng.bit_generator.state = st["team_rng"]
    if exchange is not None:
        exchange.load_state_dict(st["exchange"])
    return list(st["history"])
