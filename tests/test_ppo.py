"""PPO: oracle tests (GAE by hand), parity tests (loss and numpy actor vs plain versions), learning,
determinism, checkpoints, bad configs, and the standalone copy."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch
from toy_envs import CounterEnv, TrackEnv

from prcg_minimal import plain_ppo, ppo


class FirstFeature(torch.nn.Module):
    """A stand-in critic: V(s) = s[0], so hand-computed values are easy to set."""

    def forward(self, obs):
        return obs[:, 0].clone()


def two_episode_batch():
    # Episode A: 3 steps, terminated. Episode B: 2 steps, truncated with V(s_T) = 2.0.
    obs = torch.tensor([[0.5], [1.0], [1.5], [0.2], [0.4]])
    next_obs = torch.tensor([[1.0], [1.5], [9.9], [0.4], [2.0]])  # 9.9 must never be read (terminal)
    return ppo.Batch(obs=obs, actions=torch.zeros(5, 1), logp=torch.zeros(5),
                     rewards=torch.tensor([1.0, 0.0, 2.0, 0.0, 1.0]),
                     terminated=torch.tensor([False, False, True, False, False]),
                     ends=torch.tensor([False, False, True, False, True]), next_obs=next_obs,
                     ep_t0=[0, 3], ep_len=[3, 2], ep_complete=[True, True])


def test_gae_terminated_and_truncated_by_hand():
    b = two_episode_batch()
    ppo.evaluate_values(FirstFeature(), b)
    assert b.next_values.tolist() == pytest.approx([1.0, 1.5, 0.0, 0.4, 2.0])
    adv, ret = ppo.gae(b.rewards, b.values, b.next_values, b.terminated, b.ends, gamma=0.9, lam=0.5)
    # Episode A (terminated: no bootstrap):
    #   delta = [1 + .9*1 - .5, 0 + .9*1.5 - 1, 2 - 1.5] = [1.4, 0.35, 0.5]
    #   A2 = .5, A1 = .35 + .45*.5 = .575, A0 = 1.4 + .45*.575 = 1.65875
    # Episode B (truncated: bootstrap V(s_T) = 2):
    #   delta = [0 + .9*.4 - .2, 1 + .9*2 - .4] = [0.16, 2.4];  A1 = 2.4, A0 = .16 + .45*2.4 = 1.24
    assert adv.tolist() == pytest.approx([1.65875, 0.575, 0.5, 1.24, 2.4])
    assert ret.tolist() == pytest.approx([2.15875, 1.575, 2.0, 1.44, 2.8])
    r0 = ppo.episode_returns_at_t0(b, gamma=0.9, lam=0.5)
    assert r0.tolist() == pytest.approx([2.15875, 1.44])
    mc = ppo.episode_returns_at_t0(b, gamma=0.9, lam=0.5, monte_carlo=True)
    assert mc.tolist() == pytest.approx([1 + 0.81 * 2, 0.9])


def test_gae_lambda_one_is_discounted_return_plus_bootstrap():
    b = two_episode_batch()
    ppo.evaluate_values(FirstFeature(), b)
    _, ret = ppo.gae(b.rewards, b.values, b.next_values, b.terminated, b.ends, gamma=0.9, lam=1.0)
    assert ret[0].item() == pytest.approx(1 + 0.81 * 2)          # terminated: pure Monte Carlo
    assert ret[3].item() == pytest.approx(0 + 0.9 * 1 + 0.81 * 2)  # truncated: + gamma^2 V(s_T)


def test_clipped_surrogate_matches_plain_loop():
    g = torch.Generator().manual_seed(0)
    new, old, adv = (torch.randn(50, generator=g) * 0.3 for _ in range(3))
    loop = 0.0
    for i in range(50):
        r = math.exp(new[i] - old[i])
        loop += min(r * adv[i].item(), min(max(r, 0.8), 1.2) * adv[i].item())
    assert ppo.clipped_surrogate(new, old, adv, 0.2).item() == pytest.approx(-loop / 50, rel=1e-5)


def test_numpy_actor_matches_torch_actor():
    cfg = ppo.PPOConfig.tiny()
    agent = ppo.make_agent(3, 2, cfg, torch.Generator().manual_seed(1))
    agent.actor.norm.update(torch.randn(100, 3) * 4 + 2)
    obs = np.random.default_rng(0).normal(size=(20, 3)).astype(np.float32) * 5
    f = ppo.numpy_policy(agent.actor)
    ref = agent.actor.mean(torch.as_tensor(obs)).detach().numpy()
    np.testing.assert_allclose(np.stack([f(o) for o in obs]), ref, atol=1e-5)
    # a copy: a later change of the weights leaves it as it was
    with torch.no_grad():
        agent.actor.mu[0].weight.add_(1.0)
    np.testing.assert_allclose(np.stack([f(o) for o in obs]), ref, atol=1e-5)


def test_gaussian_log_prob_matches_torch_normal():
    mu, log_std, a = torch.randn(7, 3), torch.randn(3) * 0.5, torch.randn(7, 3)
    ref = torch.distributions.Normal(mu, log_std.exp()).log_prob(a).sum(-1)
    torch.testing.assert_close(ppo.gaussian_log_prob(a, mu, log_std), ref)


def test_collect_cuts_and_bootstraps_and_continues():
    cfg = ppo.PPOConfig.tiny()
    agent = ppo.make_agent(1, 1, cfg, torch.Generator().manual_seed(0))
    env, rng = CounterEnv(limit=5), np.random.default_rng(0)
    b, cursor = plain_ppo.collect(agent, env, 7, rng, seed=0)
    assert b.obs[:, 0].tolist() == [0, 1, 2, 3, 4, 0, 1]
    assert b.ends.tolist() == [False] * 4 + [True, False, True]  # truncation at 5, cut at 7
    assert not b.terminated.any()
    assert b.ep_complete == [True, False] and b.ep_return == [5.0, 2.0]
    b2, _ = plain_ppo.collect(agent, env, 3, rng, cursor=cursor)
    assert b2.obs[:, 0].tolist() == [2, 3, 4]  # the cut episode continues
    assert b2.ep_return == [5.0]  # the whole episode's return, carried across the cut


def test_ppo_learns_a_trivial_continuous_task():
    cfg = ppo.PPOConfig.tiny(lr=3e-3, lr_schedule="constant", init_log_std=-0.5)
    hist, agent = plain_ppo.train(cfg, lambda: TrackEnv(), seed=0, total_steps=256 * 30, eval_every=256 * 30,
                            eval_episodes=50, verbose=False)
    assert hist[0]["train_return"] < -0.5
    assert hist[-1]["eval_return"] > -0.05, hist[-1]
    assert hist[-1]["train_return"] > hist[0]["train_return"] + 0.4


def _strip_times(hist):
    return [{k: v for k, v in r.items() if not k.endswith("_s") and not k.startswith("steps_per")} for r in hist]


def test_two_runs_with_the_same_seed_are_identical(tmp_path):
    cfg = ppo.PPOConfig.tiny()
    runs = [plain_ppo.train(cfg, lambda: TrackEnv(horizon=3), seed=3, total_steps=600, eval_every=300,
                      verbose=False) for _ in range(2)]
    assert _strip_times(runs[0][0]) == _strip_times(runs[1][0])
    for a, b in zip(runs[0][1].state_dict()["actor"].values(), runs[1][1].state_dict()["actor"].values()):
        assert torch.equal(a, b)
    other, _ = plain_ppo.train(cfg, lambda: TrackEnv(horizon=3), seed=4, total_steps=600, verbose=False)
    assert _strip_times(other) != _strip_times(runs[0][0])


def test_run_folder_and_weights_only_checkpoint(tmp_path):
    plain_ppo.train(ppo.PPOConfig.tiny(), lambda: TrackEnv(), seed=0, total_steps=512, out_dir=tmp_path,
              verbose=False)
    assert (tmp_path / "config.json").exists()
    lines = (tmp_path / "progress.csv").read_text().splitlines()
    assert len(lines) == 3 and "approx_kl" in lines[0] and "explained_var" in lines[0]
    ck = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    agent = ppo.make_agent(1, 1, ppo.PPOConfig.tiny(), torch.Generator().manual_seed(9))
    agent.load_state_dict(ck["agent"])
    assert torch.equal(agent.actor.log_std, ck["agent"]["actor"]["log_std"])


def test_update_logs_the_usual_statistics():
    cfg = ppo.PPOConfig.tiny()
    agent = ppo.make_agent(1, 1, cfg, torch.Generator().manual_seed(0))
    b, _ = plain_ppo.collect(agent, TrackEnv(horizon=4), 256, np.random.default_rng(0), seed=0)
    (stats,) = ppo.ppo_update([agent], [b], cfg, [torch.Generator().manual_seed(0)])
    assert set(stats) == {"policy_loss", "value_loss", "entropy", "approx_kl", "clip_frac", "explained_var"}
    assert stats["approx_kl"] >= 0 and 0 <= stats["clip_frac"] <= 1
    # log_std starts at 0 and moves a little during the update: the mean entropy stays near the start value
    assert stats["entropy"] == pytest.approx(0.5 * math.log(2 * math.pi * math.e), abs=0.05)


def _definition_update(agent, batch, cfg, gen, lr_frac=1.0):
    """PPO's update as section 4 of the module docstring states it, one model, nn.Module forward and autograd, the
    agent's own two Adams, no stacking and no fold: what ppo_update is held to."""
    ppo.evaluate_values(agent.critic, batch, cfg.bootstrap_truncation)
    adv, ret = ppo.gae(batch.rewards, batch.values, batch.next_values, batch.terminated, batch.ends, cfg.gamma, cfg.lam)
    adv = (adv - adv.mean()) / (adv.std(unbiased=False) + 1e-8)
    for opt in (agent.actor_opt, agent.critic_opt):
        for g in opt.param_groups:
            g["lr"] = cfg.lr * lr_frac
    for _ in range(cfg.epochs):
        perm = torch.randperm(batch.obs.shape[0], generator=gen)
        for i in range(0, len(perm), cfg.minibatch):
            idx = perm[i:i + cfg.minibatch]
            logp = agent.actor.log_prob(batch.obs[idx], batch.actions[idx])
            ratio = torch.exp(logp - batch.logp[idx])
            pl = -torch.min(ratio * adv[idx], ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * adv[idx]).mean()
            vl = ((agent.critic(batch.obs[idx]) - ret[idx]) ** 2).mean()
            agent.actor_opt.zero_grad(), agent.critic_opt.zero_grad()
            (pl - cfg.ent_coef * agent.actor.entropy() + vl).backward()
            for net, opt in ((agent.actor, agent.actor_opt), (agent.critic, agent.critic_opt)):
                if cfg.max_grad_norm > 0:
                    torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.max_grad_norm)
                opt.step()
    agent.actor.norm.update(batch.obs), agent.critic.norm.update(batch.obs)


