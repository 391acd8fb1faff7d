"""Fast paths: the same algorithm as the plain modules, arranged for speed; the figure runs switch them on.

Project dependencies: prcg_minimal.swap, .rcg, .ppo (the plain path these plug into).

    lockstep.py   SampleNearby walks and PPO rollouts of many states per numpy call, a numpy policy snapshot
                  (replaces RCGLearner.sample_nearby and .rollouts; envs with batch_step only)
    stacked.py    the PPO update of the m models in one batched pass with hand-written gradients
                  (replaces swap.update_each; equal to m ppo.ppo_update calls up to float rounding)
    parallel.py   the m learners in W worker processes (replaces swap.Team; W divides m; not for the
                  common-pool strategies or ARCG's exchange)

FastPath bundles the three switches and gives swap.train its plug points (learner_cls, update, make_team,
name). The plain path is swap.train(..., fast=None): what a reader of ppo.py, rcg.py and swap.py studies.
Parity tests (tests/test_stacked.py, tests/test_lockstep.py, tests/test_parallel.py) prove each equal to it:
exactly where the arithmetic is the same, in distribution where the order of random draws differs.
"""
from __future__ import annotations

from dataclasses import dataclass

from prcg_minimal import swap
from prcg_minimal.fast import lockstep, stacked


@dataclass(frozen=True)
class FastPath:
    """Which fast paths a run uses (all on by default: the figure runs' setting)."""

    lockstep: bool = True
    """SampleNearby and rollouts in lockstep where the env offers batch_step (lockstep.py)."""
    stacked: bool = True
    """The m PPO updates in one batched pass (stacked.py)."""
    workers: int = 1
    """Worker processes holding the m learners (parallel.py); 1: all in this process."""

    def __post_init__(self):
        if self.workers < 1:
            raise ValueError(f"FastPath.workers must be >= 1; got {self.workers}")

    @property
    def name(self) -> str:
        """What a checkpoint records: e.g. 'lockstep+stacked', 'plain+2 workers'."""
        parts = [p for p, on in (("lockstep", self.lockstep), ("stacked", self.stacked)) if on] or ["plain"]
        return "+".join(parts) + (f"+{self.workers} workers" if self.workers > 1 else "")

    @property
    def learner_cls(self):
        return lockstep.LockstepLearner if self.lockstep else swap.rcg.RCGLearner

    @property
    def update(self):
        return stacked.update_learners if self.stacked else None

    def make_team(self, cfg, env_fn, seed, rcg_cfg, ppo_cfg, learners, pair_rng, exchange=None):
        """swap.Team in this process, or parallel.ProcessTeam over `workers` processes."""
        if self.workers == 1:
            return swap.Team(cfg, learners, rcg_cfg, ppo_cfg, pair_rng, self.update)
        if cfg.m % self.workers or self.workers > cfg.m:
            raise ValueError(f"workers must be a divisor of m = {cfg.m}; got {self.workers}")
        if cfg.strategy.startswith("common"):
            raise ValueError(f"workers must be 1 for the common-pool strategy {cfg.strategy!r}; got {self.workers}")
        if exchange is not None:
            raise ValueError(f"workers must be 1 with an exchange hook (ARCG); got {self.workers}")
        from prcg_minimal.fast import parallel

        return parallel.ProcessTeam(cfg, env_fn, seed, rcg_cfg, ppo_cfg, learners, self.workers, self.learner_cls,
                                    self.update)
