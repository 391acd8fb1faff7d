"""The batched (model-axis) PPO update against m plain ppo.ppo_update calls."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from toy_envs import TrackEnv

from prcg_minimal import ppo
from prcg_minimal.fast import stacked


def _setup(m=3, seed=0, **kw):
    cfg = ppo.PPOConfig.tiny(batch_steps=200, minibatch=64, **kw)
    agents = [ppo.make_agent(1, 1, cfg, torch.Generator().manual_seed(seed + n)) for n in range(m)]
    batches = [ppo.collect(a, TrackEnv(horizon=3), 200, np.random.default_rng(n), seed=n)[0]
               for n, a in enumerate(agents)]
    return cfg, agents, batches


def _all_tensors(a: ppo.Agent):
    out = [t for net in (a.actor, a.critic) for t in (*net.parameters(), *net.buffers())]
    for opt in (a.actor_opt, a.critic_opt):
        for p in [p for g in opt.param_groups for p in g["params"]]:
            out += [opt.state[p]["exp_avg"], opt.state[p]["exp_avg_sq"], opt.state[p]["step"]]
    return out


@pytest.mark.parametrize("kw", [
    {}, {"max_grad_norm": 0.5, "ent_coef": 0.01},
    # the hand-written backward: no folded linear layer; a folded pair alone; a folded pair after two plain layers
    {"activations": ("tanh", "tanh")}, {"hidden": (16,), "activations": ("identity",)},
    {"hidden": (16, 8, 16), "activations": ("relu", "tanh", "identity")}])
def test_stacked_update_equals_m_plain_updates_twice_in_a_row(kw):
    cfg, agents, batches = _setup(**kw)
    ref_agents = copy.deepcopy(agents)
    for rnd in range(2):  # the second round starts from non-empty Adam states
        gens = [torch.Generator().manual_seed(10 * rnd + n) for n in range(3)]
        ref_gens = [torch.Generator().manual_seed(10 * rnd + n) for n in range(3)]
        bs, ref_bs = copy.deepcopy(batches), copy.deepcopy(batches)
        got = stacked.ppo_update_stacked(agents, bs, cfg, gens, lr_frac=0.7)
        want = [ppo.ppo_update(a, b, cfg, g, lr_frac=0.7) for a, b, g in zip(ref_agents, ref_bs, ref_gens)]
        for g, w in zip(got, want):
            assert g.keys() == w.keys()
            for k in g:
                assert g[k] == pytest.approx(w[k], rel=1e-4, abs=1e-5), k
        for a, r in zip(agents, ref_agents):
            for x, y in zip(_all_tensors(a), _all_tensors(r)):
                torch.testing.assert_close(x, y, rtol=1e-4, atol=1e-5)
    assert float(agents[0].actor_opt.state[agents[0].actor.log_std]["step"]) == 2 * cfg.epochs * 4


def test_stacked_update_rejects_unequal_batches():
    cfg, agents, batches = _setup(m=2)
    batches[1] = ppo.collect(agents[1], TrackEnv(horizon=3), 150, np.random.default_rng(0), seed=0)[0]
    with pytest.raises(ValueError, match=r"equal batch lengths; got \[200, 150\]"):
        stacked.ppo_update_stacked(agents, batches, cfg, [torch.Generator() for _ in range(2)])
