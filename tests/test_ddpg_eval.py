"""Sample-efficiency metrics of the DDPG family: oracles on hand-made curves, seed alignment, max returns."""
from __future__ import annotations

import csv
import sys

import gymnasium as gym
import numpy as np
import pytest

from prcg_minimal.experiments import ddpg_eval
from prcg_minimal.experiments.ddpg_eval import MAX_RETURN, normalized_auc, run_scores, steps_to_threshold, tables

STEPS = np.array([2000, 4000, 6000, 8000])


def test_steps_to_threshold_takes_the_first_point_at_or_above_it():
    # a dip after the first hit does not move it; exactly at the threshold counts
    assert steps_to_threshold(STEPS, [100, 950, 200, 1000], 900, 8000) == (4000.0, True)
    assert steps_to_threshold(STEPS, [100, 900, 200, 1000], 900, 8000) == (4000.0, True)
    assert steps_to_threshold(STEPS, [100, 899.9, 200, 1000], 900, 8000) == (8000.0, True)


def test_steps_to_threshold_is_censored_at_the_budget():
    assert steps_to_threshold(STEPS, [100, 200, 300, 400], 900, 8000) == (8000.0, False)
    # a hit after the budget does not count: the run is censored at the budget
    assert steps_to_threshold(STEPS, [100, 200, 300, 1000], 900, 6000) == (6000.0, False)
    with pytest.raises(ValueError, match="equal-length"):
        steps_to_threshold(STEPS, [1, 2, 3], 900, 8000)


def test_normalized_auc_is_the_mean_normalized_return_up_to_the_budget():
    ret = [0, 500, 1000, 1000]
    assert normalized_auc(STEPS, ret, 1000, 6000) == pytest.approx((0 + 0.5 + 1) / 3)
    assert normalized_auc(STEPS, ret, 1000, 8000) == pytest.approx(2.5 / 4)
    assert normalized_auc(STEPS, [1000] * 4, 1000, 8000) == 1.0
    with pytest.raises(ValueError, match="budget"):
        normalized_auc(STEPS, ret, 1000, 1000)
    with pytest.raises(ValueError, match="max_return"):
        normalized_auc(STEPS, ret, 0, 8000)


def test_tables_give_hand_computed_iqms_reached_counts_and_differences(monkeypatch):
    env = "InvertedPendulum-v5"
    monkeypatch.setattr(ddpg_eval, "BUDGETS", {**ddpg_eval.BUDGETS, env: 8000})
    monkeypatch.setattr(ddpg_eval, "ENVS", (env,))
    lo, hi = 0.0, 1000.0
    # fast: 5 runs hit 900 at 2k, 2k, 4k, 4k, 6k; slow: one run never does (censored at 8k)
    fast = np.array([[hi, hi, hi, hi], [hi, hi, hi, hi], [lo, hi, hi, hi], [lo, hi, hi, hi], [lo, lo, hi, hi]])
    slow = np.array([[lo, lo, hi, hi], [lo, lo, lo, hi], [lo, lo, lo, hi], [lo, lo, lo, hi], [lo, lo, lo, lo]])
    curves = {(env, "ddpg"): (STEPS, slow), (env, "ddpg-ai"): (STEPS, slow),
              (env, "p-ddpg-ai"): (STEPS, fast), (env, "p-ddpg-ai-noswap"): (STEPS, fast)}
    rows, diffs = tables(curves)
    by = {r["method"]: r for r in rows}
    assert by["p-ddpg-ai"]["reached"] == 5 and by["ddpg-ai"]["reached"] == 4
    assert by["p-ddpg-ai"]["steps_iqm"] == pytest.approx((2000 + 4000 + 4000) / 3)  # 5 runs: drop 1 each end
    assert by["ddpg-ai"]["steps_iqm"] == pytest.approx(8000)
    assert by["p-ddpg-ai"]["total_steps_iqm"] == pytest.approx(4 * by["p-ddpg-ai"]["steps_iqm"])
    assert by["p-ddpg-ai"]["auc_iqm"] == pytest.approx((0.75 + 0.75 + 1.0) / 3)  # AUCs 1, 1, .75, .75, .5
    d = {x["diff"]: x for x in diffs}
    assert d["p-ddpg-ai - ddpg-ai"]["steps_diff"] == pytest.approx(10000 / 3 - 8000)
    assert d["p-ddpg-ai - ddpg-ai"]["steps_hi"] < 0  # every resample of fast is faster than every one of slow
    assert d["p-ddpg-ai - p-ddpg-ai-noswap"]["auc_diff"] == 0.0


