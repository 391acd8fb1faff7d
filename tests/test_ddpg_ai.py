"""DDPG / DDPG-AI / P-DDPG-AI: oracle, parity, swap, determinism, resume, standalone and config tests."""
from __future__ import annotations

import collections
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from prcg_minimal.ddpg_ai import (
    L2_DECAYED,
    PERTURBED,
    Agent,
    DDPGConfig,
    Replay,
    actor_forward,
    critic_forward,
    random_matching,
    soft_update,
    swap_critics,
    td_target,
    train,
)
from prcg_minimal.experiments.ddpg_eval import load_curves


def models(p, idx):
    """Models idx of every tensor of a network: models(p, [j]) is model j alone, m = 1."""
    return {k: v[idx] for k, v in p.items()}


def _batch(m, B, obs_dim=4, zd=4, act_dim=1, seed=0):
    r = np.random.default_rng(seed)
    f = lambda *s: torch.as_tensor(r.standard_normal(s), dtype=torch.float32)
    return {"obs": f(m, B, obs_dim), "z": f(m, B, zd), "act": f(m, B, act_dim).clamp(-1, 1),
            "rew": f(m, B, 1), "obs2": f(m, B, obs_dim), "term": (f(m, B, 1) > 0).float()}


# ---- replay buffer against a plain reference ----
def test_replay_capacity_and_wraparound_match_a_deque():
    buf, ref = Replay(m=2, capacity=5, dims={"x": 1}), [collections.deque(maxlen=5) for _ in range(2)]
    for t in range(13):
        buf.add(x=np.array([[t], [100 + t]], np.float32))
        ref[0].append(t)
        ref[1].append(100 + t)
        assert buf.size == min(t + 1, 5)
    assert buf.pos == 13 % 5
    for j in range(2):  # same multiset of the 5 newest, oldest overwritten first
        assert sorted(buf.data["x"][j, :, 0].tolist()) == sorted(ref[j])
        assert buf.data["x"][j, (buf.pos - 1) % 5, 0] == ref[j][-1]


def test_replay_sampling_is_uniform_and_matches_plain_indexing():
    buf = Replay(m=1, capacity=10, dims={"x": 1})
    for t in range(7):  # not full: only the 7 stored slots may be drawn
        buf.add(x=np.array([[t]], np.float32))
    s = buf.sample(np.random.default_rng(3), 70_000)["x"][0, :, 0]
    idx = np.random.default_rng(3).integers(0, 7, size=(1, 70_000))[0]
    np.testing.assert_array_equal(s, idx.astype(np.float32))  # slot t holds value t
    counts = np.bincount(s.astype(int), minlength=7)
    assert counts.shape == (7,) and np.all(np.abs(counts / 70_000 - 1 / 7) < 0.01)


# ---- oracles ----
def test_soft_update_matches_formula():
    tgt = {"W1": torch.tensor([1.0, 2.0]), "b1": torch.tensor([[0.0]])}
    src = {"b1": torch.tensor([[10.0]]), "W1": torch.tensor([3.0, -2.0])}  # matched by name, not by order
    soft_update(tgt, src, 0.25)
    torch.testing.assert_close(tgt["W1"], torch.tensor([0.75 * 1 + 0.25 * 3, 0.75 * 2 - 0.25 * 2]))
    torch.testing.assert_close(tgt["b1"], torch.tensor([[2.5]]))


def test_td_target_on_hand_batch_terminated_vs_truncated():
    # Target critic made constant: output weights 0, output bias 5, so Q'(s', mu'(s')) = 5 everywhere.
    cfg = DDPGConfig.tiny(method="ddpg", gamma=0.9)
    agent = Agent(cfg, obs_dim=4, act_dim=1, g=torch.Generator().manual_seed(0))
    agent.critic_t["W3"].zero_()
    agent.critic_t["b3"].fill_(5.0)
    b = _batch(1, 3, zd=0)
    b["rew"] = torch.tensor([[[1.0], [2.0], [-1.0]]])
    b["term"] = torch.tensor([[[1.0], [0.0], [0.0]]])  # terminated; truncated (stored as 0); ordinary
    y = agent.targets(b)
    torch.testing.assert_close(y, torch.tensor([[[1.0], [2.0 + 0.9 * 5], [-1.0 + 0.9 * 5]]]))
    assert td_target(torch.tensor(1.0), torch.tensor(0.0), torch.tensor(2.0), 0.5).item() == 2.0


