"""reproduce FIGURE: the run registry, the coverage metric, resumable training, export and aggregation (point task)."""
from __future__ import annotations

import csv
import json
import os
import shutil

import numpy as np
import pytest
import torch

from prcg_minimal import __main__ as cli
from prcg_minimal.experiments import registry, report, report_md, reproduce, runs


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_specs_are_seed_major_with_the_papers_names():
    sp = reproduce.specs("learning_curves", seeds=2, tasks=["grasp"])
    assert [s.seed for s in sp] == [0] * 6 + [1] * 6
    assert [s.label for s in sp[:6]] == ["RCG", "PRCG(2,20)", "PRCG(4,20)", "Ensemble(2)", "ARCG(2,10)",
                                         "RCG best-of-4"]
    assert {s.iterations for s in sp} == {500}
    strat = reproduce.specs("training_strategies", seeds=1, tasks=["door"])
    assert [s.label for s in strat] == ["PRCG(4,20)", "PRCG(4,20)-i", "PRCG(4,20)-ci", "RCG(4)-ci"]
    assert {s.iterations for s in strat} == {200}
    ps = reproduce.specs("parameter_search", seeds=1, tasks=["key"])
    assert [s.label for s in ps] == ["RCG", "PRCG(4,5)", "PRCG(4,10)", "PRCG(4,20)", "PRCG(4,50)"]
    assert {s.iterations for s in ps} == {100}
    names = [s.name for f in registry.FIGURES for s in reproduce.specs(f, 3)]
    by_name = {}
    for f in registry.FIGURES:
        for s in reproduce.specs(f, 3):
            assert by_name.setdefault(s.name, s) == s  # one name, one run: figures share runs only when equal
    assert len(set(names)) == len(by_name)


@pytest.mark.parametrize("kw, message", [
    ({"figure": "fig9"}, "figure must be one of"),
    ({"figure": "rcg_bias", "seeds": 0}, "seeds must be >= 1; got 0"),
    ({"figure": "rcg_bias", "tasks": ["moon"]}, "tasks must be among"),
    ({"figure": "rcg_bias", "iterations": 0}, "iterations must be >= 1; got 0"),
    ({"figure": "rcg_bias", "seeds": 2, "first_seed": 2}, r"first_seed must be in \[0, seeds\); got 2 with seeds=2"),
])
def test_bad_specs_raise(kw, message):
    with pytest.raises(ValueError, match=message):
        reproduce.specs(**kw)


def test_first_seed_and_the_run_lock(tmp_path):
    assert [s.seed for s in reproduce.specs("rcg_bias", 3, first_seed=2)] == [2]
    d = tmp_path / "run"
    assert reproduce._lock(d) and reproduce._lock(d)            # ours: claimed, and still ours
    (d / ".lock").write_text(str(os.getppid()))                  # a live process that is not us holds it
    assert not reproduce._lock(d)
    (d / ".lock").write_text("999999999")                        # a process that is gone: the lock is stale
    assert reproduce._lock(d) and (d / ".lock").read_text() == str(os.getpid())


def test_coverage_oracle():
    ref = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    assert reproduce.coverage(ref, ref) == 1.0
    assert reproduce.coverage(np.zeros((0, 2)), ref) == 0.0
    assert reproduce.coverage(np.array([[0.5, 0.04]]), ref, radius=0.05) == 0.0
    assert reproduce.coverage(np.array([[0.0, 0.04], [3.0, -0.05]]), ref, radius=0.05) == 0.5


def test_drawdown_oracle():
    assert report.drawdown([0.0, 0.2, 0.5, 1.0]) == 0.0  # never falls back
    assert report.drawdown([0.0, 0.5, 0.2, 0.6, 0.6]) == pytest.approx(0.3 / 5)
    assert report.drawdown([1.0, 0.0, 0.0, 1.0]) == pytest.approx(0.5)
    assert report.drawdown([]) == 0.0


def test_reported_policy():
    assert runs.reported_policy("ensemble", ["0", "1", "ens"], None) == "ens"
    assert runs.reported_policy("arcg", ["0", "1", "global"], None) == "global"
    assert runs.reported_policy("rcg", ["0"], None) == "0"
    assert runs.reported_policy("prcg", ["0", "1", "2", "3"], [0.1, 0.5, 0.5, 0.2]) == "1"  # ties: lowest index


