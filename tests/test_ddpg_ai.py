"""DDPG / DDPG-AI / P-DDPG-AI: oracle, parity, swap, determinism, resume, standalone and config tests."""
from __future__ import annotations

import collections
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from prcg_minimal.ddpg_ai import (
    Agent,
    DDPGConfig,
    Replay,
    critic_forward,
    random_matching,
    soft_update,
    td_target,
    train,
)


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
    tgt = [torch.tensor([1.0, 2.0]), torch.tensor([[0.0]])]
    src = [torch.tensor([3.0, -2.0]), torch.tensor([[10.0]])]
    soft_update(tgt, src, 0.25)
    torch.testing.assert_close(tgt[0], torch.tensor([0.75 * 1 + 0.25 * 3, 0.75 * 2 - 0.25 * 2]))
    torch.testing.assert_close(tgt[1], torch.tensor([[2.5]]))


def test_td_target_on_hand_batch_terminated_vs_truncated():
    # Target critic made constant: output weights 0, output bias 5, so Q'(s', mu'(s')) = 5 everywhere.
    cfg = DDPGConfig.tiny(method="ddpg", gamma=0.9)
    agent = Agent(cfg, obs_dim=4, act_dim=1, g=torch.Generator().manual_seed(0))
    agent.critic_t[8].zero_()
    agent.critic_t[9].fill_(5.0)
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
    train(DDPGConfig.tiny(epochs=1, cycles=1, param_noise_std=0.0))
    assert len(seen) == 20 and not np.any(np.concatenate(seen))  # every episode ended by truncation


# ---- batched models equal separate models ----
def test_stacked_models_match_separate_single_models():
    g = torch.Generator().manual_seed(1)
    pair = Agent(DDPGConfig.tiny(method="p-ddpg-ai", n_models=2), 4, 1, g)
    singles = [Agent(DDPGConfig.tiny(method="ddpg-ai"), 4, 1, g) for _ in range(2)]
    with torch.no_grad():
        for j, s in enumerate(singles):
            for dst, src in [(s.actor, pair.actor), (s.critic, pair.critic), (s.actor_t, pair.actor_t),
                             (s.critic_t, pair.critic_t)]:
                for p, q in zip(dst, src):
                    p.copy_(q[j:j + 1])
    for step in range(3):
        b = _batch(2, 8, seed=step)
        pair.train_step(b)
        for j, s in enumerate(singles):
            s.train_step({k: v[j:j + 1] for k, v in b.items()})
    for j, s in enumerate(singles):
        for p, q in zip(s.actor + s.critic + s.critic_t, pair.actor + pair.critic + pair.critic_t):
            torch.testing.assert_close(p[0], q[j], rtol=1e-5, atol=1e-6)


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
    before = {k: [t.detach().clone() for t in v] for k, v in
              [("critic", agent.critic), ("critic_t", agent.critic_t), ("actor", agent.actor),
               ("actor_t", agent.actor_t)]}
    st = lambda opt, p, key: opt.state[p][key].clone()
    c_m = [st(agent.critic_opt, p, "exp_avg_sq") for p in agent.critic]
    a_m = [st(agent.actor_opt, p, "exp_avg") for p in agent.actor]
    norm, noise = (agent.mean.clone(), agent.std.clone()), list(agent.noise_std)
    perm = np.array([2, 3, 0, 1])
    agent.swap_critics(perm)
    for i, p in enumerate(agent.critic):
        torch.testing.assert_close(p.detach(), before["critic"][i][perm])
        torch.testing.assert_close(agent.critic_t[i], before["critic_t"][i][perm])
        torch.testing.assert_close(agent.critic_opt.state[p]["exp_avg_sq"], c_m[i][perm])
        assert not torch.equal(p.detach(), before["critic"][i]) or torch.equal(p[0], p[2])
    for i, p in enumerate(agent.actor):  # actors, their targets and moments stay put
        assert torch.equal(p.detach(), before["actor"][i])
        assert torch.equal(agent.actor_t[i], before["actor_t"][i])
        assert torch.equal(agent.actor_opt.state[p]["exp_avg"], a_m[i])
    assert torch.equal(agent.mean, norm[0]) and torch.equal(agent.std, norm[1]) and agent.noise_std == noise
    x, a = agent.inputs(_batch(4, 3)["obs"], _batch(4, 3)["z"]), torch.zeros(4, 3, 1)
    q_after = critic_forward(agent.critic, x, a)
    agent.swap_critics(perm)  # a matching is an involution: swapping twice restores
    torch.testing.assert_close(critic_forward(agent.critic, x[perm], a), q_after[perm])
    torch.testing.assert_close(agent.critic[0].detach(), before["critic"][0])


