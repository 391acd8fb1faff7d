"""The docs' generated tables: markers are refreshed in place, the prose around them is kept, and every marked table
in docs/results.md and docs/design.md is the one the committed results give."""
from __future__ import annotations

import pytest
from conftest import ROOT

from prcg_minimal.experiments import r_check, results_doc


def _learning_curves_file(root, name: str, text: str) -> None:
    """Write results_root/learning_curves/NAME (a compare.csv or walltime.csv of the test's own)."""
    (root / "learning_curves").mkdir(parents=True)
    (root / "learning_curves" / name).write_text(text)


def test_refresh_replaces_only_marked_blocks(tmp_path):
    _learning_curves_file(tmp_path / "results", "compare.csv",
        "task,a,b,fidelity,measure,seeds_a,seeds_b,iqm_diff,ci_low,ci_high\n"
        "door,\"PRCG(4,20)\",RCG,kinematic,\"success, exps 2,3,5,6\",2,2,0.25,-0.1,0.5\n"
        "door,\"PRCG(4,20)\",RCG,kinematic,\"success, exp 2\",2,2,0.5,0.0,1.0\n")
    doc = tmp_path / "results.md"
    doc.write_text("Intro prose.\n<!-- report: compare learning_curves success, exps 2,3,5,6 -->\nOLD TABLE\n"
                   "<!-- /report -->\nVerdict prose.\n")
    assert results_doc.refresh(doc, tmp_path / "results") == 1
    text = doc.read_text()
    assert "OLD TABLE" not in text and text.startswith("Intro prose.\n") and text.endswith("Verdict prose.\n")
    assert "| door | PRCG(4,20) - RCG | kinematic | success, exps 2,3,5,6 | +0.25 [-0.10, +0.50] |" in text
    assert "success, exp 2 |" not in text  # the marker asked for one measure only
    assert results_doc.refresh(doc, tmp_path / "results") == 1 and doc.read_text() == text  # idempotent


def test_a_compare_marker_may_name_several_measures_separated_by_semicolons(tmp_path):
    _learning_curves_file(tmp_path, "compare.csv",
        "task,a,b,fidelity,measure,seeds_a,seeds_b,iqm_diff,ci_low,ci_high,solved_a,solved_b\n"
        "grasp,\"PRCG(4,20)\",RCG,physics,\"success, exps 2,3,5,6\",10,10,0.2,0.1,0.3,,\n"
        "key,\"PRCG(4,20)\",RCG,kinematic,\"success, exps 5,6\",20,20,0.14,0.02,0.28,,\n"
        "key,\"PRCG(4,20)\",RCG,kinematic,\"success, exp 5\",20,20,0.08,-0.03,0.19,,\n"
        "key,\"PRCG(4,20)\",RCG,kinematic,\"seeds solved, exp 3\",20,20,0.55,0.2,0.74,11/20,3/20\n")
    text = results_doc.render("compare learning_curves success, exps 2,3,5,6; success, exps 5,6;seeds solved, exp 3",
                              tmp_path)
    assert [line.split(" | ")[3] for line in text.splitlines()[2:]] == [
        "success, exps 2,3,5,6", "success, exps 5,6", "seeds solved, exp 3 (11/20 vs 3/20)"]


def test_a_plans_marker_says_how_many_runs_are_in_until_all_are(tmp_path):
    assert results_doc.render("claims", tmp_path).startswith("Waiting for the planned runs (PRCG(4,5) 0/22, ")
    assert results_doc.render("r_check", tmp_path) == r_check.markdown(tmp_path / "r_check")
    assert results_doc.render("replication", tmp_path).startswith("Waiting for the planned runs (0/20 exported)")


def test_unknown_marker_kind_raises():
    with pytest.raises(ValueError, match="a marker's kind must be final, compare, fidelity, headline, confirm, "
                                         "claims, r_check, replication, halfwidths, walltime, table or maze; got "
                                         "'plot x"):
        results_doc.render("plot x")


def test_a_table_marker_prints_its_csv_as_it_is(tmp_path):
    (tmp_path / "bench").mkdir()
    (tmp_path / "bench" / "arms.csv").write_text('task,arm,iqm\nHopper,ours,"1,234.5"\nHopper,sb3,980.0\n')
    assert results_doc.render("table bench/arms.csv", tmp_path) == (
        "| task | arm | iqm |\n|---|---|---|\n| Hopper | ours | 1,234.5 |\n| Hopper | sb3 | 980.0 |\n")
    (tmp_path / "bench" / "empty.csv").write_text("")
    with pytest.raises(ValueError, match="empty.csv is empty"):
        results_doc.render("table bench/empty.csv", tmp_path)