def test_run_scores_score_each_run_on_its_own():
    env = "InvertedPendulum-v5"
    s = run_scores(STEPS, np.array([[0, 950, 0, 0], [0, 0, 0, 0]]), env, 8000)
    np.testing.assert_array_equal(s["steps"], [4000, 8000])
    np.testing.assert_array_equal(s["reached"], [True, False])
    np.testing.assert_allclose(s["auc"], [0.2375, 0.0])


def _write(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["env_id", "method", "seed", "epoch", "env_steps", "eval_return"])
        w.writeheader()
        w.writerows(rows)


def test_load_all_cuts_to_the_budget_and_keeps_only_seeds_every_method_has(tmp_path, monkeypatch):
    env = "InvertedPendulum-v5"
    monkeypatch.setattr(ddpg_eval, "COMMITTED", ("a.csv",))
    (tmp_path / "results" / "ddpg_ai").mkdir(parents=True)
    row = lambda m, s, e, r: {"env_id": env, "method": m, "seed": s, "epoch": e, "env_steps": 10_000 * e,
                              "eval_return": r}
    # committed: seeds 0, 1 of ddpg, seed 0 of ddpg-ai, 3 epochs (30k, beyond the 20k budget)
    _write(tmp_path / "a.csv", [row(m, s, e, 100 * s + e) for m, seeds in [("ddpg", (0, 1)), ("ddpg-ai", (0,))]
                                for s in seeds for e in (1, 2, 3)])
    # extra: seed 1 of ddpg-ai and a duplicate seed 0 of ddpg, which must not replace the committed one
    _write(tmp_path / "results" / "ddpg_ai" / "extra_x.csv",
           [row("ddpg-ai", 1, e, 500 + e) for e in (1, 2, 3)] + [row("ddpg", 0, e, -1) for e in (1, 2, 3)])
    c = ddpg_eval.load_all(tmp_path)
    steps, ret = c[(env, "ddpg")]
    np.testing.assert_array_equal(steps, [10_000, 20_000])
    np.testing.assert_array_equal(ret, [[1, 2], [101, 102]])
    np.testing.assert_array_equal(c[(env, "ddpg-ai")][1], [[1, 2], [501, 502]])
    # a seed missing for one method is dropped for all of the task
    _write(tmp_path / "results" / "ddpg_ai" / "extra_y.csv", [row("ddpg", 7, e, 7) for e in (1, 2, 3)])
    assert ddpg_eval.load_all(tmp_path)[(env, "ddpg")][1].shape == (2, 2)


def test_max_returns_are_what_the_tasks_pay_at_the_upright_rest_state():
    # InvertedDoublePendulum pays 10 - 0.01 x^2 - (y - 2)^2 - velocity penalty per step, y <= 1.2
    e = gym.make("InvertedDoublePendulum-v5")
    e.reset(seed=0)
    u = e.unwrapped
    u.set_state(np.zeros(u.model.nq), np.zeros(u.model.nv))
    assert e.step(np.zeros(1))[1] == pytest.approx(MAX_RETURN["InvertedDoublePendulum-v5"] / 1000)
    e = gym.make("InvertedPendulum-v5")
    e.reset(seed=0)
    assert e.step(np.zeros(1))[1] == MAX_RETURN["InvertedPendulum-v5"] / 1000


def test_the_tables_read_the_repository_and_an_empty_root_is_a_clear_error(monkeypatch, tmp_path, capsys):
    assert (ddpg_eval.ROOT / ddpg_eval.COMMITTED[0]).exists()  # ROOT is the repository, not the package
    monkeypatch.setattr(ddpg_eval, "ROOT", tmp_path)
    monkeypatch.setattr(sys, "argv", ["ddpg_eval", "--out", str(tmp_path / "se.csv")])
    with pytest.raises(SystemExit) as exc:
        ddpg_eval.main()
    assert exc.value.code == 2 and not (tmp_path / "se.csv").exists()
    assert f"ddpg_eval: no curves found: {ddpg_eval.COMMITTED[0]}" in capsys.readouterr().err
