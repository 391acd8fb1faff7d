"""The plan for Q3 and K on key (design.md 5c): its refusal to look early, its families and words on made-up runs,
its power table against design.md, its inputs recomputed from the fresh seeds, and the check that every one of its
runs was trained at the pinned commit after the plan was committed."""
import datetime
import json

import numpy as np
import pytest

from prcg_minimal.experiments import claims, confirm, csvio, stats

ROOT = claims.Path(__file__).resolve().parents[1]


def _fake_run(root, name, seed, exp3, rate, curve):
    d = root / "runs" / name
    d.mkdir(parents=True)
    csvio.write_rows(d / "final.csv", [{"fidelity": "kinematic", "selected": "True", "seed": seed, "exp3": exp3,
                                        "exp5": rate, "exp6": rate}])
    csvio.write_rows(d / "curves.csv", [{"iteration": 10 * (i + 1), "exp6_rep": c} for i, c in enumerate(curve)])


def _fill(tmp_path, skip=None, shift=None):
    """Every arm of the plan under tmp_path/new and tmp_path/ref; shift: {arm: (rate shift, drawdown curve)}."""
    rng = np.random.default_rng(1)
    for arm, (prefix, seeds, where) in claims.ARMS.items():
        for s in seeds:
            name = f"{prefix}_s{s}"
            if name == skip:
                continue
            d_rate, curve = (shift or {}).get(arm, (0.0, [0.1, 0.3, 0.3]))
            _fake_run(tmp_path / ("new" if where == "new" else "ref"), name, s, float(s % 3 == 0),
                      0.30 + d_rate + 0.05 * rng.standard_normal(), curve)


def test_nothing_is_tested_before_every_planned_run_is_in(tmp_path):
    _fill(tmp_path, skip=claims.planned_names()[-1])
    res = claims.analyse(tmp_path / "new", tmp_path / "ref")
    assert res["complete"] is False and res["in"]["RCG(4)-ci"] == 10 and res["in"]["PRCG(4,5)"] == 22
    assert [arm for arm in claims.ARMS if res["in"][arm] < res["of"][arm]] == ["PRCG(4,50)"]
    assert claims.markdown(tmp_path / "new", tmp_path / "ref").startswith("Waiting for the planned runs")


def test_the_plan_has_96_new_runs_on_seeds_no_key_arm_used():
    names = claims.planned_names()
    assert len(names) == len(set(names)) == 3 * 22 + 3 * 10
    assert min(int(n.rsplit("_s", 1)[1]) for n in names) == 60 > max(confirm.SEEDS)
    with pytest.raises(ValueError, match="is not a run of design.md 5c"):
        claims.import_run(ROOT / "x" / "key_prcg-m4-K20_it200_s60", ROOT)  # K = 20 is a reference, not retrained


def test_families_are_holm_adjusted_and_worded_by_the_plan(tmp_path):
    # K = 5 far behind with a falling curve; PRCG(4,20)-ci level; everything else like the references
    _fill(tmp_path, shift={"PRCG(4,5)": (-0.2, [0.5, 0.1, 0.1]), "RCG(4)-ci": (0.0, [0.1, 0.3, 0.3])})
    res = claims.analyse(tmp_path / "new", tmp_path / "ref")
    k = {r["hypothesis"]: r for r in res["families"]["K"]["rows"]}
    assert res["families"]["K"]["level"] == pytest.approx(1 - 0.05 / 7)
    assert [r["p_holm"] for r in k.values()] == pytest.approx(stats.holm([r["p"] for r in k.values()]))
    assert k["K1"]["called"] == k["K4"]["called"] == "behind"
    assert k["K7"]["called"] == "less steady" and k["K7"]["diff"] == pytest.approx(0.8 / 3)
    assert k["K2"]["called"] == "level"  # like the reference: the 99.3% interval within +/-0.10
    q3 = {r["hypothesis"]: r for r in res["families"]["Q3"]["rows"]}
    assert q3["Q3a"]["called"] == "level" and q3["Q3a"]["diff"] == 0.0  # identical curves: drawdown difference 0
    explore = {(r["measure"], r["a"], r["b"]): r for r in res["exploratory"]}
    assert len(explore) == len(claims.EXPLORATORY)
    e3 = explore[("exp 3 seeds solved", "PRCG(4,5)", "PRCG(4,20)")]
    solved = sum(s % 3 == 0 for s in claims.K_SEEDS), sum(s % 3 == 0 for s in confirm.SEEDS)
    assert (e3["a_value"], e3["b_value"]) == (f"{solved[0]}/22", f"{solved[1]}/40")
    md = claims.markdown(tmp_path / "new", tmp_path / "ref")
    assert "| K7 | drawdown, exp 6 curve | PRCG(4,5) - PRCG(4,20) |" in md and "exploratory: " in md