def _models(m, cfg, seed=0):
    agents = [ppo.make_agent(1, 1, cfg, torch.Generator().manual_seed(seed + n)) for n in range(m)]
    batches = [plain_ppo.collect(a, TrackEnv(horizon=4 + n), cfg.batch_steps, np.random.default_rng(n), seed=n)[0]
               for n, a in enumerate(agents)]
    return agents, batches


def _tensors(agent):
    return [t.detach().clone() for t in (*agent.actor.parameters(), *agent.critic.parameters(),
                                         *agent.actor.buffers(), *agent.critic.buffers())]


@pytest.mark.parametrize("kw", [dict(), dict(max_grad_norm=0.5, ent_coef=0.01), dict(activations=("tanh", "tanh")),
                                dict(hidden=(16,), activations=("relu",))])
def test_the_batched_update_is_ppos_update_of_each_model(kw):
    """Three models in one ppo_update, twice in a row (the second from the Adam moments the first wrote back),
    against the definition run model by model; the identity layer's fold and one Adam over the stacks change only
    the float rounding."""
    cfg = ppo.PPOConfig.tiny(**kw)
    agents, batches = _models(3, cfg)
    ref = copy.deepcopy(agents)
    gens, ref_gens = [torch.Generator().manual_seed(10 + n) for n in range(3)], [torch.Generator().manual_seed(10 + n)
                                                                                   for n in range(3)]
    for frac in (1.0, 0.6):
        bs = [copy.deepcopy(b) for b in batches]
        ppo.ppo_update(agents, bs, cfg, gens, frac)
        for a, b, g in zip(ref, [copy.deepcopy(b) for b in batches], ref_gens):
            _definition_update(a, b, cfg, g, frac)
        for a, r in zip(agents, ref):
            for x, y in zip(_tensors(a), _tensors(r)):
                assert torch.allclose(x.double(), y.double(), atol=1e-5), float((x.double() - y.double()).abs().max())
            st, rst = a.critic_opt.state_dict()["state"], r.critic_opt.state_dict()["state"]
            assert st[0]["step"] == rst[0]["step"] and torch.allclose(st[0]["exp_avg_sq"], rst[0]["exp_avg_sq"],
                                                                      rtol=1e-3, atol=1e-9)


