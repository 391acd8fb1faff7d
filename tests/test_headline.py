"""The headline family: nine comparisons, Holm over their bootstrap p-values, words from the adjusted p."""
import pytest

from prcg_minimal.experiments import csvio, headline, stats


@pytest.mark.parametrize("p_adj, lo, hi, word", [
    (0.01, 0.05, 0.30, "ahead"), (0.01, -0.30, -0.05, "behind"),
    (0.09, 0.01, 0.30, "no difference detected"),   # the raw interval excludes zero, Holm does not reject
    (0.40, -0.04, 0.04, "level"), (0.40, -0.10, 0.20, "no difference detected")])
def test_holm_word(p_adj, lo, hi, word):
    assert headline.holm_word(p_adj, lo, hi, 10, 10) == word


def _compare(tmp_path, p_values):
    rows = []
    for (task, a, b), p in zip(headline.family(), p_values):
        rows.append({"task": task, "a": a, "b": b, "fidelity": headline.FIDELITY[task],
                     "measure": headline.MEASURE[task], "seeds_a": 10, "seeds_b": 10, "iqm_diff": 0.1,
                     "ci_low": 0.01, "ci_high": 0.2, "verdict": "ahead", "p_boot": p})
    rows.append({**rows[0], "fidelity": "physics", "p_boot": 0.0001})  # another fidelity: not in the family
    csvio.write_rows(tmp_path / "learning_curves" / "compare.csv", rows)


def test_the_family_is_nine_rows_holm_adjusted(tmp_path):
    p = [0.001, 0.002, 0.003, 0.006, 0.04, 0.2, 0.3, 0.5, 0.9]
    _compare(tmp_path, p)
    out = headline.rows(tmp_path)
    assert len(out) == 9 and [r["p_holm"] for r in out] == pytest.approx(stats.holm(p))
    # 0.001 * 9, 0.002 * 8, 0.003 * 7, 0.006 * 6 reject; 0.04 * 5 = 0.2 does not, though its interval excludes zero
    assert [r["holm_verdict"] for r in out] == ["ahead"] * 4 + ["no difference detected"] * 5
    assert "| key | PRCG(4,20) - RCG | kinematic | success, exps 5,6 | 10 / 10 |" in headline.markdown(tmp_path)
    assert headline.markdown(tmp_path).splitlines()[2].endswith("| ahead | - |")


def test_a_table_without_p_values_asks_for_a_re_run(tmp_path):
    _compare(tmp_path, [""] * 9)
    with pytest.raises(ValueError, match="has no p_boot column; re-run `reproduce learning_curves --no-train`"):
        headline.rows(tmp_path)