def test_reproduce_trains_resumes_exports_and_aggregates(tmp_path, capsys):
    kw = dict(seeds=2, tasks=["point"], runs_root=tmp_path / "runs", results_root=tmp_path / "res", episodes=3,
              physics_episodes=0, eval_episodes=2, iterations=4, tiny=True, verbose=False)
    # interrupt one run half way: reproduce must resume it, not restart it
    first = reproduce.specs("initial_positions", 1, ["point"], 4, tiny=True)[2]  # PRCG(4,20), seed 0
    runs.train_run("point", "prcg", tmp_path / "runs" / first.name, seed=0, m=4, K=20, iterations=4, eval_every=4,
                   eval_episodes=2, stop_after=2, tiny=True, verbose=False)  # reproduce's path
    out = reproduce.reproduce("initial_positions", **kw)
    assert out["runs"] == out["of"] == 8
    ck = torch.load(tmp_path / "runs" / first.name / "checkpoint.pt", weights_only=True)
    assert ck["iteration"] == 4 and [r["iteration"] for r in ck["history"]] == [1, 2, 3, 4]
    # the resumed run equals one that was never interrupted
    hist, _, _ = runs.train_run("point", "prcg", tmp_path / "straight", seed=0, m=4, K=20, iterations=4, eval_every=4,
                                eval_episodes=2, tiny=True, verbose=False)
    assert [r["pool_0"] for r in hist] == [r["pool_0"] for r in ck["history"]]
    assert hist[-1]["exp1_rep"] == ck["history"][-1]["exp1_rep"]
    res = tmp_path / "res"
    for s in reproduce.specs("initial_positions", 2, ["point"], 4, tiny=True):
        d = res / "runs" / s.name
        summ = json.loads((d / "summary.json").read_text())
        final = _rows(d / "final.csv")
        assert sum(r["selected"] == "True" for r in final) == 1
        assert summ["reported_policy"] == next(r["policy"] for r in final if r["selected"] == "True")
        assert len(final) == s.m and 0.0 <= summ["coverage_union"] <= 1.0
        assert summ["coverage_mean_model"] <= summ["coverage_union"] + 1e-12
        assert summ["coverage_at"] == {"4": summ["coverage_union"]} and summ["reach_p90_at"]["4"] == summ["reach_p90"]
        pool = _rows(d / "pool.csv")
        cap = reproduce.POOL_ROWS // len(summ["pool_sizes"])
        assert len(pool) == sum(min(n, cap) for n in summ["pool_sizes"])
        assert {int(r["model"]) for r in pool} == set(range(s.m))
        curves = _rows(d / "curves.csv")
        assert [int(r["iteration"]) for r in curves] == [4]
    table = _rows(res / "initial_positions" / "final.csv")
    assert len(table) == 4 * 6 and {r["seeds"] for r in table} == {"2"}
    assert {r["method"] for r in table} == {"RCG", "PRCG(2,20)", "PRCG(4,20)", "RCG best-of-4"}
    assert (res / "initial_positions" / "positions_point.png").stat().st_size > 1000
    assert len(_rows(res / "initial_positions" / "coverage.csv")) == 4 * (4 + 2)  # 4 final metrics, 2 at t = 4
    cmp = _rows(res / "initial_positions" / "compare.csv")
    # the point task's fixed experiments are one deterministic trial: counted as seeds solved, not in the score
    assert len(cmp) == 3 * (5 + 2) and {r["measure"] for r in cmp} == {
        "success, exps 5,6", "success, exp 5", "success, exp 6", "seeds solved, exp 2", "seeds solved, exp 3",
        "coverage @ it 4", "reach p90 @ it 4"}
    assert {r["verdict"] for r in cmp if r["measure"] == "success, exps 5,6"} == {"exploratory"}  # 2 runs a side
    assert {(r["a"], r["b"]) for r in cmp} == {("PRCG(4,20)", "RCG"), ("PRCG(2,20)", "RCG"),
                                               ("PRCG(4,20)", "RCG best-of-4")}
    assert len(report_md.markdown_compare("initial_positions", res).splitlines()) == 2 + 21
    head = report_md.markdown_compare("initial_positions", res, measures=("success, exps 5,6",)).splitlines()
    assert len(head) == 2 + 3 and all("success, exps 5,6" in line and "exploratory" in line for line in head[2:])
    md = report_md.markdown("initial_positions", res).splitlines()
    assert len(md) == 2 + 4 and md[4].startswith("| point | PRCG(4,20) | 2 | ")
    assert md[4].count("(runs ") == 3 + 2 and "[" not in md[4]  # 2 runs: each rate with the runs' range, no interval
    assert "no results for rcg_bias yet" in report_md.markdown("rcg_bias", res)
    # seeds past --seeds that are exported are aggregated too: a default re-aggregation keeps them
    fewer = reproduce.reproduce("initial_positions", **{**kw, "seeds": 1, "train_runs": False})
    assert fewer["runs"] == fewer["of"] == 8 and sorted(s["seed"] for s in fewer["summaries"]) == [0] * 4 + [1] * 4
    assert {r["seeds"] for r in _rows(res / "initial_positions" / "final.csv")} == {"2"}
    # a second call trains nothing and changes nothing
    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("checkpoint.pt")}
    again = reproduce.reproduce("initial_positions", **kw)
    after = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("checkpoint.pt")}
    assert again["runs"] == 8 and before == after
    # an older summary is brought up to date from the checkpoint without evaluating again
    d = res / "runs" / first.name
    stale = json.loads((d / "summary.json").read_text())
    stale = {k: v for k, v in stale.items() if k not in ("version", "coverage_at")}
    (d / "summary.json").write_text(json.dumps(stale))
    t_final = (d / "final.csv").stat().st_mtime_ns
    reproduce.reproduce("initial_positions", **kw)
    assert json.loads((d / "summary.json").read_text())["version"] == reproduce.SUMMARY_VERSION
    assert (d / "final.csv").stat().st_mtime_ns == t_final
    # --no-train aggregates only what is exported: figures share equal runs (PRCG(4,20) here), nothing else
    assert reproduce.reproduce("training_strategies", **{**kw, "train_runs": False})["runs"] == 2
    dd = [r for r in _rows(res / "training_strategies" / "coverage.csv") if r["metric"].startswith("drawdown_exps")]
    assert len(dd) == 1 and dd[0]["method"] == "PRCG(4,20)" and dd[0]["seeds"] == "2"
    assert reproduce.reproduce("training_strategies", **{**kw, "train_runs": False, "iterations": 5})["runs"] == 0
    # a clean clone has results/ but no checkpoints: its exported runs are not trained again
    shutil.rmtree(tmp_path / "runs")
    assert reproduce.reproduce("initial_positions", **kw)["runs"] == 8
    assert not list((tmp_path / "runs").rglob("checkpoint.pt"))