def test_training_stores_truncation_as_not_terminated(monkeypatch):
    # InvertedPendulum's time limit truncates at 1000 steps; force a tiny limit and check the buffer.
    import gymnasium as gym

    import prcg_minimal.ddpg_ai as mod
    real_make = gym.make
    seen = []
    monkeypatch.setattr(mod.gym, "make", lambda eid, **kw: real_make(eid, max_episode_steps=3, **kw))
    orig_add = mod.Replay.add
    monkeypatch.setattr(mod.Replay, "add", lambda self, **tr: (seen.append(tr["term"].copy()),
                                                              orig_add(self, **tr)))
    h = train(DDPGConfig.tiny(epochs=1, cycles=1, param_noise_std=0.0))
    assert len(seen) == 20 and not np.any(np.concatenate(seen))  # every episode ended by truncation
    assert math.isfinite(h[0]["train_return"])  # episodes did end (at step 3) within the 20 steps


# ---- batched models equal separate models ----
def test_stacked_models_match_separate_single_models():
    g = torch.Generator().manual_seed(1)
    pair = Agent(DDPGConfig.tiny(method="p-ddpg-ai", n_models=2), 4, 1, g)
    singles = [Agent(DDPGConfig.tiny(method="ddpg-ai"), 4, 1, g) for _ in range(2)]
    with torch.no_grad():
        for j, s in enumerate(singles):
            for dst, src in [(s.actor, pair.actor), (s.critic, pair.critic), (s.actor_t, pair.actor_t),
                             (s.critic_t, pair.critic_t)]:
                for k, v in models(src, [j]).items():
                    dst[k].copy_(v)
    for step in range(3):
        b = _batch(2, 8, seed=step)
        pair.train_step(b)
        for j, s in enumerate(singles):
            s.train_step({k: v[j:j + 1] for k, v in b.items()})
    for j, s in enumerate(singles):
        for net in ("actor", "critic", "critic_t"):
            for k, v in getattr(s, net).items():
                torch.testing.assert_close(v[0], getattr(pair, net)[k][j], rtol=1e-5, atol=1e-6)


def test_stacked_forward_equals_each_model_alone_and_models_do_not_mix():
    agent = Agent(DDPGConfig.tiny(method="p-ddpg-ai"), 4, 1, torch.Generator().manual_seed(2))
    with torch.no_grad():  # biases and layer norms start equal in every model: make every tensor differ per
        # model, so that any tensor taken from the wrong model (or broadcast from one) shows
        for v in list(agent.actor.values()) + list(agent.critic.values()):
            v.add_(0.1 * torch.randn(v.shape, generator=torch.Generator().manual_seed(v.numel())))
    b = _batch(4, 6, seed=3)
    x = agent.inputs(b["obs"], b["z"])
    mu, q = actor_forward(agent.actor, x), critic_forward(agent.critic, x, b["act"])
    assert mu.shape == (4, 6, 1) and q.shape == (4, 6, 1)
    for j in range(4):
        torch.testing.assert_close(actor_forward(models(agent.actor, [j]), x[j:j + 1]), mu[j:j + 1],
                                   rtol=0, atol=1e-6)
        torch.testing.assert_close(critic_forward(models(agent.critic, [j]), x[j:j + 1], b["act"][j:j + 1]),
                                   q[j:j + 1], rtol=0, atol=1e-6)
    x2 = x.clone()
    x2[1] += 1.0  # changing model 1's inputs moves model 1's outputs only
    mu2 = actor_forward(agent.actor, x2)
    assert torch.equal(mu2[[0, 2, 3]], mu[[0, 2, 3]]) and not torch.equal(mu2[1], mu[1])


