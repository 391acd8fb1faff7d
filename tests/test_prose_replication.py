"""The verdicts of the replication on the one path (experiments/replication.py) and of the R check
(experiments/r_check.py) quote their analyses: every three-decimal number, interval and four-decimal p-value in the
texts that state them must be one the analysis gives; the replication calls each arm and measure by its row's words
("differs" or "no difference detected"); the R check's "N of M learners" are its rows' counts.

The texts: docs/results.md's paragraph on the replication (from its question to the run times) and its paragraph on
the R check (to "What this says"), and for the R check also notebook 04's cells that read it."""
import json
import re

import pytest
from test_prose_confirm import INTERVAL, unquoted
from test_prose_numbers import ROOT

from prcg_minimal.experiments import r_check, replication

ARM = {"RCG": re.compile(r"(?<![\w(])RCG(?![\w(-]| best)"), "PRCG(4,20)": re.compile(r"PRCG\(4,20\)")}
MEASURE = {"rate": re.compile(r"\brates?\b|Experiments 5"), "exp3": re.compile(r"Experiment 3\b")}
NOT_DIFFERS = re.compile(r"\b(?:not|never|nor) (?:differ|differs)\b")
LEARNERS = re.compile(r"\b(\d+) of (\d+) learners\b")


def texts(root=ROOT) -> dict:
    """{name: text}: results.md's replication paragraph, its R check paragraph, notebook 04's R check cells."""
    md = (root / "docs" / "results.md").read_text()
    start = md.index("**Does the one path train what the pinned fast path trained?**")
    out = {"replication": md[start: md.index("**Run times of the figure runs**", start)]}
    start = md.index("**What carries R")
    out["r_check"] = md[start: md.index("### What this says", start)]
    cells = json.loads((root / "notebooks" / "04_prcg_initial_positions.ipynb").read_text())["cells"]
    out["r_check, notebook 04"] = "\n\n".join("".join(c["source"]) for c in cells
                                               if c["cell_type"] == "markdown" and "lambda 0" in "".join(c["source"]))
    return out


def _word(row: dict) -> str:
    return "differs" if row["words"] == "differs" else "no difference detected"


def replication_allowed(res: dict) -> dict:
    rows = res["rows"]
    return {"intervals": {f"{r['diff']:+.3f} [{r['ci_low']:+.3f}, {r['ci_high']:+.3f}]" for r in rows},
            "three": {f"{r[k]:.3f}" for r in rows for k in ("one_path", "pinned")}
            | {f"{r[k]:+.3f}" for r in rows for k in ("diff", "ci_low", "ci_high")},
            "four": {f"{r[k]:.4f}" for r in rows for k in ("p", "p_holm")}, "pairs": set(), "power": set()}


def replication_wrong(text: str, res: dict) -> list:
    """Unquoted numbers, and sentences calling an arm and measure by another word than its row's."""
    text = re.sub(r"<!-- report: replication -->.*?<!-- /report -->", " ", text, flags=re.S)
    bad = unquoted(" ".join(text.split()), replication_allowed(res))
    for chunk in re.split(r"(?<=\.) |; ", " ".join(text.split())):
        arms = [a for a, rx in ARM.items() if rx.search(chunk)] or list(ARM)
        measures = [m for m, rx in MEASURE.items() if rx.search(chunk)] or list(MEASURE)
        want = {_word(r) for r in res["rows"] if r["arm"] in arms and r["measure"] in measures}
        rest = NOT_DIFFERS.sub(" ", chunk)
        used = {w for w, rx in (("differs", r"\bdiffers?\b"), ("no difference detected", r"\bno difference detected\b"))
                if re.search(rx, rest)}
        if used and not used <= want:
            bad.append(f"{'/'.join(arms)} {'/'.join(measures)} called {sorted(used)}, the rows say {sorted(want)}: "
                       f"{chunk[:80]!r}")
    return bad


def r_check_allowed(res: dict) -> dict:
    d = res["diffs"].values()
    return {"intervals": {f"{x['diff']:+.3f} [{x['ci_low']:+.3f}, {x['ci_high']:+.3f}]" for x in d},
            "three": {f"{r[k]:.3f}" for r in res["rows"] for k in ("share_lam0", "share_ppo_lam")}
            | {f"{x[k]:+.3f}" for x in d for k in ("diff", "ci_low", "ci_high")},
            "four": set(), "pairs": set(), "power": set(),
            "learners": {(str(r["grew"]), str(r["learners"])) for r in res["rows"]}}


def r_check_wrong(text: str, res: dict) -> list:
    text = re.sub(r"<!-- report: r_check -->.*?<!-- /report -->", " ", text, flags=re.S)
    ok, t = r_check_allowed(res), " ".join(text.split())
    return unquoted(t, ok) + [f"learners {m.group(0)!r}" for m in LEARNERS.finditer(t)
                              if m.groups() not in ok["learners"]]