def test_reproduce_cli_bad_input(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        cli.main(["reproduce", "learning_curves", "--tasks", "moon"])
    assert exc.value.code == 2 and "tasks must be among" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        cli.main(["reproduce", "fig9"])
    assert exc.value.code == 2 and "invalid choice: 'fig9'" in capsys.readouterr().err


def test_export_evaluate_and_render_choose_on_as_many_selection_episodes(tmp_path, monkeypatch):
    """One rule for a best-of-m choice: the export (whatever its --episodes), `evaluate` and `render` score the
    models on evaluate.SELECT_EPISODES selection episodes per level."""
    from prcg_minimal import evaluate
    from prcg_minimal.experiments import replay

    seen = []
    real = runs.selection_scores
    monkeypatch.setattr(runs, "selection_scores", lambda *a: seen.append(a[-1]) or real(*a))
    spec = reproduce.specs("initial_positions", 1, ["point"], 2, tiny=True)[2]  # PRCG(4,20): best of 4
    runs.train_run("point", "prcg", tmp_path / "run", seed=0, m=4, K=20, iterations=2, eval_every=0, tiny=True,
                   verbose=False)
    reproduce.export(spec, tmp_path / "run", tmp_path / "res", episodes=3, physics_episodes=0, verbose=False)
    assert seen == [evaluate.SELECT_EPISODES]
    assert replay._policies_of.__defaults__[-1] == evaluate.SELECT_EPISODES  # render's and evaluate's choice
    assert runs.evaluate_run.__kwdefaults__ is None and runs.evaluate_run.__defaults__[-1] == evaluate.SELECT_EPISODES


def test_an_export_of_another_training_is_refused_not_kept(tmp_path):
    """A results folder that holds an export of the same name from another training (another commit, say) is not
    taken for this run's: export raises, and queue refuses the name before training anything."""
    spec = reproduce.specs("initial_positions", 1, ["point"], 2, tiny=True)[0]
    run_a = tmp_path / "runs" / spec.name
    runs.train_run("point", spec.method, run_a, seed=0, m=spec.m, K=spec.K, iterations=2, eval_every=0, tiny=True,
                   verbose=False)
    reproduce.export(spec, run_a, tmp_path / "res", episodes=3, physics_episodes=0, verbose=False)
    reproduce.export(spec, run_a, tmp_path / "res", episodes=3, physics_episodes=0, verbose=False)  # its own: kept
    run_b = tmp_path / "other" / spec.name
    shutil.copytree(run_a, run_b)
    info = json.loads((run_b / "run.json").read_text())
    info["code"] = [{"commit": "0" * 40, "dirty": False, "iteration": 0}]
    (run_b / "run.json").write_text(json.dumps(info))
    with pytest.raises(ValueError, match=f"is the export of another training of {spec.name}"):
        reproduce.export(spec, run_b, tmp_path / "res", episodes=3, physics_episodes=0, verbose=False)
    with pytest.raises(ValueError, match=f"already exported to .* from other run folders: {spec.name}; give the "
                                         f"queue another --results folder"):
        reproduce.queue([spec.name], runs_root=tmp_path / "fresh", results_root=tmp_path / "res", verbose=False)
    assert not (tmp_path / "fresh").exists()  # nothing trained
    assert reproduce.queue([spec.name], runs_root=tmp_path / "runs", results_root=tmp_path / "res",
                           verbose=False)[0]["name"] == spec.name  # its own run folder: finished, export kept