# ---- smoke, determinism, resume, standalone ----
def _strip(h):
    return [{k: v for k, v in r.items() if k not in ("steps_per_s", "wall_s")} for r in h]


def test_tiny_runs_are_deterministic_per_seed():
    cfg = DDPGConfig.tiny(method="p-ddpg-ai")
    h1, h2 = train(cfg), train(cfg)
    assert _strip(h1) == _strip(h2)
    h3 = train(DDPGConfig.tiny(method="p-ddpg-ai", seed=1))
    assert _strip(h3) != _strip(h1)
    assert all(math.isfinite(r["critic_loss"]) and r["eval_return"] > 0 for r in h1)


def test_resume_equals_uninterrupted(tmp_path):
    cfg = DDPGConfig.tiny(method="ddpg-ai", epochs=3)
    full = train(cfg, run_dir=str(tmp_path / "a"))
    train(DDPGConfig.tiny(method="ddpg-ai", epochs=1), run_dir=str(tmp_path / "b"))
    c = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=True)
    assert c["epoch"] == 1 and not any(isinstance(v, np.ndarray) for v in c.values())
    resumed = train(cfg, run_dir=str(tmp_path / "b"))
    assert _strip(resumed) == _strip(full)
    assert (tmp_path / "b" / "config.json").exists()
    assert (tmp_path / "b" / "progress.csv").read_text().count("\n") == 4  # header + 3 epochs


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
    ({"critic_l2": -1.0}, "critic_l2 and param_noise_std must be >= 0"),
    ({"param_noise_adapt": 0.9}, "param_noise_adapt must be >= 1"),
    ({"seed": 1000}, r"seed must be in \[0, 999\]"),
    ({"warmup_steps": -1}, "warmup_steps must be >= 0"),
    ({"action_noise_std": -0.1}, "action_noise_std must be >= 0"),
    ({"hidden2": -1}, r"hidden2 must be >= 0 \(0: same as hidden\)"),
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
    from prcg_minimal.ddpg_ai import load_curves, sweep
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


def test_hidden2_sets_the_second_layer_and_zero_keeps_it_equal_to_the_first():
    g = torch.Generator().manual_seed(0)
    a = Agent(DDPGConfig.tiny(method="p-ddpg-ai", hidden=12, hidden2=7), 4, 1, g)
    # actor: W1 (m, 8, 12), W2 (m, 12, 7), W3 (m, 7, 1); critic layer 2 takes [h1, a]: (m, 13, 7)
    assert [tuple(a.actor[i].shape) for i in (0, 4, 8)] == [(4, 8, 12), (4, 12, 7), (4, 7, 1)]
    assert [tuple(a.critic[i].shape) for i in (0, 4, 8)] == [(4, 8, 12), (4, 13, 7), (4, 7, 1)]
    same = Agent(DDPGConfig.tiny(hidden=12), 4, 1, g)
    assert tuple(same.actor[4].shape) == (1, 12, 12)


def test_a_run_saved_before_a_field_existed_still_resumes(tmp_path):
    import json
    train(DDPGConfig.tiny(epochs=1), run_dir=str(tmp_path))
    saved = json.loads((tmp_path / "config.json").read_text())
    del saved["hidden2"]  # as written before hidden2 was added; its default must stand in for it
    (tmp_path / "config.json").write_text(json.dumps(saved))
    assert len(train(DDPGConfig.tiny(epochs=2), run_dir=str(tmp_path))) == 2
    with pytest.raises(ValueError, match="another config"):  # a non-default value is still a change
        train(DDPGConfig.tiny(epochs=3, hidden2=8), run_dir=str(tmp_path))


