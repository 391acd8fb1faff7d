"""experiments/own_task.py, the maze result: every arm trains and is judged on tiny settings, the same seed gives
the same judgement, PRCG reports its best of four on selection episodes only, a stopped sweep keeps its finished
runs, and the summary prints no interval below 5 runs."""
import json
from dataclasses import asdict

import numpy as np
import pytest

pytest.importorskip("gymnasium_robotics")
from prcg_minimal import __main__ as cli  # noqa: E402
from prcg_minimal import evaluate  # noqa: E402
from prcg_minimal.experiments import own_task, provenance, registry, runs, stats  # noqa: E402


@pytest.mark.parametrize("arm", sorted(own_task.ARMS))
def test_every_arm_trains_within_its_budget_and_is_judged(arm, tmp_path):
    row = own_task.train_arm(arm, 0, 4000, tmp_path, tiny=True, n_test=3)
    assert row["arm"] == arm and all(0.0 <= row[k] <= 1.0 for k in ("far", "far_fixed", "uniform"))
    assert 0 < row["env_steps"] <= 4000 + 256  # PPO rounds up to whole batches (tiny: 256 steps)
    assert json.loads((tmp_path / f"{arm}_s0" / "row.json").read_text()) == row
    info = json.loads((tmp_path / f"{arm}_s0" / "run.json").read_text())  # every arm records its provenance
    assert info["code"][0]["commit"] and info["versions"]["torch"] and info["env"]["id"] == "prcg/PointMaze-v0"
    if arm.startswith("ppo"):
        assert info["start"] == arm.split("-")[1]
        assert info["ppo"] == provenance.plain(asdict(registry.ppo_config("pointmaze", True)))


def test_the_same_seed_gives_the_same_judgement_and_a_sweep_keeps_finished_runs(tmp_path):
    a = own_task.train_arm("ppo-uniform", 3, 600, tmp_path / "a", tiny=True, n_test=3)
    b = own_task.train_arm("ppo-uniform", 3, 600, tmp_path / "b", tiny=True, n_test=3)
    assert {k: v for k, v in a.items() if k != "train_s"} == {k: v for k, v in b.items() if k != "train_s"}
    kept = own_task.sweep([3], tmp_path / "a", budget=10**9, arms=("ppo-uniform",), verbose=False)  # not retrained
    assert kept == [a]


def _rows(arms, n):
    rng = np.random.default_rng(0)
    return [{"arm": a, "seed": s, "policy": "0", "env_steps": 1, "train_s": 1.0, "far": float(rng.uniform()),
             "far_fixed": float(s % 2), "uniform": float(rng.uniform())} for a in arms for s in range(n)]


def test_below_five_runs_the_summary_is_exploratory_and_prints_no_interval():
    arms, diffs = own_task.summarize(_rows(own_task.ARMS, 3))
    assert all(r["far_low"] == "" and r["far_note"] == "exploratory" and len(r["far_runs"].split()) == 3 for r in arms)
    assert all(d["verdict"] == "exploratory" and d["ci_low"] == "" and "paired_diff" not in d for d in diffs)
    arms, diffs = own_task.summarize(_rows(own_task.ARMS, 5))
    assert all(r["far_low"] <= r["far"] <= r["far_high"] and r["far_note"] == "" and r["far_fixed_solved"] == 2
               for r in arms)
    assert not any("paired_diff" in d for d in diffs)  # 5 seeds: too few for a paired interval
    _, diffs = own_task.summarize(_rows(own_task.ARMS, stats.MIN_PAIRED_RUNS))
    paired = {(d["a"], d["b"]) for d in diffs if "paired_diff" in d}
    assert paired == {("PRCG(4,20)", "RCG")}  # only RCG learners share their streams across methods


def test_a_bad_arm_and_an_empty_run_folder_get_clear_errors(tmp_path, capsys):
    with pytest.raises(ValueError, match=r"arm must be one of \['ppo-far', 'ppo-uniform', 'prcg', 'rcg'\]; got 'sac'"):
        own_task.train_arm("sac", 0, 100, tmp_path)
    with pytest.raises(SystemExit) as exc:
        cli.main(["maze", "--summarize-only", "--runs", str(tmp_path), "--results", str(tmp_path / "r")])
    assert exc.value.code == 2
    assert f"maze: no run with a row.json under {tmp_path}" in capsys.readouterr().err


def test_prcg_reports_its_best_of_four_on_the_selection_episodes_and_plays_no_test_episode_in_training(tmp_path):
    row = own_task.train_arm("prcg", 1, 4000, tmp_path, tiny=True, n_test=3)
    loaded = runs.load_run(tmp_path / "prcg_s1")
    pols = runs.policies("prcg", loaded.agents)
    best, scores = evaluate.select_best(list(pols.values()), loaded.env, 2)
    assert len(scores) == 4 and row["policy"] == list(pols)[best]
    header = (tmp_path / "prcg_s1" / "progress.csv").read_text().splitlines()[0].split(",")
    assert not [c for c in header if c[:3] == "exp" and c[3].isdigit() or c == "chosen"]  # no test episode


@pytest.mark.parametrize("task", ["maze-park", "maze-large"])
def test_the_other_mazes_train_and_are_judged_like_the_u_maze(task, tmp_path):
    row = own_task.train_arm("rcg", 0, 4000, tmp_path, tiny=True, n_test=3, task=task)
    assert 0.0 <= row["far"] <= 1.0 and row["far_fixed"] in (0.0, 1.0) and row["env_steps"] <= 4000
    info = json.loads((tmp_path / "rcg_s0" / "run.json").read_text())
    assert info["task"] == task


def test_a_maze_task_must_be_a_maze():
    with pytest.raises(ValueError, match=r"task must be one of \['pointmaze', 'maze-park', 'maze-large'\]; got 'key'"):
        own_task.judge(lambda o: o[:2], task="key")
