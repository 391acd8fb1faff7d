"""The verdicts on K and the training strategies quote the plan's analysis (experiments/claims.py): each difference
with its interval, each mean, "k/n against k/n" count, p-value and power in the texts that state them must be a
number claims.analyse gives; each hypothesis (K1-K7, Q3a, Q3b) is called by its row's word (design.md 5c); and each
of the paper's claims is said to hold, or not, as claims.paper_claims reads it off the rows.

The texts: docs/results.md's section on the plan (the hand-written lines around its generated block), the verdict
cells of notebooks 06 and 07, and README's line on what the paper's claims came to. The plan's numbers are printed
with three decimals (differences, intervals, means) or four (p-values); the exploratory 3-seed search's two-decimal
point estimates in the same notebooks are not read here."""
import json
import re

import pytest
from test_prose_confirm import INTERVAL, POWER, unquoted
from test_prose_numbers import ROOT

from prcg_minimal.experiments import claims

HYPOTHESES = tuple(h for rows in claims.FAMILIES.values() for h, *_ in rows)
WORDS = ("not decided at this power", "less steady", "steadier", "ahead", "behind", "level")
NEGATED = re.compile(r"\bnot (?:called |be called )?(?:level|ahead|behind|less steady|steadier)\b")
CLAIM = re.compile(r"\"(K = 20 best|K = 5 unstable|a common pool is less stable)\"[^.;]*?\b(holds|not shown)\b")


def texts(root=ROOT) -> dict:
    """{name: text}: results.md's section on the plan, notebooks 06's and 07's verdicts, README's claims line."""
    md = (root / "docs" / "results.md").read_text()
    start = md.index("### K and the training strategies on key")
    out = {"results.md": md[start: md.index("\n### ", start + 1)]}
    for nb in ("06_parameter_search", "07_training_strategies"):
        cells = json.loads((root / "notebooks" / f"{nb}.ipynb").read_text())["cells"]
        out[nb] = "".join(cells[-1]["source"])
    out["README.md"] = "\n".join(line for line in (root / "README.md").read_text().splitlines()
                                 if "paper's claims" in line)
    return out


def _powers(res: dict) -> set:
    out = set()
    for row in res["power"].values():
        for v in row.values():
            out |= {f"{p:.2f}" for p in (v if isinstance(v, tuple) else (v,))}
    return out


def allowed(res: dict) -> dict:
    rows = [r for f in res["families"].values() for r in f["rows"]] + list(res["exploratory"])
    triples = [(r["diff"], r["ci_low"], r["ci_high"]) for r in rows]
    values = {v for r in rows for v in (r["a_value"], r["b_value"]) if "/" not in v}
    sds = {f"{s:.3f}" for pair in claims.FRESH_SDS.values() for s in pair}
    return {"intervals": {f"{d:+.3f} [{lo:+.3f}, {hi:+.3f}]" for d, lo, hi in triples},
            "three": values | sds | {f"{x:+.3f}" for t in triples for x in t},
            "four": {f"{r[k]:.4f}" for f in res["families"].values() for r in f["rows"] for k in ("p", "p_holm")},
            "pairs": {(r["a_value"], r["b_value"]) for r in rows if "/" in r["a_value"]},
            "power": _powers(res),
            "called": {r["hypothesis"]: r["called"] for f in res["families"].values() for r in f["rows"]},
            "claims": {c: "holds" if holds else "not shown" for c, (holds, _) in claims.paper_claims(res).items()}}


def called_in(chunk: str) -> set:
    """The plan's words a text uses ("not decided at this power" is not also another; "not level" calls nothing)."""
    used, rest = set(), NEGATED.sub(" ", chunk.lower())
    for word in WORDS:
        if re.search(rf"\b{re.escape(word)}\b", rest):
            used.add(word)
            rest = re.sub(rf"\b{re.escape(word)}\b", " ", rest)
    return used


