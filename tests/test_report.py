"""report.tables / markdown and agreement.fidelity_agreement_onpolicy on hand-made exported runs (no training).

Each fake run is written in the export format: results/runs/NAME/final.csv (every policy in both fidelities,
rates exp1..6, episodes n1..6, outcome strings out1..6), summary.json, curves.csv.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from prcg_minimal import evaluate
from prcg_minimal.experiments import agreement, csvio, registry, report, report_md, stats
from prcg_minimal.experiments.registry import RunSpec


def _write_run(root, spec: RunSpec, outs: dict, selected: str, coverage: float = 0.5) -> tuple:
    """outs: {policy: {fidelity: [6 outcome strings]}}; `selected` is the reported policy. Returns (spec, summary)."""
    d = root / "runs" / spec.name
    d.mkdir(parents=True)
    rows = []
    for pol, by_fid in outs.items():
        for fid, strings in by_fid.items():
            rows.append({"task": spec.task, "method": spec.method, "seed": spec.seed, "iteration": spec.iterations,
                         "fidelity": fid, "policy": pol, "selected": pol == selected,
                         "selection_score": 0.5 if fid == "kinematic" else float("nan"),
                         **{f"exp{e}": np.mean([c == "1" for c in s]) for e, s in zip(evaluate.EXPERIMENTS, strings)},
                         **{f"n{e}": len(s) for e, s in zip(evaluate.EXPERIMENTS, strings)},
                         **{f"out{e}": s for e, s in zip(evaluate.EXPERIMENTS, strings)}})
    csvio.write_rows(d / "final.csv", rows)
    csvio.write_rows(d / "curves.csv", [{"iteration": it, **{f"exp{e}_rep": 0.1 * it for e in evaluate.EXPERIMENTS}}
                                           for it in (10, 20)])
    summ = {"name": spec.name, "label": spec.label, "task": spec.task, "method": spec.method, "m": spec.m,
            "K": spec.K, "seed": spec.seed, "iterations": spec.iterations, "train_wall_s": 60.0, "env_steps": 1000,
            "coverage_union": coverage, "coverage_mean_model": coverage / 2, "reach_p90": 0.3, "reach_max": 0.4,
            "coverage_at": {"100": coverage / 2, "200": coverage}, "reach_p90_at": {"100": 0.2, "200": 0.3}}
    (d / "summary.json").write_text(json.dumps(summ))
    (d / "provenance.json").write_text(json.dumps(
        {"source": "recorded", "configs": {"prcg": {"m": spec.m, "K": spec.K}}, "seed": spec.seed, "task": spec.task,
         "method": spec.method, "fidelity": "kinematic", "env": {"tolerances": {"x": 0.05}}}))
    return spec, summ


def _door_outcomes(det: str, k_var: int, n: int = 10) -> list:
    """Door: Experiments 1-3 one deterministic trial each (det: three '0'/'1'), 4-6 n episodes with k_var wins."""
    return list(det) + ["1" * k_var + "0" * (n - k_var)] * 3


@pytest.fixture
def door_runs(tmp_path):
    """3 RCG and 3 PRCG(4,20) runs on door. The unreported models score 0 everywhere: using them would show."""
    done, zero = [], _door_outcomes("000", 0)
    # RCG seeds: deterministic trials (exps 1, 2, 3) and wins of 10 on exps 4-6
    for seed, (det, k) in enumerate([("100", 2), ("000", 4), ("110", 3)]):
        spec = RunSpec("door", "rcg", 1, None, 200, seed)
        done.append(_write_run(tmp_path, spec, {"0": {"kinematic": _door_outcomes(det, k)}}, "0", 0.3 + 0.1 * seed))
    for seed, (det, k) in enumerate([("111", 9), ("101", 7), ("111", 10)]):
        spec = RunSpec("door", "prcg", 4, 20, 200, seed)
        outs = {str(p): {"kinematic": zero} for p in range(4)}
        outs[str(seed)] = {"kinematic": _door_outcomes(det, k)}
        done.append(_write_run(tmp_path, spec, outs, str(seed), 0.6 + 0.1 * seed))
    return tmp_path, done


def test_tables_aggregate_runs_of_the_reported_policy(door_runs):
    root, done = door_runs
    tab = report.tables("learning_curves", done, root)
    final = {(r["method"], r["experiment"]): r for r in tab["final"] if r["fidelity"] == "kinematic"}
    assert len(tab["final"]) == 2 * 6 and not [r for r in tab["final"] if r["fidelity"] == "physics"]
    # Experiment 4: per-run rates 0.9, 0.7, 1.0 of the reported policy -> their IQM and range; 3 runs give no interval
    r = final[("PRCG(4,20)", 4)]
    assert (r["seeds"], r["episodes"], r["solved"]) == (3, "10", "")
    assert r["iqm"] == pytest.approx(stats.iqm([0.9, 0.7, 1.0])) and r["ci_low"] is None is r["ci_high"]
    assert (r["run_min"], r["run_max"]) == (0.7, 1.0)
    assert report_md._rate_cell(r) == "0.87 (runs 0.70-1.00)"
    # Experiment 1 is one trial per seed: seeds solved out of S
    assert final[("RCG", 1)]["solved"] == "2/3" and final[("PRCG(4,20)", 1)]["solved"] == "3/3"
    assert final[("RCG", 3)]["solved"] == "0/3" and final[("RCG", 1)]["episodes"] == "1"
    # the headline claim on door: exps 2 and 3 are one trial per seed, so the score is the mean over the rated
    # exps 5 and 6, then the IQM difference over runs; with 3 runs per arm it is exploratory: no interval, the runs
    a, b = np.array([.9, .7, 1.0]), np.array([.2, .4, .3])
    cmp = {(r["a"], r["b"], r["measure"]): r for r in tab["compare"]}
    assert ("PRCG(4,20)", "RCG", "success, exps 2,3,5,6") not in cmp
    head = cmp[("PRCG(4,20)", "RCG", "success, exps 5,6")]
    assert head["iqm_diff"] == pytest.approx(stats.iqm(a) - stats.iqm(b))
    assert head["ci_low"] is None and head["verdict"] == "exploratory"
    assert head["scores_a"] == "0.900 0.700 1.000" and head["seeds_a"] == head["seeds_b"] == 3
    # the one-trial experiments: seeds solved out of S; under 5 seeds a side exploratory too, so the counts and
    # their difference without Newcombe's interval
    one = cmp[("PRCG(4,20)", "RCG", "seeds solved, exp 2")]
    assert (one["solved_a"], one["solved_b"], one["verdict"]) == ("2/3", "1/3", "exploratory")
    assert one["iqm_diff"] == pytest.approx(stats.solved_diff_ci(2, 3, 1, 3)[0]) and one["ci_low"] is None
    cov = {(r["method"], r["metric"]): r for r in tab["coverage"]}
    assert cov[("RCG", "coverage_union")]["iqm"] == pytest.approx(0.4)  # 0.3, 0.4, 0.5: one number per run
    assert (root / "learning_curves" / "final.csv").exists() and (root / "learning_curves" / "compare.csv").exists()


def test_a_claim_with_one_rated_experiment_gets_one_score_row(door_runs, monkeypatch):
    # Q3's Experiments 3 and 6 on door: 3 is one trial per seed, so the claim's score is Experiment 6 alone, written
    # once ("success, exps 6"), beside Experiment 3's seeds solved
    root, done = door_runs
    monkeypatch.setitem(registry.COMPARE, "learning_curves", [("PRCG(4,20)", "RCG", (3, 6))])
    measures = [r["measure"] for r in report.tables("learning_curves", done, root)["compare"]]
    assert measures == ["success, exps 6", "seeds solved, exp 3"]


def test_markdown_shows_seeds_solved_on_one_trial_experiments(door_runs):
    root, done = door_runs
    report.tables("learning_curves", done, root)
    md = report_md.markdown("learning_curves", root).splitlines()
    rcg = next(line for line in md if line.startswith("| door | RCG |"))
    cells = [c.strip() for c in rcg.split("|")[1:-1]]
    assert cells[3:6] == ["2/3", "1/3", "0/3"] and cells[6] == "0.30 (runs 0.20-0.40)"  # exp 4: 0.2, 0.4, 0.3
    cmp = report_md.markdown_compare("learning_curves", root, measures=("seeds solved, exp 2",)).splitlines()
    assert len(cmp) == 2 + 1 and "seeds solved, exp 2 (2/3 vs 1/3) | +0.33 (exploratory) | exploratory |" in cmp[2]
    head = report_md.markdown_compare("learning_curves", root, measures=("success, exps 5,6",)).splitlines()[2]
    assert "+0.57 (exploratory; runs a: 0.900 0.700 1.000; b: 0.200 0.400 0.300) | exploratory | - |" in head
    claims = [line.split(" | ")[3] for line in report_md.markdown_compare("learning_curves", root,
                                                                         claims_only=True).splitlines()[2:]]
    assert "success, exps 5,6" in claims and "seeds solved, exp 2 (2/3 vs 1/3)" in claims
    assert not [m for m in claims if m.startswith("success, exp ")]  # no single rated experiment
    assert len(report_md.markdown_compare("learning_curves", root).splitlines()) > len(claims) + 2
    assert report_md.markdown("learning_curves", root, fidelity="physics").count("\n") == 1  # header only
    assert [p.name for p in report.figures("learning_curves", done, root)] == ["curves_door.png"]


# ---------------------------------------------------------------------------------------------------
# On-policy fidelity agreement
# ---------------------------------------------------------------------------------------------------
def _both(kin: list, phys: list) -> dict:
    return {"kinematic": kin, "physics": phys}


def test_fidelity_agreement_onpolicy_counts(tmp_path):
    # grasp RCG seed 0, every experiment: kinematic "110100", physics "1001" = the first 4 episodes again:
    # pairs (1,1) (1,0) (0,0) (1,1) -> both 2, kin only 1, phys only 0, both fail 1; times 6 experiments
    _write_run(tmp_path, RunSpec("grasp", "rcg", 1, None, 500, 0),
               {"0": _both(["110100"] * 6, ["1001"] * 6)}, "0")
    # seed 1: physics "0110" against kinematic "0010": (0,0) (0,1) (1,1) (0,0) -> 1, 0, 1, 2 per experiment
    _write_run(tmp_path, RunSpec("grasp", "rcg", 1, None, 500, 1), {"0": _both(["001011"] * 6, ["0110"] * 6)}, "0")
    # PRCG(4,20): the reported model "2" agrees everywhere (all wins); model "0" (not reported) never would
    _write_run(tmp_path, RunSpec("grasp", "prcg", 4, 20, 500, 0),
               {"0": _both(["000000"] * 6, ["1111"] * 6), "2": _both(["111111"] * 6, ["1111"] * 6)}, "2")
    # left out: kinematic only; a 100-iteration run (parameter_search, not learning_curves); a tiny run
    _write_run(tmp_path, RunSpec("grasp", "prcg", 2, 20, 500, 0), {"0": {"kinematic": ["1"] * 6}}, "0")
    _write_run(tmp_path, RunSpec("grasp", "prcg", 4, 20, 100, 0), {"0": _both(["1"] * 6, ["0"] * 6)}, "0")
    _write_run(tmp_path, RunSpec("grasp", "rcg", 1, None, 500, 0, tiny=True), {"0": _both(["1"] * 6, ["0"] * 6)}, "0")
    # door: deterministic Experiments 1-3 (one trial in both fidelities), 4-6 "1100" vs "10"
    _write_run(tmp_path, RunSpec("door", "rcg", 1, None, 200, 0),
               {"0": _both(["1", "1", "0"] + ["1100"] * 3, ["1", "0", "1"] + ["10"] * 3)}, "0")
    rows = agreement.fidelity_agreement_onpolicy(tmp_path)
    got = {(r["task"], r["method"]): r for r in rows}
    assert list(got) == [("door", "RCG"), ("door", "all"), ("grasp", "RCG"), ("grasp", "PRCG(4,20)"),
                         ("grasp", "all")]
    cnt = lambda r: [r[k] for k in agreement.AGREEMENT_KEYS]  # noqa: E731
    assert cnt(got[("grasp", "RCG")]) == [18, 6, 6, 18] and got[("grasp", "RCG")]["runs"] == 2
    assert got[("grasp", "RCG")]["episodes"] == 48
    assert got[("grasp", "RCG")]["agreement"] == pytest.approx(36 / 48)
    assert got[("grasp", "RCG")]["kept"] == pytest.approx(24 / 24)      # physics wins / kinematic wins: 24 / 24
    assert cnt(got[("grasp", "PRCG(4,20)")]) == [24, 0, 0, 0] and got[("grasp", "PRCG(4,20)")]["kept"] == 1.0
    assert cnt(got[("grasp", "all")]) == [42, 6, 6, 18] and got[("grasp", "all")]["runs"] == 3
    # door: exp 1 (1,1), exp 2 (1,0), exp 3 (0,1); exps 4-6 (1,1) (1,0) each
    assert cnt(got[("door", "RCG")]) == [1 + 3, 1 + 3, 1, 0] and got[("door", "RCG")]["kept"] == pytest.approx(5 / 8)
    assert got[("door", "RCG")]["kept_ci_low"] == got[("door", "RCG")]["kept_ci_high"] == pytest.approx(5 / 8)
    assert (tmp_path / "fidelity_agreement_onpolicy.csv").exists()
    md = agreement.markdown_fidelity(tmp_path).splitlines()
    assert len(md) == 2 + 5 and md[4].startswith("| grasp | RCG | 2 | 48 | 18 | 6 | 6 | 18 | 0.75 [")


def test_figure_runs_tells_iterations_apart(tmp_path):
    # the same label "PRCG(4,20)" at 500 iterations (main comparison) and at 100 (K search); RCG at 500; a tiny run
    one = {"0": {"kinematic": ["1"] * 6}}
    _write_run(tmp_path, RunSpec("grasp", "prcg", 4, 20, 500, 0), one, "0")
    _write_run(tmp_path, RunSpec("grasp", "prcg", 4, 20, 100, 0), one, "0")
    _write_run(tmp_path, RunSpec("grasp", "rcg", 1, None, 500, 0), one, "0")
    _write_run(tmp_path, RunSpec("door", "prcg", 4, 20, 200, 1, tiny=True), one, "0")
    names = lambda figs: [(o, sp.parent.name) for o, sp, _ in report.figure_runs(tmp_path, figs)]  # noqa: E731
    # learning_curves: the paper's iterations only (grasp 500); the index is the method's in the figure (RCG 0)
    assert names(("learning_curves",)) == [(2, "grasp_prcg-m4-K20_it500_s0"), (0, "grasp_rcg-m1_it500_s0")]
    # parameter_search runs for 100 iterations: its PRCG(4,20) is the 100-iteration run, and it has no 500 runs
    assert names(("parameter_search",)) == [(3, "grasp_prcg-m4-K20_it100_s0")]
    both = names(("learning_curves", "parameter_search"))
    assert [n for _, n in both] == ["grasp_prcg-m4-K20_it100_s0", "grasp_prcg-m4-K20_it500_s0",
                                    "grasp_rcg-m1_it500_s0"]
    with pytest.raises(ValueError, match=r"^figures must be among .*; got 'curves'$"):
        report.figure_runs(tmp_path, ("curves",))


def test_fidelity_agreement_onpolicy_bad_input(tmp_path):
    with pytest.raises(ValueError, match=r"^figures must be among \['initial_positions', 'learning_curves', "
                                         r"'parameter_search', 'rcg_bias', 'training_strategies'\]; got 'curves'$"):
        agreement.fidelity_agreement_onpolicy(tmp_path, figures=("curves",))
    assert agreement.fidelity_agreement_onpolicy(tmp_path) == []  # nothing exported: no rows, no file
    assert not (tmp_path / "fidelity_agreement_onpolicy.csv").exists()
    assert "no on-policy fidelity agreement yet" in agreement.markdown_fidelity(tmp_path)
    spec = RunSpec("grasp", "rcg", 1, None, 500, 0)
    _write_run(tmp_path, spec, {"0": _both(["10"] * 6, ["101"] * 6)}, "0")
    with pytest.raises(ValueError, match=r"final.csv: exp1 has 3 physics outcomes but only 2 kinematic ones$"):
        agreement.fidelity_agreement_onpolicy(tmp_path)


def test_run_agreement_rejects_a_bad_outcome_string(tmp_path):
    spec = RunSpec("grasp", "rcg", 1, None, 500, 0)
    _write_run(tmp_path, spec, {"0": _both(["1x"] * 6, ["1"] * 6)}, "0")
    with pytest.raises(ValueError, match=r"final.csv: out1 must hold only '0' and '1'; got '1x'$"):
        agreement.run_agreement(tmp_path / "runs" / spec.name / "final.csv")


def test_no_difference_over_a_single_run(door_runs):
    """With one run of a method its side of the bootstrap is a constant: no compare row is written for it."""
    root, done = door_runs
    one_prcg = [(sp, s) for sp, s in done if sp.method == "rcg" or sp.seed == 0]
    rows = report.tables("learning_curves", one_prcg, root)["compare"]
    assert rows == [] and report.MIN_RUNS == 2
    rows = report.tables("learning_curves", done, root)["compare"]
    assert {(r["seeds_a"], r["seeds_b"]) for r in rows} == {(3, 3)}
    assert (root / "learning_curves" / "compare.csv").exists()
    report.tables("learning_curves", one_prcg, root)  # the older, 3-run table must not survive
    assert not (root / "learning_curves" / "compare.csv").exists()


def test_five_runs_a_side_give_an_interval_and_a_verdict_ten_the_paired_difference(door_runs):
    root, done = door_runs
    for seed, (det, k_rcg, k_prcg) in zip((3, 4), (("100", 1, 8), ("010", 5, 10))):
        done.append(_write_run(root, RunSpec("door", "rcg", 1, None, 200, seed),
                               {"0": {"kinematic": _door_outcomes(det, k_rcg)}}, "0"))
        done.append(_write_run(root, RunSpec("door", "prcg", 4, 20, 200, seed),
                               {"0": {"kinematic": _door_outcomes("111", k_prcg)}}, "0"))
    tab = report.tables("learning_curves", done, root)
    head = next(r for r in tab["compare"] if r["measure"] == "success, exps 5,6")
    a, b = np.array([.9, .7, 1.0, .8, 1.0]), np.array([.2, .4, .3, .1, .5])
    five = next(r for r in tab["final"] if (r["method"], r["experiment"], r["fidelity"]) == ("RCG", 5, "kinematic"))
    assert (five["iqm"], five["ci_low"], five["ci_high"]) == pytest.approx(stats.bootstrap_ci(b))  # 5 runs: interval
    assert (head["iqm_diff"], head["ci_low"], head["ci_high"]) == pytest.approx(stats.diff_ci(a, b))
    assert head["verdict"] == stats.verdict(head["ci_low"], head["ci_high"], 5, 5) == "ahead"
    assert "paired_seeds" not in head and stats.MIN_PAIRED_RUNS == 10  # 5 common seeds: no paired interval
    for seed in range(5, 10):  # 10 common seeds: the paired difference beside the unpaired one
        done.append(_write_run(root, RunSpec("door", "rcg", 1, None, 200, seed),
                               {"0": {"kinematic": _door_outcomes("000", seed - 3)}}, "0"))
        done.append(_write_run(root, RunSpec("door", "prcg", 4, 20, 200, seed),
                               {"0": {"kinematic": _door_outcomes("111", seed)}}, "0"))
    head = next(r for r in report.tables("learning_curves", done, root)["compare"]
                if r["measure"] == "success, exps 5,6")
    a, b = np.r_[a, np.arange(5, 10) / 10], np.r_[b, np.arange(2, 7) / 10]
    assert head["paired_seeds"] == 10
    assert (head["paired_diff"], head["paired_low"], head["paired_high"]) == pytest.approx(stats.paired_diff_ci(a, b))


def test_runs_of_one_method_with_other_tolerances_are_not_pooled(door_runs):
    root, done = door_runs
    prov = root / "runs" / done[1][0].name / "provenance.json"
    prov.write_text(prov.read_text().replace('"x": 0.05', '"x": 0.06'))
    with pytest.raises(ValueError, match=r"^door RCG: runs trained with different settings cannot be pooled: "
                                         r"door_rcg-m1_it200_s0, door_rcg-m1_it200_s2; door_rcg-m1_it200_s1$"):
        report.tables("learning_curves", done, root)


def test_unequal_bounds_are_never_printed_equal():
    assert report_md.bounds(0.66, 0.8) == "[0.66, 0.80]"
    assert report_md.bounds(0.9975, 1.0) == "[0.9975, 1.0000]"
    assert report_md.bounds(1.0, 1.0) == "[1.00, 1.00]"
    assert report_md.bounds(-0.001, 0.002, "+") == "[-0.0010, +0.0020]"


def test_q3_counts_one_trial_experiments_as_seeds_that_lost_a_solve(tmp_path):
    # key-like episodes: Experiment 3 one trial per seed, Experiment 6 a rate over 100 episodes
    n = np.array([[1, 1, 1, 100, 100, 100]] * 3)
    assert report.stability(n) == ([6], [3])
    assert report.stability(np.full((3, 6), 100)) == ([3, 6], [])  # grasp: both rated
    spec = type("Spec", (), {"name": "r"})()
    for curve, lost in (([0, 1, 1, 0], True), ([0, 1, 0, 1], False), ([0, 0, 0, 0], False)):
        csvio.write_rows(tmp_path / "runs" / "r" / "curves.csv", [{"exp3_rep": v} for v in curve])
        assert report._run_lost(tmp_path, spec, 3) is lost