def test_a_stack_of_models_computes_what_each_computes_alone():
    """The batched update is the one-lane update m times: each model of a stack of 3 ends where it ends alone."""
    cfg = ppo.PPOConfig.tiny()
    agents, batches = _models(3, cfg)
    alone = copy.deepcopy(agents)
    gens = [torch.Generator().manual_seed(n) for n in range(3)]
    ppo.ppo_update(agents, [copy.deepcopy(b) for b in batches], cfg, gens)
    for n, (a, b) in enumerate(zip(alone, batches)):
        ppo.ppo_update([a], [copy.deepcopy(b)], cfg, [torch.Generator().manual_seed(n)])
        for x, y in zip(_tensors(agents[n]), _tensors(a)):
            assert torch.allclose(x, y, atol=1e-6)


def test_one_adam_over_stacked_tensors_is_one_adam_per_model():
    g = torch.Generator().manual_seed(0)
    xs = [torch.randn(5, 3, generator=g, requires_grad=True) for _ in range(4)]
    stack = torch.stack([x.detach() for x in xs]).requires_grad_()
    opts, big = [torch.optim.Adam([x], lr=0.1) for x in xs], torch.optim.Adam([stack], lr=0.1, fused=True)
    for _ in range(5):
        grads = [torch.randn(5, 3, generator=g) for _ in xs]
        for x, gr, o in zip(xs, grads, opts):
            x.grad = gr
            o.step()
        stack.grad = torch.stack(grads)
        big.step()
    assert torch.allclose(stack, torch.stack(xs), atol=1e-6)


