"""The command line: train / evaluate / resume on the point task, and a clear message for bad input."""
from __future__ import annotations

import csv
import subprocess
import sys

import pytest

from prcg_minimal import __main__ as cli
from prcg_minimal.experiments import registry, runs


def test_train_evaluate_and_resume_on_point(tmp_path, capsys):
    out = tmp_path / "run"
    cli.main(["train", "--task", "point", "--method", "prcg", "--m", "2", "--K", "2", "--iterations", "4", "--tiny",
              "--eval-every", "2", "--eval-episodes", "2", "--stop-after", "2", "--out", str(out)])
    cli.main(["train", "--task", "point", "--method", "prcg", "--m", "2", "--K", "2", "--iterations", "4", "--tiny",
              "--eval-every", "2", "--eval-episodes", "2", "--resume", "--out", str(out)])
    text = capsys.readouterr().out
    assert "it 2/4 pool" in text and "it 4/4" in text and "swap [0-1]" in text and "ETA" in text
    rows = list(csv.DictReader(open(out / "progress.csv")))
    assert [r["iteration"] for r in rows] == ["1", "2", "3", "4"] and rows[3]["exp6_1"] != ""
    cli.main(["evaluate", "--run", str(out), "--episodes", "2"])
    ev = list(csv.DictReader(open(out / "evaluation_kinematic.csv")))
    assert [r["policy"] for r in ev] == ["0", "1"] and sum(r["selected"] == "True" for r in ev) == 1


def test_train_sets_the_start_estimate_and_band(tmp_path):
    import json

    out = tmp_path / "run"
    cli.main(["train", "--task", "point", "--method", "rcg", "--iterations", "2", "--tiny", "--eval-every", "0",
              "--start-lam", "0", "--r-min", "0.2", "--r-max", "0.8", "--out", str(out)])
    rcg_cfg = json.loads((out / "config.json").read_text())["rcg"]
    assert (rcg_cfg["start_lam"], rcg_cfg["r_min"], rcg_cfg["r_max"]) == (0.0, 0.2, 0.8)
    assert "good_frac_ppo_lam_0" in next(csv.DictReader(open(out / "progress.csv")))


@pytest.mark.parametrize("args, message", [
    (["train", "--task", "point", "--method", "rcg", "--start-lam", "2", "--out", "x"],
     "RCGConfig.start_lam must be None or in [0, 1]; got 2.0"),
    (["train", "--task", "mars", "--method", "prcg", "--out", "x"], "invalid choice: 'mars'"),
    (["train", "--task", "point", "--method", "magic", "--out", "x"], "invalid choice: 'magic'"),
    (["train", "--task", "point", "--method", "prcg", "--m", "3", "--out", "x"],
     "PRCGConfig.m must be even and >= 2 for strategy 'critics'; got 3"),
    (["train", "--task", "point", "--method", "rcg", "--m", "4", "--out", "x"], "--m must be 1 for method 'rcg'"),
    (["train", "--task", "point", "--method", "prcg", "--K", "0", "--out", "x"], "must be a positive integer, got 0"),
    (["train", "--task", "point", "--method", "prcg", "--out", "nowhere", "--resume"], "no checkpoint.pt"),
    (["evaluate", "--run", "nowhere"], "no checkpoint.pt in nowhere"),
    (["train", "--task", "point", "--method", "prcg", "--m", "4", "--workers", "3", "--out", "x"],
     "workers must be a divisor of m = 4; got 3"),
    (["train", "--task", "point", "--method", "arcg", "--workers", "2", "--out", "x"],
     "workers must be 1 with an exchange hook"),
])
def test_bad_cli_input_gets_a_clear_message(args, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        cli.main(args)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and message in err, err


def test_module_entry_point_runs():
    res = subprocess.run([sys.executable, "-m", "prcg_minimal", "--help"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "train" in res.stdout and "evaluate" in res.stdout


def test_demo_writes_its_plots(tmp_path):
    cli.main(["demo", "--task", "point", "--iterations", "2", "--out", str(tmp_path / "demo")])
    for name in ("config.json", "progress.csv", "checkpoint.pt", "initial_positions.png", "learning_curves.png"):
        assert (tmp_path / "demo" / name).stat().st_size > 0, name


@pytest.mark.parametrize("method", sorted(registry.METHODS))
def test_every_method_trains_and_evaluates_on_the_point_task(method, tmp_path):
    hist, learners, _ = runs.train_run("point", method, tmp_path, iterations=2, tiny=True, eval_every=2,
                                       eval_episodes=1, verbose=False)
    assert [r["iteration"] for r in hist] == [1, 2] and "exp1_rep" in hist[-1]
    ev = runs.evaluate_run(tmp_path, n_episodes=1, verbose=False)
    assert sum(r["selected"] for r in ev) == 1 and len(learners) == {"rcg": 1, "ensemble": 2, "arcg": 2}.get(method, 4)


@pytest.mark.parametrize("task", ["grasp", "door", "key"])
def test_prcg_trains_on_every_kuka_task(task, tmp_path):
    hist, _, _ = runs.train_run(task, "prcg", tmp_path, m=2, iterations=1, tiny=True, eval_every=0, verbose=False)
    assert hist[0]["iteration"] == 1 and hist[0]["env_steps"] > 0