def test_parameter_noise_touches_exactly_the_named_tensors_per_model_sigma():
    agent = Agent(DDPGConfig.tiny(method="p-ddpg-ai"), 4, 1, torch.Generator().manual_seed(0))
    assert set(PERTURBED) == {k for k in agent.actor if not k.startswith("ln_")}  # weights and biases only
    noisy = agent.perturbed(torch.Generator().manual_seed(1), [0.0, 0.1, 0.1, 1.0])
    assert list(noisy) == list(agent.actor)
    for k, v in agent.actor.items():
        d = noisy[k] - v.detach()
        assert not noisy[k].requires_grad and noisy[k].data_ptr() != v.data_ptr()  # a frozen copy
        if k not in PERTURBED:
            assert torch.equal(d, torch.zeros_like(d)), k
            continue
        assert torch.equal(d[0], torch.zeros_like(d[0])), k  # sigma_0 = 0: model 0 unperturbed
        assert (d[1] != 0).all() and (d[3] != 0).all(), k
    big = torch.cat([(noisy[k] - agent.actor[k].detach())[3].flatten() for k in PERTURBED])
    small = torch.cat([(noisy[k] - agent.actor[k].detach())[1].flatten() for k in PERTURBED])
    assert 0.8 < big.std().item() < 1.2 and 0.08 < small.std().item() < 0.12  # N(0, sigma_j^2) per model
    off = Agent(DDPGConfig.tiny(param_noise_std=0.0), 4, 1, torch.Generator().manual_seed(0))
    live = off.perturbed(torch.Generator().manual_seed(1), off.noise_std)  # no noise: views of the live actor
    assert all(live[k].data_ptr() == v.data_ptr() for k, v in off.actor.items())


# ---- P-DDPG-AI swap ----
def test_random_matching_is_a_perfect_matching():
    for s in range(20):
        perm = random_matching(np.random.default_rng(s), 4)
        assert np.all(perm[perm] == np.arange(4)) and np.all(perm != np.arange(4))


def test_swap_moves_critic_target_and_adam_state_and_nothing_else():
    agent = Agent(DDPGConfig.tiny(method="p-ddpg-ai"), 4, 1, torch.Generator().manual_seed(0))
    agent.train_step(_batch(4, 8))
    agent.update_normalizer(np.random.default_rng(0).standard_normal((4, 5, 4)))
    agent.noise_std = [0.1, 0.2, 0.3, 0.4]
    before = {net: {k: v.detach().clone() for k, v in getattr(agent, net).items()}
              for net in ("critic", "critic_t", "actor", "actor_t")}
    c_m = {k: agent.critic_opt.state[p]["exp_avg_sq"].clone() for k, p in agent.critic.items()}
    a_m = {k: agent.actor_opt.state[p]["exp_avg"].clone() for k, p in agent.actor.items()}
    norm, noise = (agent.mean.clone(), agent.std.clone()), list(agent.noise_std)
    perm = np.array([2, 3, 0, 1])
    swap_critics(agent, perm)
    for k, p in agent.critic.items():
        torch.testing.assert_close(p.detach(), before["critic"][k][perm])
        torch.testing.assert_close(agent.critic_t[k], before["critic_t"][k][perm])
        torch.testing.assert_close(agent.critic_opt.state[p]["exp_avg_sq"], c_m[k][perm])
        assert not torch.equal(p.detach(), before["critic"][k]) or torch.equal(p[0], p[2])
    for k, p in agent.actor.items():  # actors, their targets and moments stay put
        assert torch.equal(p.detach(), before["actor"][k])
        assert torch.equal(agent.actor_t[k], before["actor_t"][k])
        assert torch.equal(agent.actor_opt.state[p]["exp_avg"], a_m[k])
    assert torch.equal(agent.mean, norm[0]) and torch.equal(agent.std, norm[1]) and agent.noise_std == noise
    x, a = agent.inputs(_batch(4, 3)["obs"], _batch(4, 3)["z"]), torch.zeros(4, 3, 1)
    q_after = critic_forward(agent.critic, x, a)
    swap_critics(agent, perm)  # a matching is an involution: swapping twice restores
    torch.testing.assert_close(critic_forward(agent.critic, x[perm], a), q_after[perm])
    torch.testing.assert_close(agent.critic["W1"].detach(), before["critic"]["W1"])


