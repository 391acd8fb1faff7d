"""Ensemble and ARCG: the combined policy, the A3C-style sync against a hand computation, resume."""
from __future__ import annotations

import gymnasium as gym
import torch

from envs.point_env import PointEnv
from prcg_minimal import baselines, ppo, rcg, swap
from prcg_minimal.experiments import checkpoints

PPO_T, RCG_T = ppo.PPOConfig.tiny(batch_steps=128), rcg.RCGConfig.tiny()


def point_env():
    return gym.wrappers.TimeLimit(PointEnv(), max_episode_steps=10)


def test_async_sync_sends_updates_and_takes_the_global_model_back():
    learners, _ = swap.make_learners(swap.PRCGConfig(m=2, strategy="none", iterations=1), point_env, 0, RCG_T, PPO_T)
    ex = baselines.AsyncExchange(K=1)  # sync at every iteration
    ex.start(learners)
    p0 = [t.clone() for t in baselines._tensors(learners[0].agent)]
    assert all(torch.equal(a, b) for a, b in zip(p0, baselines._tensors(learners[1].agent)))  # common start
    for k, ln in enumerate(learners):  # fake local updates: worker k adds (k + 1) * 0.01 everywhere
        with torch.no_grad():
            for t in baselines._tensors(ln.agent):
                t.add_(0.01 * (k + 1))
    assert ex(1, learners) == "sync 0 1"
    # Worker 0 syncs first: it sends +0.01 and takes theta_0 + 0.01 back. Worker 1 then sends +0.02 and
    # takes theta_0 + 0.03: it sees worker 0's update now, worker 0 sees worker 1's at the next sync.
    for k, total in ((0, 0.01), (1, 0.03)):
        for t, t0 in zip(baselines._tensors(learners[k].agent), p0):
            torch.testing.assert_close(t, t0 + total)
    assert all(torch.equal(a, b) for a, b in zip(baselines._tensors(learners[1].agent), ex.global_params))
    ex(2, learners)  # no local change since: worker 0 now catches up with the global model
    assert all(torch.equal(a, b) for a, b in zip(baselines._tensors(learners[0].agent), ex.global_params))


def test_arcg_logs_syncs_every_K_and_resumes_bit_identically(tmp_path):
    def run(out, **kw):
        cfg = swap.PRCGConfig(m=2, K=2, strategy="none", iterations=4)
        hooks = checkpoints.RunFolder(out, cfg, checkpoints.run_meta(cfg, RCG_T, PPO_T, 0), checkpoint_every=2,
                                      verbose=False, **kw)
        return baselines.train_arcg(4, point_env, 0, m=2, K=2, rcg_cfg=RCG_T, ppo_cfg=PPO_T, hooks=hooks)
    hist, learners, ex = run(tmp_path / "full")
    assert [h["swaps"] for h in hist] == ["", "sync 0 1", "", "sync 0 1"]
    run(tmp_path / "split", stop_after=2)
    hist2, learners2, ex2 = run(tmp_path / "split", resume=True)
    assert [h["pool_0"] for h in hist] == [h["pool_0"] for h in hist2]
    assert all(torch.equal(a, b) for a, b in zip(ex.global_params, ex2.global_params))
    g = ex.global_agent(learners[0].agent)
    assert all(torch.equal(a, b) for a, b in zip(baselines._tensors(g), ex.global_params))


def test_ensemble_trains_two_independent_models():
    hist, learners = baselines.train_ensemble(2, point_env, 0, RCG_T, PPO_T)
    assert len(learners) == 2 and all(h["swaps"] == "" for h in hist)
    assert learners[0].pool is not learners[1].pool