def test_resume_with_another_config_is_refused(tmp_path):
    train(DDPGConfig.tiny(epochs=1), run_dir=str(tmp_path))
    with pytest.raises(ValueError, match="holds a run with another config; only epochs may change"):
        train(DDPGConfig.tiny(epochs=2, tau=0.5), run_dir=str(tmp_path))


def test_no_swap_control_is_labelled_and_never_swaps(tmp_path, monkeypatch):
    import functools

    import prcg_minimal.ddpg_ai as mod
    swaps = []
    monkeypatch.setattr(mod.Agent, "swap_critics", lambda self, perm: swaps.append(perm))
    res = str(tmp_path / "c.csv")
    mod.sweep(str(tmp_path / "r"), res, ["InvertedPendulum-v5"], ["p-ddpg-ai"], [0], epochs=1,
              make=functools.partial(DDPGConfig.tiny, swap_every=mod.NO_SWAP))
    assert swaps == [] and set(mod.load_curves(res)) == {("InvertedPendulum-v5", "p-ddpg-ai-noswap")}
    train(DDPGConfig.tiny(method="p-ddpg-ai", epochs=1))  # swap_every=1 in tiny: 2 cycles, 2 swaps
    assert len(swaps) == 2


# ---- one update against a plain single-model reference (loss signs, gradient paths, L2 scope) ----
def _ref_mlp(p, x, a=None):
    """Plain re-statement of the Baselines 2018 nets: dense -> layer norm -> ReLU, twice; the critic's
    action joins after the first hidden layer."""
    def hidden(x, W, b, gain, bias):
        h = x @ W[0] + b[0]
        h = (h - h.mean(-1, keepdim=True)) / torch.sqrt(h.var(-1, unbiased=False, keepdim=True) + 1e-5)
        return torch.relu(h * gain[0] + bias[0])
    h = hidden(x, *p[0:4])
    h = hidden(h if a is None else torch.cat([h, a], -1), *p[4:8])
    out = h @ p[8][0] + p[9][0]
    return torch.tanh(out) if a is None else out


def test_train_step_gradients_match_a_plain_ddpg_update():
    cfg = DDPGConfig.tiny(method="ddpg", gamma=0.9, critic_l2=0.0)
    agent = Agent(cfg, obs_dim=4, act_dim=1, g=torch.Generator().manual_seed(0))
    with torch.no_grad():  # targets differ from the live nets, so a target/live mix-up shows
        for p in agent.actor_t + agent.critic_t:
            p.add_(0.05 * torch.randn(p.shape, generator=torch.Generator().manual_seed(p.numel())))
    b = _batch(1, 16, zd=0)
    agent.update_normalizer(b["obs"].numpy() * 3 + 1)  # a non-trivial normalizer
    crit = [p.detach().clone().requires_grad_() for p in agent.critic]
    act = [p.detach().clone().requires_grad_() for p in agent.actor]
    x, x2 = (((b[k][0] - agent.mean[0]) / agent.std[0]).clamp(-5, 5) for k in ("obs", "obs2"))
    with torch.no_grad():
        y = b["rew"][0] + 0.9 * (1 - b["term"][0]) * _ref_mlp(agent.critic_t, x2, _ref_mlp(agent.actor_t, x2))
    ref_c = torch.autograd.grad(((_ref_mlp(crit, x, b["act"][0]) - y) ** 2).mean(), crit)
    ref_a = torch.autograd.grad(-_ref_mlp(crit, x, _ref_mlp(act, x)).mean(), act)
    agent.critic_opt.step = agent.actor_opt.step = lambda *a, **k: None  # keep the grads, skip the step
    agent.train_step(b)
    for p, r in zip(agent.critic, ref_c):  # the actor's loss leaves no gradient on the critic
        torch.testing.assert_close(p.grad, r, rtol=1e-4, atol=1e-6)
    for p, r in zip(agent.actor, ref_a):
        torch.testing.assert_close(p.grad, r, rtol=1e-4, atol=1e-6)