@pytest.mark.parametrize("measure,p,lo,hi,word", [
    ("rate", 0.01, 0.05, 0.20, "ahead"), ("rate", 0.01, -0.20, -0.05, "behind"),
    ("drawdown", 0.01, 0.01, 0.05, "less steady"), ("drawdown", 0.01, -0.05, -0.01, "steadier"),
    ("rate", 0.2, -0.09, 0.10, "level"), ("rate", 0.2, -0.11, 0.05, "not decided at this power"),
    ("drawdown", 0.2, -0.03, 0.03, "level"), ("drawdown", 0.2, -0.01, 0.031, "not decided at this power")])
def test_called_words_each_outcome(measure, p, lo, hi, word):
    assert claims.called(measure, p, lo, hi) == word


def test_the_power_table_in_design_md_is_the_modules():
    text = (ROOT / "docs" / "design.md").read_text()
    for fam, size, counts in (("K", 7, (20, 22, 24)), ("Q3", 2, (8, 10))):
        for n in counts:
            p = claims.power_row(n, size)
            row = (f"| {fam} ({size}, {0.05 / size:.4f}".rstrip("0") + f") | {n} | {p['rate vs K = 20']:.2f} / "
                   f"{p['rate vs no swap']:.2f} | {p['exp6']:.2f} | {p['drawdown'][0]:.2f} / {p['drawdown'][1]:.2f} | "
                   f"{p['exp3'][0]:.2f} / {p['exp3'][1]:.2f} |")
            assert row in text, row
    # the counts chosen: the smallest listed that give the confirmatory measures CONFIRMATORY_POWER
    # (the plan reads powers at the two decimals it prints: K4-K6's 0.797 is its 0.80)
    chosen = claims.power_row(len(claims.K_SEEDS), 7)
    assert round(min(chosen["rate vs K = 20"], chosen["rate vs no swap"], chosen["drawdown"][0]), 2) >= \
        claims.CONFIRMATORY_POWER
    assert claims.power_row(20, 7)["rate vs no swap"] < claims.CONFIRMATORY_POWER
    assert claims.power_row(len(claims.Q3_SEEDS), 2)["drawdown"][1] >= claims.CONFIRMATORY_POWER
    assert claims.power_row(len(claims.Q3_SEEDS), 2)["exp6"] < claims.CONFIRMATORY_POWER  # hence exploratory


def test_the_unequal_arm_powers_match_closed_forms():
    # se = sqrt(0.1^2 / 4 + 0.2^2 / 16) = 0.0707: a difference of se * (1.959964 + 1) has power Phi(1) + Phi(-4.92)
    se = (0.1 ** 2 / 4 + 0.2 ** 2 / 16) ** 0.5
    assert confirm.mean_power(se * 2.959964, 0.1, 4, 0.2, 16, 0.05) == pytest.approx(0.841345, abs=1e-5)
    assert confirm.fisher_power(0.9, 1, 0.1, 30, 0.05) < confirm.fisher_power(0.9, 10, 0.1, 30, 0.05)  # more runs
    assert 0 < confirm.fisher_power(0.4, 12, 0.4, 40, 0.05) <= 0.05  # equal rates: at most the test's size


def test_the_fresh_seeds_give_the_numbers_the_plan_was_made_from():
    sc = claims.scores(ROOT / claims.ROOT, ROOT / claims.REFERENCE_ROOT)
    ref = [sc[arm] for arm in ("PRCG(4,20)", "RCG best-of-4")]
    assert [len(v) for v in ref] == [40, 40]
    for measure, sds in claims.FRESH_SDS.items():
        assert tuple(round(float(np.std([x[measure] for x in v.values()], ddof=1)), 3) for v in ref) == sds
    assert tuple(f"{int(sum(x['exp3'] for x in v.values()))}/40" for v in ref) == claims.FRESH_SOLVED
    assert claims.POWER_AT["exp3"][0][0] == 13 / 40


