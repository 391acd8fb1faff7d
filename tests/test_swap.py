"""PRCG: the pairing, what a swap moves, the strategies, determinism, bit-identical resume, bad configs,
and the standalone copy of swap.py + rcg.py + ppo.py."""
from __future__ import annotations

import csv
import dataclasses
import itertools
import re

import gymnasium as gym
import numpy as np
import pytest
import torch

from envs.point_env import PointEnv
from prcg_minimal import ppo, rcg, swap
from prcg_minimal.experiments import checkpoints

PPO_T, RCG_T = ppo.PPOConfig.tiny(batch_steps=128), rcg.RCGConfig.tiny()


def point_env():
    return gym.wrappers.TimeLimit(PointEnv(), max_episode_steps=10)


def tiny_run(tmp_path=None, **kw):
    """A tiny PRCG run; with tmp_path, in a run folder (checkpoints.RunFolder: resume, stop_after, checkpoints)."""
    cfg = swap.PRCGConfig.tiny(**{k: v for k, v in kw.items() if k in ("m", "K", "strategy", "iterations")})
    seed = kw.get("seed", 0)
    hooks = None
    if tmp_path is not None:
        hooks = checkpoints.RunFolder(tmp_path, cfg, checkpoints.run_meta(cfg, RCG_T, PPO_T, seed),
                                      resume=kw.get("resume", False), checkpoint_every=kw.get("checkpoint_every", 2),
                                      stop_after=kw.get("stop_after"), verbose=False)
    return swap.train(cfg, point_env, seed=seed, rcg_cfg=RCG_T, ppo_cfg=PPO_T, hooks=hooks)


def test_pairing_is_a_uniform_perfect_matching():
    rng, seen = np.random.default_rng(0), {}
    for _ in range(600):
        pairs = swap.random_pairing(4, rng)
        assert sorted(itertools.chain(*pairs)) == [0, 1, 2, 3] and len(pairs) == 2
        key = tuple(sorted(pairs))
        seen[key] = seen.get(key, 0) + 1
    assert len(seen) == 3 and min(seen.values()) > 150  # the 3 matchings of 4, each ~200 times
    with pytest.raises(ValueError, match="even m"):
        swap.random_pairing(3, rng)


def _snapshot(learners):
    return [{"actor": {k: v.clone() for k, v in ln.agent.actor.state_dict().items()},
             "critic": {k: v.clone() for k, v in ln.agent.critic.state_dict().items()},
             "critic_opt_id": id(ln.agent.critic_opt), "actor_opt_id": id(ln.agent.actor_opt),
             "pool": ln.pool.starts.copy(), "starts": ln.starts.copy()} for ln in learners]


def test_swap_critics_moves_critic_and_optimizer_state_and_nothing_else():
    learners, _ = swap.make_learners(swap.PRCGConfig.tiny(), point_env, 0, RCG_T, PPO_T)
    for ln in learners:  # give every optimizer a state to move
        ln.collect(1)
        ln.update(1.0)
    before = _snapshot(learners)
    opt_state = [ln.agent.critic_opt.state_dict()["state"][0]["exp_avg"].clone() for ln in learners]
    swap.swap_critics(learners[0].agent, learners[1].agent)
    after = _snapshot(learners)
    for i, j in ((0, 1), (1, 0)):
        assert all(torch.equal(after[i]["critic"][k], before[j]["critic"][k]) for k in before[j]["critic"])
        assert "norm.mean" in after[i]["critic"]  # the normalizer travels inside the critic
        assert after[i]["critic_opt_id"] == before[j]["critic_opt_id"]
        assert torch.equal(learners[i].agent.critic_opt.state_dict()["state"][0]["exp_avg"], opt_state[j])
        # the optimizer in slot i steps the critic in slot i
        assert {id(p) for p in learners[i].agent.critic_opt.param_groups[0]["params"]} == \
               {id(p) for p in learners[i].agent.critic.parameters()}
        assert all(torch.equal(after[i]["actor"][k], before[i]["actor"][k]) for k in before[i]["actor"])
        assert after[i]["actor_opt_id"] == before[i]["actor_opt_id"]
        assert np.array_equal(after[i]["pool"], before[i]["pool"]) and np.array_equal(after[i]["starts"],
                                                                                         before[i]["starts"])


