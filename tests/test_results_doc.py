"""docs/results.md's generated tables: markers are refreshed in place, the prose around them is kept."""
from __future__ import annotations

import pytest

from prcg_minimal.experiments import results_doc


def test_refresh_replaces_only_marked_blocks(tmp_path):
    fig = tmp_path / "results" / "learning_curves"
    fig.mkdir(parents=True)
    (fig / "compare.csv").write_text(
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


def test_unknown_marker_kind_raises():
    with pytest.raises(ValueError, match="a marker's kind must be final, compare or fidelity; got 'plot x'"):
        results_doc.render("plot x")