def wrong(text: str, res: dict) -> list:
    """What a text quotes that the analysis does not give, hypotheses called by another word than their row's, and
    paper's claims said to hold (or not) against paper_claims."""
    text = re.sub(r"<!-- report: claims -->.*?<!-- /report -->", " ", text, flags=re.S)  # right by making
    ok, t = allowed(res), " ".join(text.split())
    bad = unquoted(t, ok)
    bad += [f"the claim {m.group(1)!r} {m.group(2)}, the rows say {ok['claims'][m.group(1)]}"
            for m in CLAIM.finditer(t) if ok["claims"][m.group(1)] != m.group(2)]
    # each sentence calls the hypotheses it names, or else those its bullet's lead names, by their rows' words; a
    # sentence that quotes a paper's claim is read by the claim check above
    for part in re.split(r"\n- |\n\n", text):
        part = " ".join(part.split())
        chunks = re.split(r"(?<=\.) |(?<=\.\*\*) |; ", part)
        lead = [h for h in HYPOTHESES if re.search(rf"\b{h}\b", chunks[0])]
        for chunk in chunks:
            if CLAIM.search(chunk):
                continue
            named = [h for h in HYPOTHESES if re.search(rf"\b{h}\b", chunk)] or lead
            want, used = {ok["called"][h] for h in named}, called_in(chunk)
            if named and used and not used <= want:
                bad.append(f"{'/'.join(named)} called {sorted(used)}, the rows say {sorted(want)}: {chunk[:80]!r}")
    return bad


def test_the_claims_verdicts_quote_the_analysis():
    res = claims.analyse(ROOT / claims.ROOT, ROOT / claims.REFERENCE_ROOT)
    if not res["complete"]:
        for name, t in texts().items():  # before all runs are in, nothing is quoted as the plan's result
            assert not INTERVAL.search(" ".join(t.split())), name
            assert not CLAIM.search(" ".join(t.split())), name
        pytest.skip(f"the plan's runs are not all in: {res['in']} of {res['of']}")
    found = {name: wrong(t, res) for name, t in texts().items()}
    assert not any(found.values()), found
    md = " ".join(texts()["results.md"].split())
    assert all(re.search(rf"\b{h}\b", md) for h in HYPOTHESES) and CLAIM.search(md) and POWER.search(md)
    assert all(CLAIM.search(" ".join(t.split())) for t in texts().values()), "every text states a paper's claim"


def _row(h, measure, a, b, a_value, b_value, d, lo, hi, p, p_holm, word):
    return {"hypothesis": h, "measure": claims.MEASURES[measure], "a": a, "b": b, "a_value": a_value,
            "b_value": b_value, "diff": d, "ci_low": lo, "ci_high": hi, "p": p, "p_holm": p_holm, "called": word}


K_ROWS = [_row("K1", "rate", "PRCG(4,5)", "PRCG(4,20)", "0.212", "0.300", -0.088, -0.160, -0.017, 0.0004, 0.0028,
               "behind"),
          _row("K2", "rate", "PRCG(4,10)", "PRCG(4,20)", "0.280", "0.300", -0.020, -0.090, 0.051, 0.4000, 1.0000,
               "level"),
          _row("K3", "rate", "PRCG(4,50)", "PRCG(4,20)", "0.320", "0.300", 0.020, -0.070, 0.120, 0.5000, 1.0000,
               "not decided at this power"),
          _row("K4", "rate", "PRCG(4,5)", "RCG best-of-4", "0.212", "0.305", -0.093, -0.170, -0.020, 0.0006,
               0.0036, "behind"),
          _row("K5", "rate", "PRCG(4,10)", "RCG best-of-4", "0.280", "0.305", -0.025, -0.095, 0.060, 0.3000,
               1.0000, "level"),
          _row("K6", "rate", "PRCG(4,50)", "RCG best-of-4", "0.320", "0.305", 0.015, -0.080, 0.110, 0.6000,
               1.0000, "not decided at this power"),
          _row("K7", "drawdown", "PRCG(4,5)", "PRCG(4,20)", "0.061", "0.031", 0.030, 0.012, 0.049, 0.0010, 0.0050,
               "less steady")]
Q3_ROWS = [_row("Q3a", "drawdown", "PRCG(4,20)-ci", "PRCG(4,20)", "0.040", "0.031", 0.009, -0.010, 0.028, 0.2000,
                0.4000, "level"),
           _row("Q3b", "drawdown", "RCG(4)-ci", "PRCG(4,20)", "0.050", "0.031", 0.019, -0.002, 0.045, 0.0300,
                0.0600, "not decided at this power")]