def test_swap_pools_moves_pools_and_nothing_else():
    learners, _ = swap.make_learners(swap.PRCGConfig.tiny(strategy="pools"), point_env, 0, RCG_T, PPO_T)
    learners[0].pool.add(np.array([[0.3, 0.3]]), 1)
    learners[0].starts = np.array([[0.3, 0.3]])
    before = _snapshot(learners)
    swap.swap_pools(learners[0], learners[1])
    after = _snapshot(learners)
    for i, j in ((0, 1), (1, 0)):
        assert np.array_equal(after[i]["pool"], before[j]["pool"]) and np.array_equal(after[i]["starts"],
                                                                                         before[j]["starts"])
        for net in ("actor", "critic"):
            assert all(torch.equal(after[i][net][k], before[i][net][k]) for k in before[i][net])
    assert len(learners[1].pool) == len(before[0]["pool"])


def test_training_swaps_every_K_iterations(tmp_path):
    hist, learners = tiny_run(tmp_path, iterations=4, K=2)
    assert [h["swaps"] for h in hist] == ["", "0-1", "", "0-1"]
    assert {"pool_0", "good_frac_1", "train_success_0", "approx_kl_1", "steps_per_s", "eta_s"} <= set(hist[0])


def test_common_pool_is_shared_and_starts_are_the_union():
    hist, learners = tiny_run(strategy="common-none", m=2, iterations=2)
    assert learners[0].pool is learners[1].pool
    assert np.array_equal(learners[0].starts, learners[1].starts)
    # each learner logs the shared pool's size after its own additions
    assert all(h["pool_0"] <= h["pool_1"] for h in hist) and hist[-1]["pool_1"] == len(learners[0].pool)
    assert all(h["swaps"] == "" for h in hist)


def _rows(path):
    """progress.csv without the wall-clock columns (names ending in _s, or _s_<model>)."""
    with open(path) as f:
        return [{k: v for k, v in r.items() if not re.search(r"_s(_\d+)?$", k)} for r in csv.DictReader(f)]


def _weights(learners):
    return [t for ln in learners for sd in (ln.agent.actor.state_dict(), ln.agent.critic.state_dict())
            for t in sd.values()]


def test_two_runs_with_the_same_seed_are_identical(tmp_path):
    _, a = tiny_run(tmp_path / "a")
    _, b = tiny_run(tmp_path / "b")
    assert _rows(tmp_path / "a" / "progress.csv") == _rows(tmp_path / "b" / "progress.csv")
    assert all(torch.equal(x, y) for x, y in zip(_weights(a), _weights(b)))
    _, c = tiny_run(tmp_path / "c", seed=1)
    assert _rows(tmp_path / "a" / "progress.csv") != _rows(tmp_path / "c" / "progress.csv")


def test_resume_is_bit_identical_to_an_uninterrupted_run(tmp_path):
    _, full = tiny_run(tmp_path / "full", iterations=4)
    tiny_run(tmp_path / "split", iterations=4, stop_after=2)
    ck = torch.load(tmp_path / "split" / "checkpoint.pt", weights_only=True)
    assert ck["iteration"] == 2
    _, resumed = tiny_run(tmp_path / "split", iterations=4, resume=True)
    assert _rows(tmp_path / "full" / "progress.csv") == _rows(tmp_path / "split" / "progress.csv")
    assert all(torch.equal(x, y) for x, y in zip(_weights(full), _weights(resumed)))
    assert all(np.array_equal(x.pool.starts, y.pool.starts) for x, y in zip(full, resumed))


