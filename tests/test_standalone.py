"""Each PRCG module runs when copied, with the project files its docstring names, into an empty folder."""
from __future__ import annotations

POINT = "import torch, gymnasium as gym\nfrom point_env import PointEnv\ntorch.set_num_threads(1)\n" \
        "env_fn = lambda: gym.wrappers.TimeLimit(PointEnv(), 10)\n"


def test_rcg_with_ppo_alone(standalone):
    out = standalone(["prcg_minimal/rcg.py", "prcg_minimal/lanes.py", "prcg_minimal/ppo.py", "envs/point_env.py"],
                     POINT + (
        "import numpy as np, ppo, rcg\n"
        "ln = rcg.RCGLearner(env_fn, ppo.PPOConfig.tiny(), rcg.RCGConfig.tiny(), np.random.SeedSequence(0))\n"
        "row = ln.collect(1); ln.update(1.0)\n"
        "print('ok', row['steps'])\n"))
    assert out.strip().endswith("ok 256")


def test_batched_update_with_ppo_alone(standalone):
    out = standalone(["prcg_minimal/ppo.py"], (
        "import numpy as np, torch, ppo\n"
        "cfg, rng, ends = ppo.PPOConfig.tiny(), np.random.default_rng(0), np.arange(256) % 8 == 7\n"
        "agents = [ppo.make_agent(4, 2, cfg, torch.Generator().manual_seed(n)) for n in range(2)]\n"
        "obs, act, rew = rng.normal(size=(256, 4)), rng.normal(size=(256, 2)), rng.normal(size=256)\n"
        "bs = [ppo.batch_of(a, obs, act, rew, ends, ends, obs, np.zeros(256, bool)) for a in agents]\n"
        "st = ppo.ppo_update(agents, bs, cfg, [torch.Generator().manual_seed(n) for n in range(2)])\n"
        "print('ok', len(st))\n"))
    assert out.strip().endswith("ok 2")


def test_lanes_with_ppo_alone(standalone):
    out = standalone(["prcg_minimal/lanes.py", "prcg_minimal/ppo.py", "envs/point_env.py"], POINT + (
        "import numpy as np, ppo, lanes\n"
        "agent = ppo.make_agent(4, 2, ppo.PPOConfig.tiny(), torch.Generator().manual_seed(0))\n"
        "b = lanes.collect_from_starts(agent, env_fn(), 256, np.random.default_rng(0), np.array([[0.5, 0.5]]))\n"
        "print('ok', b.obs.shape[0], lanes.Lanes(env_fn()).batched)\n"))
    assert out.strip().endswith("ok 256 True")


def test_baselines_with_their_dependencies_alone(standalone):
    out = standalone(["prcg_minimal/baselines.py", "prcg_minimal/swap.py", "prcg_minimal/rcg.py",
                      "prcg_minimal/lanes.py", "prcg_minimal/ppo.py", "envs/point_env.py"], POINT + (
        "import baselines, ppo, rcg\n"
        "h, learners, ex = baselines.train_arcg(2, env_fn, 0, K=2, rcg_cfg=rcg.RCGConfig.tiny(),\n"
        "                                       ppo_cfg=ppo.PPOConfig.tiny())\n"
        "print('ok', h[-1]['swaps'])\n"))
    assert out.strip().endswith("ok sync 0 1")


def test_evaluate_alone(standalone):
    out = standalone(["prcg_minimal/evaluate.py", "envs/point_env.py"], POINT + (
        "import numpy as np, evaluate\n"
        "env = env_fn()\n"
        "towards_goal = lambda obs: np.clip(obs[2:] / 0.35, -1, 1)\n"
        "print('ok', evaluate.evaluate_policy(towards_goal, env, 3, experiments=(1, 4)))\n"))
    assert out.strip().startswith("ok {1: 1.0, 4: 1.0}")


def test_a_copy_uses_its_sibling_copies_where_the_package_is_installed_too(tmp_path):
    """The copying user's trap: with prcg_minimal installed (make venv), a copied rcg.py or swap.py must still import
    the copied ppo.py beside it, so that edits to the copies take effect."""
    import shutil
    import subprocess
    import sys

    from conftest import ROOT

    for rel in ("prcg_minimal/swap.py", "prcg_minimal/rcg.py", "prcg_minimal/lanes.py", "prcg_minimal/ppo.py"):
        shutil.copy(ROOT / rel, tmp_path)
    code = ("import prcg_minimal, swap\n"  # the package imports here: it is installed
            "print(swap.rcg.__file__); print(swap.rcg.lanes.__file__); print(swap.ppo.__file__)\n"
            "print(swap.rcg.ppo is swap.ppo is swap.rcg.lanes.ppo)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120,
                         check=True).stdout.split()
    assert out == [str(tmp_path / "rcg.py"), str(tmp_path / "lanes.py"), str(tmp_path / "ppo.py"), "True"]
