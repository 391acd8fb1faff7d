"""The actor's mean action as a folded numpy function: what the lockstep rollouts act with and the harness
evaluates live models with.

Project dependencies: prcg_minimal.ppo (copy ppo.py beside this file; the import falls back to `ppo`).

    folded_mean(actor) -> f: obs (obs_dim,) or (N, obs_dim) float32 -> mean action (act_dim,) or (N, act_dim)

Against ppo.numpy_policy (the plain copy ppo.collect acts with), one speed step: it folds every Linear - identity -
Linear into one Linear,

    (h W1 + b1) W2 + b2 = h (W1 W2) + (b1 W2 + b2),

which with the paper's "linear after the second" hidden layer drops the (N, 256) x (256, 256) product from every
step, and then runs the folded layers through ppo.numpy_policy. The products are taken in float32, so it equals
actor.mean up to float rounding (tests/test_lockstep.py). A snapshot: it does not follow later updates.
"""
from __future__ import annotations

from types import SimpleNamespace

import torch
from torch import nn

try:
    from prcg_minimal import ppo
except ImportError:  # copied beside ppo.py
    import ppo


def folded_mean(actor):
    layers = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()) if isinstance(m, nn.Linear)
              else m for m in actor.mu]                                  # (in, out) weights, (out,) biases
    i = 0
    while i + 2 < len(layers):
        if isinstance(layers[i], tuple) and isinstance(layers[i + 1], nn.Identity):
            (w1, b1), (w2, b2) = layers[i], layers[i + 2]
            layers[i:i + 3] = [(w1 @ w2, b1 @ w2 + b2)]
        else:
            i += 1
    modules = []
    for layer in layers:  # the folded weights back as Linear modules, for ppo.numpy_policy to read
        if isinstance(layer, tuple):
            lin = nn.Linear(*layer[0].shape)
            with torch.no_grad():
                lin.weight.copy_(torch.from_numpy(layer[0].T.copy()))
                lin.bias.copy_(torch.from_numpy(layer[1]))
            layer = lin
        modules.append(layer)
    return ppo.numpy_policy(SimpleNamespace(mu=modules, norm=actor.norm))