# ---- smoke, determinism, run folder, standalone ----
def _strip(h):
    return [{k: v for k, v in r.items() if k not in ("steps_per_s", "wall_s")} for r in h]


def test_tiny_runs_are_deterministic_per_seed():
    cfg = DDPGConfig.tiny(method="p-ddpg-ai")
    h1, h2 = train(cfg), train(cfg)
    assert _strip(h1) == _strip(h2)
    h3 = train(DDPGConfig.tiny(method="p-ddpg-ai", seed=1))
    assert _strip(h3) != _strip(h1)
    assert all(math.isfinite(r["critic_loss"]) and r["eval_return"] > 0 for r in h1)


def test_run_folder_holds_config_and_progress(tmp_path):
    import csv
    import json
    cfg = DDPGConfig.tiny(method="ddpg-ai", epochs=3)
    h = train(cfg, run_dir=str(tmp_path / "a"))
    assert json.loads((tmp_path / "a" / "config.json").read_text())["method"] == "ddpg-ai"
    rows = list(csv.DictReader(open(tmp_path / "a" / "progress.csv")))
    assert [float(r["eval_return"]) for r in rows] == [r["eval_return"] for r in h] and len(rows) == 3


def test_module_runs_alone_in_an_empty_folder(standalone):
    out = standalone(["prcg_minimal/ddpg_ai.py"], "import ddpg_ai\n"
                     "h = ddpg_ai.train(ddpg_ai.DDPGConfig.tiny(method='p-ddpg-ai', epochs=1))\n"
                     "print('RET', h[-1]['eval_return'])\n")
    assert "RET" in out and float(out.split("RET")[1]) > 0


# ---- bad configs ----
@pytest.mark.parametrize("kw, msg", [
    ({"method": "td3"}, "method must be one of"),
    ({"method": "p-ddpg-ai", "n_models": 3}, "n_models must be even and >= 2"),
    ({"method": "ddpg", "n_models": 4}, "n_models must be 1 for ddpg"),
    ({"batch_size": 0}, "batch_size must be >= 1"),
    ({"tau": 1.5}, r"tau must be in \(0, 1\]"),
    ({"gamma": 0.0}, r"gamma must be in \(0, 1\]"),
    ({"actor_lr": -1e-3}, "actor_lr must be > 0"),
    ({"critic_l2": -1.0}, "critic_l2 must be >= 0"),
    ({"param_noise_std": -0.1}, "param_noise_std must be >= 0"),
    ({"param_noise_adapt": 0.9}, "param_noise_adapt must be >= 1"),
    ({"seed": 1000}, r"seed must be in \[0, 999\]"),
])
def test_bad_configs_raise(kw, msg):
    with pytest.raises(ValueError, match=msg):
        DDPGConfig(**kw)


def test_defaults_are_baselines_2018():
    c = DDPGConfig(method="p-ddpg-ai")
    assert (c.actor_lr, c.critic_lr, c.critic_l2, c.tau, c.gamma, c.batch_size, c.buffer_size) == \
        (1e-4, 1e-3, 1e-2, 0.01, 0.99, 64, 1_000_000)
    assert (c.cycles, c.rollout_steps, c.train_steps, c.hidden, c.param_noise_std) == (20, 100, 50, 64, 0.2)
    assert (c.n_models, c.swap_every) == (4, 20) and DDPGConfig().n_models == 1


