"""The actor's mean action as a folded numpy function: what the lockstep rollouts act with and the harness
evaluates live models with.

Project dependencies: prcg_minimal.ppo (copy ppo.py beside this file; the import falls back to `ppo`).

    folded_mean(actor) -> f: obs (obs_dim,) or (N, obs_dim) float32 -> mean action (act_dim,) or (N, act_dim)

Against ppo.numpy_policy (the plain copy ppo.collect acts with), one speed step: it folds every Linear - identity -
Linear into one Linear,

    (h W1 + b1) W2 + b2 = h (W1 W2) + (b1 W2 + b2),

which with the paper's "linear after the second" hidden layer drops the (N, 256) x (256, 256) product from every
step: fold() here, on ppo.actor_layers, then ppo.numpy_policy. The products are taken in float32, so it equals
actor.mean up to float rounding (tests/test_lockstep.py). A snapshot: it does not follow later updates. The export
(experiments/policy_file.py) folds the same way in float64.
"""
from __future__ import annotations

import numpy as np

if __package__:  # imported from the package
    from prcg_minimal import ppo
else:  # a copy beside its dependencies: their copies, even where the package is installed
    import ppo

ACTIVATIONS = ("tanh", "relu", "identity")


def fold(weights: list, biases: list, activations: list, dtype=np.float64) -> tuple[list, list, list]:
    """Merge every Linear - identity - Linear into one Linear, (h W1 + b1) W2 + b2 = h (W1 W2) + (b1 W2 + b2): the
    paper's (tanh, identity) actor becomes two layers. weights[i] (in, out), biases[i] (out,), activations[i] the
    one after layer i (one fewer than layers); returns the three lists folded, the products taken in `dtype`."""
    if not len(weights) == len(biases) == len(activations) + 1:
        raise ValueError(f"fold: need len(weights) == len(biases) == len(activations) + 1; got "
                         f"{len(weights)}, {len(biases)}, {len(activations)}")
    bad = [a for a in activations if a not in ACTIVATIONS]
    if bad:
        raise ValueError(f"fold: activations must be in {sorted(ACTIVATIONS)}; got {bad[0]!r}")
    ws, bs, acts = [np.asarray(w, dtype) for w in weights], [np.asarray(b, dtype) for b in biases], list(activations)
    i = 0
    while i < len(acts):
        if acts[i] == "identity":  # layer i absorbs layer i + 1; a run of identities keeps folding at i
            ws[i:i + 2], bs[i:i + 2] = [ws[i] @ ws[i + 1]], [bs[i] @ ws[i + 1] + bs[i + 1]]
            del acts[i]
        else:
            i += 1
    return ws, bs, acts


def folded_mean(actor):
    """ppo.numpy_policy with its layers folded (float32 products)."""
    return ppo.numpy_policy(actor, fold(*ppo.actor_layers(actor), np.float32))