EXPLORATORY = [_row("", "exp3", "PRCG(4,20)-i", "PRCG(4,20)", "2/10", "13/40", -0.125, -0.342, 0.201, 0.7, None,
                    "no difference detected"),
               _row("", "exp6", "PRCG(4,20)-i", "PRCG(4,20)", "0.251", "0.287", -0.036, -0.120, 0.052, 0.4, None,
                    "no difference detected")]
FAKE = {"complete": True, "families": {"K": {"level": 1 - 0.05 / 7, "rows": K_ROWS},
                                       "Q3": {"level": 0.975, "rows": Q3_ROWS}},
        "exploratory": EXPLORATORY,
        "power": {"K": {"rate vs K = 20": 0.852, "rate vs no swap": 0.801, "exp6": 0.49, "drawdown": (0.89, 1.0),
                        "exp3": (0.56, 0.11)},
                  "Q3": {"rate vs K = 20": 0.68, "rate vs no swap": 0.66, "exp6": 0.40, "drawdown": (0.75, 1.0),
                         "exp3": (0.23, 0.08)}}}
PROSE = ("- **K1, PRCG(4,5) against PRCG(4,20) on the rate: behind**, 0.212 against 0.300, -0.088 [-0.160, -0.017],\n"
         "  p 0.0004, Holm 0.0028. K4 says the same against no swap: behind, -0.093 [-0.170, -0.020].\n"
         "- **K2 and K5: level** (power 0.85 at 0.10); K2 -0.020 [-0.090, +0.051].\n"
         "- **K3: not decided at this power**, +0.020 [-0.070, +0.120]: its interval still allows +0.120.\n"
         "- **K7: less steady**, drawdown 0.061 against 0.031.\n"
         "- **Q3a: level.**\n"
         "- **Q3b: not decided at this power**; its interval passes +0.03, so it is not called level.\n"
         "- Exploratory: PRCG(4,20)-i solved Experiment 3 on 2/10 against 13/40, -0.125 [-0.342, +0.201].\n\n"
         "The paper's claim \"K = 20 best\": holds against PRCG(4,5). The paper's claim \"K = 5 unstable\": holds. "
         "The paper's claim \"a common pool is less stable\": not shown.")


def test_the_fake_prose_reads_clean():
    assert claims.paper_claims(FAKE)["K = 20 best"][0] == ["PRCG(4,5)"]
    assert wrong(PROSE, FAKE) == []


@pytest.mark.parametrize("old, new", [
    ("0.212 against 0.300", "0.222 against 0.300"),                              # a mean
    ("-0.088 [-0.160, -0.017]", "-0.088 [-0.160, -0.007]"),                      # a bound
    ("K2 -0.020 [-0.090, +0.051]", "K2 -0.020 [-0.170, -0.020]"),                # another row's interval, mixed
    ("p 0.0004", "p 0.0040"),                                                    # a p-value
    ("(power 0.85 at 0.10)", "(power 0.95 at 0.10)"),                            # a power
    ("2/10 against 13/40", "3/10 against 13/40"),                                # a seeds-solved count
    ("PRCG(4,20) on the rate: behind", "PRCG(4,20) on the rate: level"),        # a row's word
    ("**K2 and K5: level**", "**K2 and K5: behind**"),                           # a sentence naming two rows
    ("**K3: not decided at this power**", "**K3: ahead**"),                      # not decided called ahead
    ("K4 says the same against no swap: behind", "K4 says the same against no swap: level"),
    ("**K7: less steady**", "**K7: steadier**"),                                 # a drawdown's word
    ("so it is not called level", "so it is called level"),                      # a negation dropped
    ("\"K = 5 unstable\": holds", "\"K = 5 unstable\": not shown"),              # a claim's reading
    ("\"a common pool is less stable\": not shown", "\"a common pool is less stable\": holds"),
    ("its interval still allows +0.120", "its interval still allows +0.130"),    # a bound quoted alone
])
def test_each_edit_of_the_claims_prose_is_caught(old, new):
    assert old in PROSE
    assert wrong(PROSE.replace(old, new), FAKE)
