"""The actor's mean action as a folded numpy function: what the lockstep rollouts act with and the harness
evaluates live models with.

Project dependencies: none (numpy, torch; it reads a ppo.Actor's modules).

    folded_mean(actor) -> f: obs (obs_dim,) or (N, obs_dim) float32 -> mean action (act_dim,) or (N, act_dim)

Against ppo.numpy_policy (the plain copy ppo.collect acts with), two speed steps: it takes a batch of
observations at once (the lockstep lanes), and it folds every Linear - identity - Linear into one Linear,

    (h W1 + b1) W2 + b2 = h (W1 W2) + (b1 W2 + b2),

which with the paper's "linear after the second" hidden layer drops the (N, 256) x (256, 256) product from every
step. The products are taken in float32, so it equals actor.mean up to float rounding (tests/test_lockstep.py).
A snapshot: it does not follow later updates of the weights.
"""
from __future__ import annotations

import numpy as np
from torch import nn

_NP = {nn.Tanh: np.tanh, nn.ReLU: lambda h: np.maximum(h, 0), nn.Identity: lambda h: h}


def folded_mean(actor):
    layers = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
              if isinstance(m, nn.Linear) else _NP[type(m)] for m in actor.mu]     # (in, out) weights
    i = 0
    while i + 2 < len(layers):
        if isinstance(layers[i], tuple) and layers[i + 1] is _NP[nn.Identity]:
            (w1, b1), (w2, b2) = layers[i], layers[i + 2]
            layers[i:i + 3] = [(w1 @ w2, b1 @ w2 + b2)]
        else:
            i += 1
    mean = actor.norm.mean.numpy().astype(np.float32)
    inv_std = (1.0 / np.sqrt(actor.norm.var.numpy() + 1e-8)).astype(np.float32)
    enabled, clip = actor.norm.enabled, np.float32(actor.norm.clip)

    def f(obs: np.ndarray) -> np.ndarray:
        h = np.clip((obs - mean) * inv_std, -clip, clip) if enabled else obs
        for layer in layers:
            h = h @ layer[0] + layer[1] if isinstance(layer, tuple) else layer(h)
        return h
    return f
