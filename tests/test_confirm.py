"""The confirmatory replication (design.md 5b): its tests against closed-form answers, its refusal to look early,
and the check that every one of its runs started after the plan was committed."""
import datetime
import json

import numpy as np
import pytest

from prcg_minimal.experiments import confirm, csvio, stats

ROOT = confirm.Path(__file__).resolve().parents[1]


def test_fisher_exact_matches_closed_form_tables():
    # the lady tasting tea: 3 of 4 cups right each way, two-sided p = (1 + 16 + 16 + 1) / 70
    assert confirm.fisher_exact(3, 4, 1, 4) == pytest.approx(34 / 70)
    # [[1, 9], [11, 3]]: the tables at least as extreme are x in {0, 1} and {9, 10} of C(24, 12) labellings
    from math import comb
    tail = sum(comb(10, x) * comb(14, 12 - x) for x in (0, 1, 9, 10)) / comb(24, 12)
    assert confirm.fisher_exact(1, 10, 11, 14) == pytest.approx(tail)
    assert confirm.fisher_exact(5, 10, 5, 10) == pytest.approx(1.0)
    assert confirm.fisher_exact(14, 20, 6, 20) == pytest.approx(confirm.fisher_exact(6, 20, 14, 20))


def test_permutation_p_matches_the_exact_count():
    # a = [1, 2, 3], b = [4, 5, 6]: of the C(6, 3) = 20 labellings only this one and its mirror reach |3|
    p = confirm.permutation_p([1, 2, 3], [4, 5, 6], n_perm=40_000)
    assert p == pytest.approx(0.1, abs=0.01)
    assert confirm.permutation_p([0.3] * 5, [0.3] * 5, n_perm=1000) == 1.0


def test_bootstrap_interval_holds_the_difference_and_widens_with_level():
    rng = np.random.default_rng(1)
    a, b = rng.normal(0.4, 0.1, 40), rng.normal(0.3, 0.1, 40)
    lo95, hi95 = confirm.boot_mean_diff(a, b, 0.95)
    lo99, hi99 = confirm.boot_mean_diff(a, b, 0.99)
    assert lo99 < lo95 < a.mean() - b.mean() < hi95 < hi99


@pytest.mark.parametrize("p, lo, hi, band, word", [
    (0.01, 0.1, 0.5, None, "confirmed: ahead"), (0.01, -0.5, -0.1, None, "reversed"),
    (0.2, -0.3, 0.4, None, "not confirmed at this power"), (0.2, -0.04, 0.04, 0.05, "level"),
    (0.2, -0.04, 0.04, None, "not confirmed at this power"), (0.05, 0.1, 0.5, None, "not confirmed at this power")])
def test_called_words_each_outcome(p, lo, hi, band, word):
    assert confirm.called(p, lo, hi, band) == word


def _fake_run(root, name, seed, exp3, rate):
    d = root / "runs" / name
    d.mkdir(parents=True)
    csvio.write_rows(d / "final.csv", [{"fidelity": "kinematic", "selected": "True", "seed": seed, "exp3": exp3,
                                        "exp5": rate, "exp6": rate}])


def test_nothing_is_tested_before_every_planned_run_is_in(tmp_path):
    for s in confirm.SEEDS[:-1]:
        for prefix in confirm.ARMS.values():
            _fake_run(tmp_path, f"{prefix}_s{s}", s, 1.0, 0.5)
    res = confirm.analyse(tmp_path)
    assert res == {"complete": False, "in": {arm: len(confirm.SEEDS) - 1 for arm in confirm.ARMS},
                   "of": len(confirm.SEEDS)}
    assert confirm.markdown(tmp_path).startswith("Waiting for the planned runs")


def test_a_complete_family_is_tested_and_holm_adjusted(tmp_path):
    rng = np.random.default_rng(0)
    (pa, a), (pb, b) = confirm.ARMS.items()
    for s in confirm.SEEDS:
        _fake_run(tmp_path, f"{a}_s{s}", s, float(s % 10 < 7), 0.40 + 0.05 * rng.standard_normal())
        _fake_run(tmp_path, f"{b}_s{s}", s, float(s % 10 < 3), 0.30 + 0.05 * rng.standard_normal())
    res = confirm.analyse(tmp_path)
    h1, h2 = res["rows"]
    assert (h1["a_value"], h1["b_value"]) == ("28/40", "12/40")
    assert h1["p"] == pytest.approx(confirm.fisher_exact(28, 40, 12, 40))
    assert [h1["p_holm"], h2["p_holm"]] == pytest.approx(stats.holm([h1["p"], h2["p"]]))
    assert h1["called"] == h2["called"] == "confirmed: ahead"
    assert h2["ci_low"] < h2["diff"] < h2["ci_high"]
    assert confirm.analyse(tmp_path, tmp_path)["blocks"] is None  # no seeds 0-19 there: nothing is made up
    # the blocks apart, never pooled: 20 earlier runs that solve Experiment 3 on every seed in both arms
    for s in confirm.EARLIER_SEEDS:
        for prefix in (a, b):
            _fake_run(tmp_path / "earlier", f"{prefix}_s{s}", s, 1.0, 0.5)
    bl = confirm.analyse(tmp_path, tmp_path / "earlier")["blocks"]
    assert bl["n"] == (20, 40) and "pooled" not in confirm.analyse(tmp_path, tmp_path / "earlier")
    arm_a, arm_b = confirm.ARMS
    assert bl[arm_a]["H1"] == ("20/20", "28/40", pytest.approx(confirm.fisher_exact(20, 20, 28, 40)))
    assert bl[arm_b]["H1"][:2] == ("20/20", "12/40") and bl[arm_b]["H2"][0] == "0.500"
    md = confirm.markdown(tmp_path, tmp_path / "earlier")
    assert "| H1 | exp 3 seeds solved | 28/40 | 12/40 |" in md
    assert "- PRCG(4,20): exp 3 seeds solved 20/20 (seeds 0-19) against 28/40 (seeds 20-59), Fisher p" in md
    assert "60" not in md.split("never pooled")[1]  # no count over all 60 seeds
    assert ("Power of H1 at alpha 0.025 (Holm's first step), 40 seeds a side: 0.91 at 0.70 vs 0.30; 0.29 at 0.60 "
            "vs 0.40.") in md