def test_the_batched_update_refuses_unequal_batches_or_adam_steps():
    cfg = ppo.PPOConfig.tiny()
    agents, batches = _models(2, cfg)
    short = copy.deepcopy(batches[1])
    short.obs = short.obs[:-1]
    with pytest.raises(ValueError, match=r"ppo_update needs equal batch lengths; got \[256, 255\]"):
        ppo.ppo_update(agents, [batches[0], short], cfg, [torch.Generator(), torch.Generator()])
    ppo.ppo_update(agents[:1], [copy.deepcopy(batches[0])], cfg, [torch.Generator()])
    with pytest.raises(ValueError, match=r"ppo_update needs models with equal Adam step counts; got \[0.0, 16.0\]"):
        ppo.ppo_update(agents, batches, cfg, [torch.Generator(), torch.Generator()])


@pytest.mark.parametrize("kw, match", [
    (dict(minibatch=512, batch_steps=256), r"PPOConfig.minibatch must be in \[1, batch_steps=256\]"),
    (dict(lr=0.0), r"PPOConfig.lr must be > 0"),
    (dict(lr=-1e-3), r"PPOConfig.lr must be > 0"),
    (dict(gamma=0.0), r"PPOConfig.gamma must be in \(0, 1\]"),
    (dict(gamma=1.5), r"PPOConfig.gamma must be in \(0, 1\]"),
    (dict(lam=1.1), r"PPOConfig.lam must be in \[0, 1\]"),
    (dict(clip=0.0), r"PPOConfig.clip must be in \(0, 1\)"),
    (dict(epochs=0), r"PPOConfig.epochs must be >= 1"),
    (dict(hidden=()), r"PPOConfig.hidden must be a non-empty tuple"),
    (dict(activations=("tanh", "sigmoid")), r"PPOConfig.activations must be one of"),
    (dict(lr_schedule="cosine"), r"PPOConfig.lr_schedule must be 'linear' or 'constant'"),
    (dict(ent_coef=-0.1), r"PPOConfig.ent_coef must be >= 0"),
])
def test_bad_config_raises(kw, match):
    with pytest.raises(ValueError, match=match):
        ppo.PPOConfig(**kw)


def test_plain_ppo_runs_with_ppo_alone_in_an_empty_folder(standalone):
    out = standalone(["prcg_minimal/plain_ppo.py", "prcg_minimal/ppo.py"], (
        "import gymnasium as gym, torch, plain_ppo, ppo\n"
        "torch.set_num_threads(1)\n"
        "h, _ = plain_ppo.train(ppo.PPOConfig.tiny(), lambda: gym.make('Pendulum-v1'), seed=0, total_steps=512,\n"
        "                 eval_every=512, eval_episodes=1, verbose=False)\n"
        "print('ok', len(h), round(h[-1]['eval_return'], 1))\n"))
    assert out.startswith("ok 2 ")


def test_time_limit_as_horizon_does_not_bootstrap_but_the_batch_cut_does():
    b = two_episode_batch()  # episode B ends by the time limit (truncated) at row 4
    ppo.evaluate_values(FirstFeature(), b, bootstrap_truncation=False)
    assert b.next_values.tolist() == pytest.approx([1.0, 1.5, 0.0, 0.4, 0.0])
    b = two_episode_batch()
    b.cut = torch.tensor([False, False, False, False, True])  # now the batch end cut episode B instead
    ppo.evaluate_values(FirstFeature(), b, bootstrap_truncation=False)
    assert b.next_values.tolist() == pytest.approx([1.0, 1.5, 0.0, 0.4, 2.0])
