"""FastPath: which fast paths a run uses, and the plug points swap.train takes them through.

Project dependencies: prcg_minimal.swap, .rcg, .fast.lockstep (and .fast.parallel for workers > 1).
"""
from __future__ import annotations

from dataclasses import dataclass

from prcg_minimal import rcg, swap
from prcg_minimal.fast import lockstep


@dataclass(frozen=True)
class FastPath:
    """Which fast paths a run uses (all on by default: the figure runs' setting)."""

    lockstep_walks: bool = True
    """SampleNearby walks and rollouts in lockstep where the env offers batch_step (lockstep.py)."""
    workers: int = 1
    """Worker processes holding the m learners (parallel.py); 1: all in this process."""

    def __post_init__(self):
        if self.workers < 1:
            raise ValueError(f"FastPath.workers must be >= 1; got {self.workers}")

    @property
    def name(self) -> str:
        """What a checkpoint records: e.g. 'lockstep', 'plain+2 workers'."""
        workers = f"+{self.workers} workers" if self.workers > 1 else ""
        return ("lockstep" if self.lockstep_walks else "plain") + workers

    @property
    def learner_cls(self):
        return lockstep.LockstepLearner if self.lockstep_walks else rcg.RCGLearner

    def make_team(self, cfg, env_fn, seed, rcg_cfg, ppo_cfg, learners, team_rng, exchange=None):
        """swap.Team in this process, or parallel.ProcessTeam over `workers` processes."""
        if self.workers == 1:
            return swap.Team(cfg, learners, rcg_cfg, team_rng)
        if cfg.m % self.workers or self.workers > cfg.m:
            raise ValueError(f"workers must be a divisor of m = {cfg.m}; got {self.workers}")
        if cfg.strategy.startswith("common"):
            raise ValueError(f"workers must be 1 for the common-pool strategy {cfg.strategy!r}; got {self.workers}")
        if exchange is not None:
            raise ValueError(f"workers must be 1 with an exchange hook (ARCG); got {self.workers}")
        from prcg_minimal.fast import parallel

        return parallel.ProcessTeam(cfg, env_fn, seed, rcg_cfg, ppo_cfg, learners, self.workers, self.learner_cls)
