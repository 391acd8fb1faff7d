"""The actor's mean action as a folded numpy function: what the lockstep rollouts act with and the harness
evaluates live models with.

Project dependencies: prcg_minimal.ppo (copy ppo.py beside this file; the import falls back to `ppo`).

    folded_mean(actor) -> f: obs (obs_dim,) or (N, obs_dim) float32 -> mean action (act_dim,) or (N, act_dim)

Against ppo.numpy_policy (the plain copy ppo.collect acts with), one speed step: it folds every Linear - identity -
Linear into one Linear,

    (h W1 + b1) W2 + b2 = h (W1 W2) + (b1 W2 + b2),

which with the paper's "linear after the second" hidden layer drops the (N, 256) x (256, 256) product from every
step: ppo.numpy_policy(actor, folded=True), the fold written once in ppo.fold. The products are taken in float32,
so it equals actor.mean up to float rounding (tests/test_lockstep.py). A snapshot: it does not follow later
updates.
"""
from __future__ import annotations

try:
    from prcg_minimal import ppo
except ImportError:  # copied beside ppo.py
    import ppo


def folded_mean(actor):
    """ppo.numpy_policy with its layers folded (ppo.fold, float32 products)."""
    return ppo.numpy_policy(actor, folded=True)
