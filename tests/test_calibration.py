"""The predicate calibration held out by seed (benchmarks/fidelity_agreement.py --calibrate TASK --from-attempts):
an oracle test on a synthetic attempt table whose "physics" outcomes are the grasp predicate itself with one
tolerance changed, so the right answer is known."""
import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from envs.kuka_envs import KukaGraspEnv

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location("fidelity_agreement", ROOT / "benchmarks" / "fidelity_agreement.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _table(tmp_path, truth: dict, n: int = 300) -> Path:
    """Attempt rows of two "runs" (seeds 0 and 1) whose physics outcome is the predicate with tolerances truth."""
    fa = _bench()
    starts = fa.sample_starts(KukaGraspEnv, n, seed=5, max_walk=3)
    rng = np.random.default_rng(0)
    starts[:, 7:9] += rng.uniform(-0.03, 0.03, (n, 2))  # cubes off the fingers' centre: both outcomes occur
    env = KukaGraspEnv()
    env.TOL = truth
    _, R7, tool = env._geom(starts[:, :7])
    phys = env.success_predicate(R7, tool, starts[:, 7:])
    env.close()
    path = tmp_path / "attempts.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["run", "seed", "task", "phys", "state"])
        w.writeheader()
        for i, (s, ph) in enumerate(zip(starts, phys)):
            w.writerow({"run": f"grasp_rcg-m1_it500_s{i % 2}", "seed": i % 2, "task": "grasp", "phys": str(bool(ph)),
                        "state": " ".join(f"{v:.6f}" for v in s)})
    return path, phys


def test_calibration_recovers_a_changed_tolerance_on_held_out_seeds(tmp_path):
    truth = dict(KukaGraspEnv.TOL, y=KukaGraspEnv.TOL["y"] * 0.85)
    path, phys = _table(tmp_path, truth)
    assert 0.2 < phys.mean() < 0.8  # both outcomes, or the test proves nothing
    out = _bench().calibrate_onpolicy("grasp", path, {0})
    assert out["fit_attempts"] == out["held_out_attempts"] == 150
    assert out["current_held_out"]["agreement"] < 0.97  # the unchanged predicate is wrong on some
    assert out["fitted_held_out"]["agreement"] >= 0.98  # the fit finds the change and it carries over
    assert out["fitted"]["y"] == pytest.approx(truth["y"], rel=0.06)


def test_calibration_needs_both_sides(tmp_path):
    path, _ = _table(tmp_path, dict(KukaGraspEnv.TOL), n=20)
    with pytest.raises(ValueError, match=r"fit_seeds \[0, 1\] must leave attempts on both sides"):
        _bench().calibrate_onpolicy("grasp", path, {0, 1})
    with pytest.raises(ValueError, match="holds no attempts of task 'door'"):
        _bench().calibrate_onpolicy("door", path, {0})


def test_committed_grasp_tolerances_are_the_fit_of_the_committed_attempts():
    """envs/kuka_envs.py's grasp TOL is a fixed point of the fit on results/calibration/'s seed-0 attempts, and its
    held-out agreement on the seed-1 attempts is the number docs/design.md gives (0.946)."""
    out = _bench().calibrate_onpolicy("grasp", ROOT / "results" / "calibration" / "grasp_attempts.csv", {0})
    assert out["fitted"] == {k: round(v, 4) for k, v in KukaGraspEnv.TOL.items()}
    assert out["fitted_held_out"]["agreement"] == pytest.approx(0.946, abs=5e-4)
    assert out["current_held_out"]["agreement"] == out["fitted_held_out"]["agreement"]