def _plan_commit_date() -> datetime.datetime:
    return confirm.plan_commit_date(ROOT, claims.PLAN_HEADING)


def test_every_planned_run_started_after_the_plan_was_committed():
    plan = _plan_commit_date()
    assert claims.PLAN_HEADING in (ROOT / "docs" / "design.md").read_text()
    for path in sorted((ROOT / claims.ROOT / "runs").glob("*/provenance.json")):
        prov = json.loads(path.read_text())
        assert path.parent.name in claims.planned_names(), path.parent.name
        assert all(c["commit"] == confirm.PINNED_COMMIT and not c["dirty"] for c in prov["trained_at"])
        assert datetime.datetime.fromisoformat(prov["started_at"]) > plan, (path.parent.name, prov["started_at"])


def test_the_plans_figure_draws_every_hypothesis_and_the_exploratory_rows_of_its_arms(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.collections import PolyCollection

    from prcg_minimal.experiments import plots

    _fill(tmp_path)
    res = claims.analyse(tmp_path / "new", tmp_path / "ref")
    fig = plots.plan_figure(res, ("K",), claims.K_ARMS, "K on key")
    family, explore = fig.axes
    assert len(family.get_yticklabels()) == 7 and family.get_yticklabels()[0].get_text().startswith("K1 ")
    assert len(explore.get_yticklabels()) == sum(r["a"] in claims.K_ARMS for r in res["exploratory"]) == 8
    # each hypothesis's band of "level": +/-0.10 for the six rates, +/-0.03 for K7's drawdown; none where no test
    def bands(ax):
        return sorted(round(float(np.ptp(c.get_paths()[0].vertices[:, 0])), 6) for c in ax.collections
                      if isinstance(c, PolyCollection))

    assert bands(family) == [0.06] + [0.2] * 6 and bands(explore) == []
    fig = plots.plan_figure(res, ("Q3",), claims.Q3_ARMS, "Q3 on key")
    assert [len(ax.get_yticklabels()) for ax in fig.axes] == [2, 10]


def test_the_papers_claims_are_read_off_the_rows_by_the_plans_rule(tmp_path):
    # K = 5 behind and less steady; K = 10, 50 and both common-pool strategies like the references
    _fill(tmp_path, shift={"PRCG(4,5)": (-0.2, [0.5, 0.1, 0.1])})
    read = claims.paper_claims(claims.analyse(tmp_path / "new", tmp_path / "ref"))
    assert read["K = 20 best"][0] == ["PRCG(4,5)"]  # holds against K = 5 only
    assert read["K = 20 best"][1].startswith("K1 PRCG(4,5) - PRCG(4,20): behind; K2 PRCG(4,10) - PRCG(4,20): ")
    assert read["K = 5 unstable"] == (["PRCG(4,5)"], "K7 PRCG(4,5) - PRCG(4,20): less steady")
    assert read["a common pool is less stable"][0] == []  # holds for neither strategy
    md = claims.markdown(tmp_path / "new", tmp_path / "ref")
    assert ('The paper\'s claim "K = 5 unstable": holds (K7 PRCG(4,5) - PRCG(4,20): less steady).' in md
            and 'The paper\'s claim "K = 20 best": holds against PRCG(4,5) (K1 PRCG(4,5) - PRCG(4,20): behind;' in md
            and 'The paper\'s claim "a common pool is less stable": not shown (Q3a ' in md)
    assert "K = 20 best" not in claims.markdown(tmp_path / "new", tmp_path / "ref", families=("Q3",))
    steady = tmp_path / "steady"
    _fill(steady, shift={"PRCG(4,20)-ci": (0.0, [0.6, 0.1, 0.1])})  # a common pool with a falling curve
    read = claims.paper_claims(claims.analyse(steady / "new", steady / "ref"))
    assert read["a common pool is less stable"][0] == ["PRCG(4,20)-ci"] and read["K = 5 unstable"][0] == []