def test_halfwidths_list_only_comparisons_with_enough_seeds_and_their_paired_width(tmp_path):
    _learning_curves_file(tmp_path, "compare.csv",
        "task,a,b,fidelity,measure,seeds_a,seeds_b,iqm_diff,ci_low,ci_high,solved_a,paired_seeds,paired_low,"
        "paired_high\n"
        "key,\"PRCG(4,20)\",RCG,kinematic,\"success, exps 5,6\",20,20,0.2,0.08,0.3,,20,0.1,0.26\n"
        "key,\"PRCG(4,20)\",RCG,kinematic,exp 2,20,20,0.2,-0.1,0.5,7/20,,,\n"  # a trial row: no half-width
        "key,\"PRCG(4,20)\",RCG,kinematic,\"success, exp 5\",20,20,0.1,0.0,0.2,,20,0.05,0.15\n"  # one exp of it
        "key,\"PRCG(2,20)\",RCG,kinematic,\"success, exps 5,6\",5,20,0.1,-0.2,0.4,,,,\n")  # 5 seeds: not listed
    text = results_doc.render("halfwidths learning_curves", tmp_path)
    assert text.splitlines()[2:] == ["| key | PRCG(4,20) - RCG | kinematic | success, exps 5,6 | 20 / 20 | 0.11 | "
                                     "0.08 (20) |"]
    assert "(no comparison of learning_curves with 30 runs a side or more yet)" == \
        results_doc.render("halfwidths learning_curves 30", tmp_path)


def test_walltime_table_gives_each_method_and_the_training_hours_of_each_task(tmp_path):
    _learning_curves_file(tmp_path, "walltime.csv",
        "task,method,seeds,train_minutes_mean,train_minutes_median,train_hours_total,env_steps_mean\n"
        "key,RCG,20,6.0,5.0,2.0,411200.0\n"
        "key,\"PRCG(4,20)\",20,18.0,15.5,6.0,1644800.0\n"
        "door,RCG,5,2.3,2.2,0.19,411200.0\n")
    lines = results_doc.render("walltime learning_curves", tmp_path).splitlines()[2:]
    assert lines == ["| key | RCG | 20 | 5.0 | 2.00 | 411,200 |", "| key | PRCG(4,20) | 20 | 15.5 | 6.00 | 1,644,800 |",
                     "| key | **all** | 40 |  | **8.00** |  |", "| door | RCG | 5 | 2.2 | 0.19 | 411,200 |",
                     "| door | **all** | 5 |  | **0.19** |  |"]
    assert results_doc.render("walltime parameter_search", tmp_path) == "(no run times for parameter_search yet)"


@pytest.mark.parametrize("doc", results_doc.DOCS)
def test_every_marked_table_in_the_docs_is_the_one_the_committed_results_give(doc, tmp_path):
    copy = tmp_path / "doc.md"
    copy.write_text((ROOT / doc).read_text())
    results_doc.refresh(copy, ROOT / "results")
    assert copy.read_text() == (ROOT / doc).read_text(), f"{doc}: run python -m prcg_minimal.experiments.results_doc"


def test_a_maze_marker_gives_each_arms_rates_and_why_an_interval_is_missing(tmp_path):
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "arms.csv").write_text(
        "arm,label,runs,far,far_low,far_high,far_note,far_runs,uniform,uniform_low,uniform_high,uniform_note,"
        "uniform_runs,far_fixed_solved,far_fixed_low,far_fixed_high\n"
        "rcg,RCG,5,0.407,0.0,1.0,,0.00 1.00 0.22 0.00 1.00,1.0,,,no spread,1.00 1.00 1.00 1.00 1.00,2,0.1,0.8\n"
        "prcg,\"PRCG(4,20)\",3,0.5,,,exploratory,0.00 0.50 1.00,0.4,,,exploratory,0.30 0.40 0.50,1,0.1,0.8\n")
    assert results_doc.render("maze m", tmp_path).splitlines()[2:] == [
        "| RCG | 0.41 [0.00, 1.00] | 0.00 1.00 0.22 0.00 1.00 | 1.00 (every run) | 2/5 |",
        "| PRCG(4,20) | 0.50 (exploratory) | 0.00 0.50 1.00 | 0.40 (exploratory) | 1/3 |"]


def test_a_maze_comparison_gives_its_intervals_the_paired_one_and_why_one_is_missing(tmp_path):
    (tmp_path / "compare.csv").write_text(
        "a,b,score,runs_a,runs_b,iqm_diff,ci_low,ci_high,verdict,scores_a,scores_b,paired_diff,paired_low,paired_high\n"
        "RCG,PPO,far,10,10,0.345,-0.333,0.845,no difference detected,,,,,\n"
        "\"PRCG(4,20)\",RCG,uniform,10,10,-0.105,-0.255,0.045,no difference detected,,,-0.099,-0.219,0.017\n"
        "RCG,PPO,uniform,3,3,0.2,,,exploratory,,,,,\n")
    assert results_doc.maze_compare(tmp_path / "compare.csv").splitlines()[2:] == [
        "| RCG - PPO | far | +0.34 [-0.33, +0.84] | - | no difference detected |",
        "| PRCG(4,20) - RCG | uniform | -0.10 [-0.26, +0.04] | -0.10 [-0.22, +0.02] | no difference detected |",
        "| RCG - PPO | uniform | +0.20 (exploratory) | - | exploratory |"]


def test_a_maze_interval_whose_bounds_round_equal_prints_more_digits(tmp_path):
    (tmp_path / "compare.csv").write_text(
        "a,b,score,runs_a,runs_b,iqm_diff,ci_low,ci_high,verdict,scores_a,scores_b,paired_diff,paired_low,paired_high\n"
        "RCG,PPO,far,10,10,0.002,0.001,0.004,ahead,,,,,\n")
    assert results_doc.maze_compare(tmp_path / "compare.csv").splitlines()[2] == \
        "| RCG - PPO | far | +0.00 [+0.0010, +0.0040] | - | ahead |"