def test_critic_l2_reaches_hidden_weights_only():
    agent = Agent(DDPGConfig.tiny(critic_l2=0.5), 4, 1, torch.Generator().manual_seed(0))
    decay = {id(p): grp["weight_decay"] for grp in agent.critic_opt.param_groups for p in grp["params"]}
    assert [decay[id(p)] for p in agent.critic] == [0.5, 0, 0, 0, 0.5, 0, 0, 0, 0, 0]


def test_warmup_takes_uniform_actions_and_delays_updates(monkeypatch):
    import prcg_minimal.ddpg_ai as mod
    acts, updates = [], []
    orig_add, orig_step = mod.Replay.add, mod.Agent.train_step
    monkeypatch.setattr(mod.Replay, "add", lambda self, **tr: (acts.append(tr["act"].copy()), orig_add(self, **tr)))
    monkeypatch.setattr(mod.Agent, "train_step", lambda self, b: (updates.append(len(acts)), orig_step(self, b))[1])
    train(DDPGConfig.tiny(epochs=1, warmup_steps=30, param_noise_std=0.0))  # 2 cycles x 20 steps, 5 updates
    a = np.concatenate(acts)[:, 0]
    assert np.abs(a[:30]).max() > 0.5 and np.abs(a[30:]).max() < 0.1  # the initial actor acts near 0
    assert updates == [40] * 5  # cycle 1 ends at step 20 < 30: no update; cycle 2 trains


def test_sb3_preset_matches_sb3_ddpg_defaults():
    import inspect
    sb3 = pytest.importorskip("stable_baselines3")
    d = {k: v.default for k, v in inspect.signature(sb3.DDPG.__init__).parameters.items()}
    c = DDPGConfig.sb3()
    assert (c.actor_lr, c.critic_lr) == (d["learning_rate"],) * 2
    assert (c.batch_size, c.tau, c.gamma, c.warmup_steps) == (d["batch_size"], d["tau"], d["gamma"],
                                                               d["learning_starts"])
    assert c.train_steps / c.rollout_steps == d["gradient_steps"] / d["train_freq"]
    assert d["action_noise"] is None and c.param_noise_std == 0 and c.critic_l2 == 0 and not c.normalize_obs
    assert c.cycles * c.rollout_steps == DDPGConfig().cycles * DDPGConfig().rollout_steps  # 2000-step epochs
    assert DDPGConfig().warmup_steps == 0  # the Baselines (paper) defaults keep no warmup


def test_normalizer_off_keeps_unit_scale_and_on_tracks_the_data():
    obs = np.random.default_rng(0).normal(3.0, 2.0, (1, 500, 4))
    off = Agent(DDPGConfig.tiny(normalize_obs=False), 4, 1, torch.Generator().manual_seed(0))
    on = Agent(DDPGConfig.tiny(), 4, 1, torch.Generator().manual_seed(0))
    off.update_normalizer(obs)
    on.update_normalizer(obs)
    assert torch.equal(off.mean, torch.zeros(1, 1, 4)) and torch.equal(off.std, torch.ones(1, 1, 4))
    torch.testing.assert_close(on.mean[0, 0], torch.as_tensor(obs[0].mean(0), dtype=torch.float32), atol=1e-3,
                               rtol=0)
    torch.testing.assert_close(on.std[0, 0], torch.as_tensor(obs[0].std(0), dtype=torch.float32), atol=1e-2, rtol=0)


def test_action_noise_perturbs_and_clips_the_stored_actions(monkeypatch):
    import prcg_minimal.ddpg_ai as mod
    acts = []
    orig_add = mod.Replay.add
    monkeypatch.setattr(mod.Replay, "add", lambda self, **tr: (acts.append(tr["act"].copy()), orig_add(self, **tr)))
    train(DDPGConfig.tiny(epochs=1, cycles=1, param_noise_std=0.0, action_noise_std=2.0))
    a = np.concatenate(acts)[:, 0]
    assert np.abs(a).max() <= 1.0 and np.mean(np.abs(a) == 1.0) > 0.3  # std 2 noise: many clipped