def test_sweep_writes_finished_curves_and_skips_them_on_rerun(tmp_path, capsys):
    from prcg_minimal.experiments.ddpg_eval import sweep
    out, res = str(tmp_path / "runs"), str(tmp_path / "res" / "curves.csv")
    sweep(out, res, ["InvertedPendulum-v5"], ["ddpg", "p-ddpg-ai"], range(2), epochs=1, make=DDPGConfig.tiny)
    first = Path(res).read_text()
    curves = load_curves(res)
    assert set(curves) == {("InvertedPendulum-v5", "ddpg"), ("InvertedPendulum-v5", "p-ddpg-ai")}
    steps, ret = curves[("InvertedPendulum-v5", "ddpg")]
    assert steps.tolist() == [40] and ret.shape == (2, 1)
    capsys.readouterr()
    sweep(out, res, ["InvertedPendulum-v5"], ["ddpg", "p-ddpg-ai"], range(2), epochs=1, make=DDPGConfig.tiny)
    assert capsys.readouterr().out == "" and Path(res).read_text() == first  # finished runs are not redone


def test_network_shapes_and_parameter_order():
    a = Agent(DDPGConfig.tiny(method="p-ddpg-ai", hidden=12), 4, 1, torch.Generator().manual_seed(0))
    # actor: W1 (m, 8, 12), W2 (m, 12, 12), W3 (m, 12, 1); critic layer 2 takes [h1, a]: (m, 13, 12)
    assert [tuple(a.actor[k].shape) for k in ("W1", "W2", "W3")] == [(4, 8, 12), (4, 12, 12), (4, 12, 1)]
    assert [tuple(a.critic[k].shape) for k in ("W1", "W2", "W3")] == [(4, 8, 12), (4, 13, 12), (4, 12, 1)]
    assert list(a.actor) == ["W1", "b1", "ln_g1", "ln_b1", "W2", "b2", "ln_g2", "ln_b2", "W3", "b3"]
    assert tuple(a.actor["ln_g2"].shape) == (4, 1, 12) and tuple(a.critic["b3"].shape) == (4, 1, 1)


def test_no_swap_control_is_labelled_and_never_swaps(tmp_path, monkeypatch):
    import functools

    import prcg_minimal.ddpg_ai as mod
    from prcg_minimal.experiments import ddpg_eval
    swaps = []
    monkeypatch.setattr(mod, "swap_critics", lambda agent, perm: swaps.append(perm))
    res = str(tmp_path / "c.csv")
    ddpg_eval.sweep(str(tmp_path / "r"), res, ["InvertedPendulum-v5"], ["p-ddpg-ai"], [0], epochs=1,
              make=functools.partial(DDPGConfig.tiny, swap_every=mod.NO_SWAP))
    assert swaps == [] and set(load_curves(res)) == {("InvertedPendulum-v5", "p-ddpg-ai-noswap")}
    train(DDPGConfig.tiny(method="p-ddpg-ai", epochs=1))  # swap_every=1 in tiny: 2 cycles, 2 swaps
    assert len(swaps) == 2


# ---- one update against a plain single-model reference (loss signs, gradient paths, L2 scope) ----
def _ref_mlp(p, x, a=None):
    """Plain re-statement of the Baselines 2018 nets: dense -> layer norm -> ReLU, twice; the critic's
    action joins after the first hidden layer."""
    def hidden(x, i):
        h = x @ p[f"W{i}"][0] + p[f"b{i}"][0]
        h = (h - h.mean(-1, keepdim=True)) / torch.sqrt(h.var(-1, unbiased=False, keepdim=True) + 1e-5)
        return torch.relu(h * p[f"ln_g{i}"][0] + p[f"ln_b{i}"][0])
    h = hidden(x, 1)
    h = hidden(h if a is None else torch.cat([h, a], -1), 2)
    out = h @ p["W3"][0] + p["b3"][0]
    return torch.tanh(out) if a is None else out