def test_the_replication_verdict_quotes_the_analysis():
    res = replication.analyse(ROOT / replication.ROOT, ROOT / replication.REFERENCE_ROOT)
    text = texts()["replication"]
    if not res["complete"]:
        assert not INTERVAL.search(" ".join(text.split()))  # nothing quoted before all runs are in
        pytest.skip(f"the replication's runs are not all in: {res['in']} of {res['of']}")
    assert replication_wrong(text, res) == []
    assert re.search(r"no difference detected|differs", re.sub(r"<!--.*?-->", " ", text, flags=re.S))


def test_the_r_check_verdict_quotes_the_analysis():
    res = r_check.analyse(ROOT / r_check.ROOT)
    found = texts()
    if not res["complete"]:
        for name in ("r_check", "r_check, notebook 04"):
            assert not INTERVAL.search(" ".join(found[name].split())) and not LEARNERS.search(found[name]), name
        pytest.skip(f"the R check's runs are not all in: {res['in']} of {res['of']}")
    bad = {name: r_check_wrong(found[name], res) for name in ("r_check", "r_check, notebook 04")}
    assert not any(bad.values()), bad


def _rep(arm, measure, one, pinned, d, lo, hi, p, p_holm, words):
    return {"arm": arm, "measure": measure, "one_path": one, "pinned": pinned, "diff": d, "ci_low": lo,
            "ci_high": hi, "p": p, "p_holm": p_holm, "words": words}


ND = "no difference detected (differences outside [{:+.3f}, {:+.3f}] are excluded)"
REP = {"complete": True, "rows": [
    _rep("RCG", "rate", 0.210, 0.230, -0.020, -0.150, 0.110, 0.7500, 1.0000, ND.format(-0.150, 0.110)),
    _rep("RCG", "exp3", 0.100, 0.000, 0.100, 0.000, 0.300, 0.5000, 1.0000, ND.format(0.0, 0.3)),
    _rep("PRCG(4,20)", "rate", 0.250, 0.340, -0.090, -0.140, -0.040, 0.0020, 0.0080, "differs"),
    _rep("PRCG(4,20)", "exp3", 0.600, 0.700, -0.100, -0.400, 0.200, 0.7500, 1.0000, ND.format(-0.4, 0.2))]}
REP_PROSE = ("RCG's rate: no difference detected, -0.020 [-0.150, +0.110], p 0.7500; its Experiment 3 solved 0.100 "
             "against 0.000. PRCG(4,20)'s rate differs: 0.250 against 0.340, -0.090 [-0.140, -0.040], Holm 0.0080, a "
             "bug to find. PRCG(4,20) on Experiment 3: no difference detected. The RCG runs do not differ.")


def test_the_fake_replication_prose_reads_clean():
    assert replication_wrong(REP_PROSE, REP) == []


@pytest.mark.parametrize("old, new", [
    ("-0.020 [-0.150, +0.110]", "-0.020 [-0.150, +0.010]"),                       # a bound
    ("0.250 against 0.340", "0.250 against 0.330"),                               # a mean
    ("Holm 0.0080", "Holm 0.0800"),                                               # a p-value
    ("PRCG(4,20)'s rate differs", "PRCG(4,20)'s rate: no difference detected"),   # a detected difference hidden
    ("RCG's rate: no difference detected", "RCG's rate differs"),                 # one invented
    ("The RCG runs do not differ", "The RCG runs differ"),                        # a negation dropped
])
def test_each_edit_of_the_replication_prose_is_caught(old, new):
    assert old in REP_PROSE
    assert replication_wrong(REP_PROSE.replace(old, new), REP)


RC = {"complete": True,
      "rows": [{"band": "lam0", "arm": "PRCG(4,20)", "grew": 0, "learners": 20, "share_lam0": 0.012,
                "share_ppo_lam": 0.031},
               {"band": "lam0", "arm": "RCG best-of-4", "grew": 2, "learners": 20, "share_lam0": 0.009,
                "share_ppo_lam": 0.028},
               {"band": "lam0wide", "arm": "PRCG(4,20)", "grew": 20, "learners": 20, "share_lam0": 0.410,
                "share_ppo_lam": 0.380},
               {"band": "lam0wide", "arm": "RCG best-of-4", "grew": 20, "learners": 20, "share_lam0": 0.400,
                "share_ppo_lam": 0.390}],
      "diffs": {"lam0wide": {"diff": 0.021, "ci_low": -0.060, "ci_high": 0.090}}}
RC_PROSE = ("At the paper's band 0 of 20 learners grew a pool for PRCG(4,20) and 2 of 20 learners for best-of-4; "
            "0.012 of the candidates lay in the band at lambda 0 against 0.031 at PPO's lambda. At (0.1, 0.9) every "
            "pool grew, and the rate difference was +0.021 [-0.060, +0.090] (exploratory).")


def test_the_fake_r_check_prose_reads_clean():
    assert r_check_wrong(RC_PROSE, RC) == []


@pytest.mark.parametrize("old, new", [
    ("0 of 20 learners", "1 of 20 learners"),                                     # a count
    ("0.012 of the candidates", "0.021 of the candidates"),                       # a share
    ("+0.021 [-0.060, +0.090]", "+0.021 [-0.060, +0.080]"),                       # a bound
])
def test_each_edit_of_the_r_check_prose_is_caught(old, new):
    assert old in RC_PROSE
    assert r_check_wrong(RC_PROSE.replace(old, new), RC)
