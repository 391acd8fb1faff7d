"""PRCG over worker processes (workers.py): the same computation as one process, swaps across processes,
determinism, bit-identical resume, and the configurations it refuses."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from envs.point_env import PointEnv
from prcg_minimal import baselines, ppo, rcg, swap, workers
from prcg_minimal.experiments import checkpoints

PPO_T, RCG_T = ppo.PPOConfig.tiny(batch_steps=128), rcg.RCGConfig.tiny()


def point_env():
    return gym.wrappers.TimeLimit(PointEnv(), max_episode_steps=10)


def run(n_workers, out=None, **kw):
    fields = {k: kw.pop(k) for k in list(kw) if k not in ("resume", "stop_after")}
    cfg = swap.PRCGConfig(**{"m": 4, "K": 1, "strategy": "critics", "iterations": 2, **fields})
    meta = checkpoints.run_meta(cfg, RCG_T, PPO_T, 3, workers=n_workers)
    hooks = None if out is None else checkpoints.RunFolder(out, cfg, meta, checkpoint_every=1, verbose=False, **kw)
    return swap.train(cfg, point_env, 3, RCG_T, PPO_T, hooks=hooks, make_team=workers.team(n_workers))


def _nets(learners, part):
    return [p.detach() for ln in learners for p in getattr(ln.agent, part).parameters()]


def _counters(hist):
    keys = [k for k in hist[0] if k.split("_")[0] in ("pool", "good", "added", "swaps", "iteration", "steps")
            and k != "steps_per_s"]
    return [[row[k] for k in keys] for row in hist]


@pytest.mark.parametrize("strategy", ["critics", "pools"])
def test_two_workers_compute_what_one_process_does(strategy):
    h1, l1 = run(1, strategy=strategy, iterations=1)
    h2, l2 = run(2, strategy=strategy, iterations=1)
    # K = 1: iteration 1 ends with a swap; with owners [0, 0, 1, 1] this seed pairs across the two workers
    pairs = [tuple(map(int, p.split("-"))) for p in h2[0]["swaps"].split()]
    assert h1[0]["swaps"] == h2[0]["swaps"] and any(i < 2 <= j for i, j in pairs)
    assert _counters(h1) == _counters(h2)
    for part in ("actor", "critic"):
        for a, b in zip(_nets(l1, part), _nets(l2, part)):
            torch.testing.assert_close(a, b, rtol=0, atol=1e-6)  # float rounding of the batched update only
    for a, b in zip(l1, l2):
        assert np.array_equal(a.pool.starts, b.pool.starts) and np.array_equal(a.starts, b.starts)
        opt_a, opt_b = a.agent.critic_opt.state_dict()["state"], b.agent.critic_opt.state_dict()["state"]
        for k in opt_a:
            torch.testing.assert_close(opt_a[k]["exp_avg_sq"], opt_b[k]["exp_avg_sq"], rtol=0, atol=1e-9)


def test_a_swap_across_workers_moves_the_critic_and_nothing_else():
    # without the swap the critics stay where they are: the swapped run's critic n is the unswapped run's
    # critic of n's partner, and its actors are the unswapped actors
    _, moved = run(2, iterations=1, K=1)
    _, kept = run(2, iterations=1, K=50)
    h, _ = run(2, iterations=1, K=1)
    partner = {}
    for p in h[0]["swaps"].split():
        i, j = map(int, p.split("-"))
        partner[i], partner[j] = j, i
    for n in range(4):
        for a, b in zip(moved[n].agent.critic.parameters(), kept[partner[n]].agent.critic.parameters()):
            assert torch.equal(a, b)
        for a, b in zip(moved[n].agent.actor.parameters(), kept[n].agent.actor.parameters()):
            assert torch.equal(a, b)
        assert torch.equal(moved[n].agent.critic.norm.mean, kept[partner[n]].agent.critic.norm.mean)


def test_two_worker_runs_are_deterministic_and_resume_bit_identically(tmp_path):
    h_a, a = run(2, tmp_path / "a", iterations=3)
    h_b, b = run(2, tmp_path / "b", iterations=3)
    assert _counters(h_a) == _counters(h_b)
    assert all(torch.equal(x, y) for x, y in zip(_nets(a, "actor") + _nets(a, "critic"),
                                                 _nets(b, "actor") + _nets(b, "critic")))
    run(2, tmp_path / "split", iterations=3, stop_after=1)
    h_c, c = run(2, tmp_path / "split", iterations=3, resume=True)
    assert _counters(h_a) == _counters(h_c)
    assert all(torch.equal(x, y) for x, y in zip(_nets(a, "actor") + _nets(a, "critic"),
                                                 _nets(c, "actor") + _nets(c, "critic")))
    with pytest.raises(ValueError, match="another config, seed or path"):  # the worker count is part of the path
        run(1, tmp_path / "split", iterations=3, resume=True)


@pytest.mark.parametrize("kw, n_workers, match", [
    ({"m": 4}, 3, r"workers must be a divisor of m = 4; got 3"),
    ({"m": 2}, 4, r"workers must be a divisor of m = 2; got 4"),
    ({"m": 4, "strategy": "common-critics"}, 2,
     r"workers must be 1 for the common-pool strategy 'common-critics'; got 2"),
])
def test_bad_worker_configs_raise(kw, n_workers, match):
    with pytest.raises(ValueError, match=match):
        swap.train(swap.PRCGConfig(**{"K": 1, "iterations": 1, **kw}), point_env, 0, RCG_T, PPO_T,
                   make_team=workers.team(n_workers))
    with pytest.raises(ValueError, match=r"workers must be >= 1; got 0"):
        workers.team(0)


def test_arcg_refuses_workers():
    with pytest.raises(ValueError, match="workers must be 1 with an exchange hook"):
        swap.train(swap.PRCGConfig(m=2, K=1, strategy="none", iterations=1), point_env, 0, RCG_T, PPO_T,
                   exchange=baselines.AsyncExchange(1), make_team=workers.team(2))


def test_workers_run_alone_beside_swap_rcg_lanes_ppo(standalone):
    out = standalone(["prcg_minimal/workers.py", "prcg_minimal/swap.py", "prcg_minimal/rcg.py", "prcg_minimal/lanes.py",
                      "prcg_minimal/ppo.py", "envs/point_env.py"], (
        "import torch, gymnasium as gym, ppo, rcg, swap, workers\n"
        "from point_env import PointEnv\n"
        "torch.set_num_threads(1)\n"
        "h, _ = swap.train(swap.PRCGConfig.tiny(m=4), lambda: gym.wrappers.TimeLimit(PointEnv(), 10),\n"
        "                  seed=0, rcg_cfg=rcg.RCGConfig.tiny(), ppo_cfg=ppo.PPOConfig.tiny(batch_steps=128),\n"
        "                  make_team=workers.team(2))\n"
        "print('ok', len(h), h[1]['swaps'])\n"))
    assert out.strip().split("\n")[-1].startswith("ok 4 ") and "-" in out.strip().split("\n")[-1]