def test_train_step_gradients_match_a_plain_ddpg_update():
    cfg = DDPGConfig.tiny(method="ddpg", gamma=0.9, critic_l2=0.0)
    agent = Agent(cfg, obs_dim=4, act_dim=1, g=torch.Generator().manual_seed(0))
    with torch.no_grad():  # targets differ from the live nets, so a target/live mix-up shows
        for p in list(agent.actor_t.values()) + list(agent.critic_t.values()):
            p.add_(0.05 * torch.randn(p.shape, generator=torch.Generator().manual_seed(p.numel())))
    b = _batch(1, 16, zd=0)
    agent.update_normalizer(b["obs"].numpy() * 3 + 1)  # a non-trivial normalizer
    crit = {k: p.detach().clone().requires_grad_() for k, p in agent.critic.items()}
    act = {k: p.detach().clone().requires_grad_() for k, p in agent.actor.items()}
    x, x2 = (((b[k][0] - agent.mean[0]) / agent.std[0]).clamp(-5, 5) for k in ("obs", "obs2"))
    with torch.no_grad():
        y = b["rew"][0] + 0.9 * (1 - b["term"][0]) * _ref_mlp(agent.critic_t, x2, _ref_mlp(agent.actor_t, x2))
    ref_c = torch.autograd.grad(((_ref_mlp(crit, x, b["act"][0]) - y) ** 2).mean(), list(crit.values()))
    ref_a = torch.autograd.grad(-_ref_mlp(crit, x, _ref_mlp(act, x)).mean(), list(act.values()))
    agent.critic_opt.step = agent.actor_opt.step = lambda *a, **k: None  # keep the grads, skip the step
    agent.train_step(b)
    for p, r in zip(agent.critic.values(), ref_c, strict=True):  # the actor's loss leaves the critic no gradient
        torch.testing.assert_close(p.grad, r, rtol=1e-4, atol=1e-6)
    for p, r in zip(agent.actor.values(), ref_a, strict=True):
        torch.testing.assert_close(p.grad, r, rtol=1e-4, atol=1e-6)


def test_critic_l2_reaches_hidden_weights_only():
    agent = Agent(DDPGConfig.tiny(critic_l2=0.5), 4, 1, torch.Generator().manual_seed(0))
    decay = {id(p): grp["weight_decay"] for grp in agent.critic_opt.param_groups for p in grp["params"]}
    assert {k: decay[id(p)] for k, p in agent.critic.items() if decay[id(p)]} == {"W1": 0.5, "W2": 0.5}
    assert L2_DECAYED == ("W1", "W2") and set(decay.values()) == {0.5, 0.0}


def test_the_benchmarks_sb3_settings_match_sb3_ddpg_defaults():
    import importlib.util
    import inspect
    sb3 = pytest.importorskip("stable_baselines3")
    d = {k: v.default for k, v in inspect.signature(sb3.DDPG.__init__).parameters.items()}
    spec = importlib.util.spec_from_file_location("bench", Path(__file__).parents[1] / "benchmarks/ddpg_vs_sb3.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    c = DDPGConfig(**bench.SB3_WORK)
    assert (c.actor_lr, c.critic_lr) == (d["learning_rate"],) * 2
    assert (c.batch_size, c.tau, c.gamma) == (d["batch_size"], d["tau"], d["gamma"])
    assert c.train_steps / c.rollout_steps == d["gradient_steps"] / d["train_freq"]
    assert d["action_noise"] is None and c.param_noise_std == 0 and c.critic_l2 == 0
    assert c.cycles * c.rollout_steps == DDPGConfig().cycles * DDPGConfig().rollout_steps  # 2000-step epochs


def test_normalizer_tracks_the_data():
    obs = np.random.default_rng(0).normal(3.0, 2.0, (1, 500, 4))
    on = Agent(DDPGConfig.tiny(), 4, 1, torch.Generator().manual_seed(0))
    assert torch.equal(on.mean, torch.zeros(1, 1, 4)) and torch.equal(on.std, torch.ones(1, 1, 4))
    on.update_normalizer(obs)
    torch.testing.assert_close(on.mean[0, 0], torch.as_tensor(obs[0].mean(0), dtype=torch.float32), atol=1e-3,
                               rtol=0)
    torch.testing.assert_close(on.std[0, 0], torch.as_tensor(obs[0].std(0), dtype=torch.float32), atol=1e-2, rtol=0)
