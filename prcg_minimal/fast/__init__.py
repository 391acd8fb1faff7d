"""Fast paths: the same algorithm as the plain modules, arranged for speed; the figure runs switch them on.

Project dependencies: none here (this file is the map); the modules plug into prcg_minimal.swap, .rcg, .ppo.

    lockstep.py   SampleNearby walks and PPO rollouts of many states per numpy call, a numpy policy snapshot
                  (replaces RCGLearner.sample_nearby and .rollouts; envs with batch_step only)
    folded.py     the actor's mean folded into fewer numpy layers (the lockstep policy; the harness evaluates
                  live models with it)
    parallel.py   the m learners in W worker processes (replaces swap.Team; W divides m; not for the
                  common-pool strategies or ARCG's exchange)

FastPath (path.py) bundles the switches and gives swap.train its two plug points (learner_cls, make_team) and
the name a checkpoint records. The plain path is swap.train(..., fast=None): what a reader of ppo.py, rcg.py and
swap.py studies; both run the same update (rcg.update_learners). Parity tests (tests/test_lockstep.py,
tests/test_parallel.py) prove each equal to it: exactly where the arithmetic is the same, in distribution where
the order of random draws differs.
"""