def test_resume_refuses_another_config(tmp_path):
    tiny_run(tmp_path, iterations=4, stop_after=2)
    with pytest.raises(ValueError, match="another config, seed or path"):
        tiny_run(tmp_path, iterations=4, resume=True, seed=5)
    with pytest.raises(FileNotFoundError, match="no checkpoint.pt"):
        tiny_run(tmp_path / "empty", resume=True)


@pytest.mark.parametrize("kw, match", [
    ({"m": 3, "strategy": "critics"}, r"PRCGConfig.m must be even and >= 2 for strategy 'critics'"),
    ({"m": 1, "strategy": "pools"}, r"PRCGConfig.m must be even and >= 2 for strategy 'pools'"),
    ({"K": 0}, r"PRCGConfig.K must be >= 1"),
    ({"strategy": "swap-all"}, r"PRCGConfig.strategy must be one of"),
    ({"m": 0, "strategy": "none"}, r"PRCGConfig.m must be >= 1"),
    ({"iterations": 0}, r"PRCGConfig.iterations must be >= 1"),
])
def test_bad_prcg_config_raises(kw, match):
    with pytest.raises(ValueError, match=match):
        swap.PRCGConfig(**kw)


def test_the_team_of_one_process_is_the_default_team(tmp_path):
    """workers.team(1) is swap.Team: the learners end bit for bit equal to a run without make_team."""
    from prcg_minimal import workers

    runs = {}
    for name, make_team in (("team(1)", workers.team(1)), ("default", None)):
        runs[name] = swap.train(swap.PRCGConfig.tiny(), point_env, 0, RCG_T, PPO_T, make_team=make_team)[1]
    for a, b in zip(_weights(runs["team(1)"]), _weights(runs["default"])):
        assert torch.equal(a, b)


def test_rcg_m1_is_allowed_without_swapping():
    assert swap.PRCGConfig(m=1, strategy="none").m == 1


def test_swap_rcg_ppo_run_alone_in_an_empty_folder(standalone):
    out = standalone(["prcg_minimal/swap.py", "prcg_minimal/rcg.py", "prcg_minimal/lanes.py", "prcg_minimal/ppo.py",
                      "envs/point_env.py"], (
        "import torch, gymnasium as gym, ppo, rcg, swap\n"
        "from point_env import PointEnv\n"
        "torch.set_num_threads(1)\n"
        "h, _ = swap.train(swap.PRCGConfig.tiny(), lambda: gym.wrappers.TimeLimit(PointEnv(), 10), seed=0,\n"
        "                  rcg_cfg=rcg.RCGConfig.tiny(), ppo_cfg=ppo.PPOConfig.tiny(batch_steps=128))\n"
        "print('ok', len(h), h[1]['swaps'])\n"))
    assert out.strip().endswith("ok 4 0-1")


def test_checkpoint_written_atomically_and_corrupt_file_named(tmp_path):
    sw = checkpoints
    path = tmp_path / "checkpoint.pt"
    sw.save_checkpoint({"iteration": 3, "w": torch.arange(5.0)}, path)
    assert not (tmp_path / "checkpoint.pt.tmp").exists()
    assert sw.load_checkpoint(path)["iteration"] == 3
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # a kill during a save in place would leave this
    with pytest.raises(ValueError, match=r"checkpoint .*checkpoint\.pt is corrupt or not a checkpoint .*delete it"):
        sw.load_checkpoint(path)
    with pytest.raises(FileNotFoundError):
        sw.load_checkpoint(tmp_path / "missing.pt")


def test_without_a_ppo_config_the_time_limit_is_the_horizon_r_assumes():
    cfg = swap.PRCGConfig.tiny()
    _, learners = swap.train(dataclasses.replace(cfg, iterations=1), point_env, 0, RCG_T)
    assert all(ln.ppo_cfg == ppo.PPOConfig(bootstrap_truncation=False) for ln in learners)