def test_h1_power_is_exact():
    # one seed a side: every table has p = 1 (the two tables of one success are equally likely), so no rejection
    assert confirm.h1_power(0.9, 0.1, 1, 0.05) == 0.0
    # equal rates: the power is the test's size, at most alpha (Fisher's test is conservative)
    assert 0 < confirm.h1_power(0.5, 0.5, 20, 0.05) <= 0.05
    # the plan's table (design.md 5b), by enumeration
    assert [round(confirm.h1_power(0.7, 0.3, n, 0.025), 2) for n in (20, 30, 40)] == [0.54, 0.76, 0.91]
    assert round(confirm.h1_power(0.6, 0.4, 40, 0.025), 2) == 0.29


def test_h2_power_in_closed_form():
    assert confirm.h2_power(0.0, 0.1, 0.1, 10, 0.05) == pytest.approx(0.05)
    # se = sqrt(2 * 0.1^2 / 8) = 0.05, so diff 0.05 * (1.959964 + 1) gives power Phi(1) + Phi(-4.92)
    assert confirm.h2_power(0.05 * 2.959964, 0.1, 0.1, 8, 0.05) == pytest.approx(0.841345, abs=1e-5)
    assert confirm.h2_power(-0.1, 0.09, 0.08, 40, 0.025) == confirm.h2_power(0.1, 0.09, 0.08, 40, 0.025)


def test_the_earlier_seeds_give_the_numbers_the_plan_was_made_from():
    """design.md 5b's inputs: seeds 0-19 solve Experiment 3 on 14/20 against 6/20 seeds, and their H2 scores have the
    per-run sds, IQM difference and mean difference that the power analysis assumes."""
    sc = confirm.scores(ROOT / "results", confirm.EARLIER_SEEDS)
    (a, va), (b, vb) = sc.items()
    assert len(va) == len(vb) == 20
    assert sum(x[0] for x in va.values()) == 14 and sum(x[0] for x in vb.values()) == 6
    sds = [round(float(np.std([x[1] for x in v.values()], ddof=1)), 2) for v in (va, vb)]
    assert tuple(sds) == confirm.H2_SDS
    assert confirm.POWER_AT["H1"][0] == (14 / 20, 6 / 20)
    h2a, h2b = (np.array([x[1] for x in v.values()]) for v in (va, vb))
    assert (round(float(stats.iqm(h2a) - stats.iqm(h2b)), 2), round(float(h2a.mean() - h2b.mean()), 3)) == \
        confirm.POWER_AT["H2"]


def test_import_refuses_runs_outside_the_plan_or_the_pinned_commit(tmp_path):
    with pytest.raises(ValueError, match="not a run of the confirmatory plan"):
        confirm.import_run(tmp_path / "key_prcg-m4-K20_it200_s3", tmp_path)
    src = tmp_path / "export" / "key_prcg-m4-K20_it200_s20"
    src.mkdir(parents=True)
    (src / "provenance.json").write_text(json.dumps({"source": "recorded", "trained_at": [
        {"commit": confirm.PINNED_COMMIT, "dirty": True, "iteration": 0}]}))
    with pytest.raises(ValueError, match="not at the clean pinned commit 8ba9314"):
        confirm.import_run(src, tmp_path, tmp_path / "dest")


def test_import_stamps_the_run_folders_start(tmp_path):
    src, run = tmp_path / "export" / "key_rcg-best-m4_it200_s21", tmp_path / "run"
    src.mkdir(parents=True)
    run.mkdir()
    (src / "provenance.json").write_text(json.dumps({"source": "recorded", "trained_at": [
        {"commit": confirm.PINNED_COMMIT, "dirty": False, "iteration": 0}]}))
    (run / "run.json").write_text("{}")
    dest = confirm.import_run(src, run, tmp_path / "dest")
    stamp = json.loads((dest / "provenance.json").read_text())["started_at"]
    assert abs(datetime.datetime.fromisoformat(stamp).timestamp() - (run / "run.json").stat().st_mtime) < 1.0


def _plan_commit_date() -> datetime.datetime:
    return confirm.plan_commit_date(ROOT, confirm.PLAN_HEADING)


def test_every_confirmatory_run_started_after_the_plan_was_committed():
    plan = _plan_commit_date()
    assert confirm.PLAN_HEADING in (ROOT / "docs" / "design.md").read_text()
    runs = sorted((ROOT / confirm.ROOT / "runs").glob("*/provenance.json"))
    for path in runs:
        prov = json.loads(path.read_text())
        assert path.parent.name in confirm.planned_names(), path.parent.name
        assert all(c["commit"] == confirm.PINNED_COMMIT and not c["dirty"] for c in prov["trained_at"])
        assert datetime.datetime.fromisoformat(prov["started_at"]) > plan, (path.parent.name, prov["started_at"])
