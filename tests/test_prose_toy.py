"""The GAN-vs-GAP toy's prose quotes its run: every interval in docs/results.md's toy paragraph and in notebook 00's
verdict is one the committed run gives (results/gap_toy/curves.csv, recomputed as notebook 00 computes it: each
run's value at the last step, a method's IQM with its run-level interval, GAP(K) - GAN with its interval), a bold
verdict word is its interval's, and the exploratory 10,000-step follow-up's IQMs are its runs'."""
import json
import re

import pytest
from test_prose_numbers import QUOTE, ROOT, wrong_words

from prcg_minimal.experiments import gap_eval
from prcg_minimal.experiments.stats import bootstrap_ci, diff_ci, iqm, shown_verdict, verdict

OUT = ROOT / "results" / "gap_toy"
RATE = re.compile(r"(?<![+\-\d.])(\d\.\d\d) \[(\d\.\d\d), (\d\.\d\d)\]")
METRICS, VIEWS = ("modes_covered", "hq_share", "modes_reached"), ("member_mean", "best")


def toy_tables() -> tuple[set, dict]:
    """({every method's "IQM [low, high]"}, {every "GAP(K) - GAN" difference as printed: its verdict word})."""
    res = gap_eval.load_curves(OUT)
    meta = json.loads((OUT / "config.json").read_text())
    methods = [gap_eval.method_name(k) for k in [0, *meta["ks"]]]
    rates, diffs = set(), {}
    for metric in METRICS:
        for view in VIEWS:
            gan = res[("GAN", view, metric)][:, -1]
            for method in methods:
                m, lo, hi = bootstrap_ci(res[(method, view, metric)][:, -1])
                rates.add(f"{m:.2f} [{lo:.2f}, {hi:.2f}]")
            for method in methods[1:]:
                gap = res[(method, view, metric)][:, -1]
                d, lo, hi = diff_ci(gap, gan)
                word = shown_verdict(lo, hi, len(gap), len(gan)) or verdict(lo, hi, len(gap), len(gan))
                diffs[f"{d:+.2f} [{lo:+.2f}, {hi:+.2f}]"] = {word}
    return rates, diffs


def follow_up_iqms() -> set:
    """The 10,000-step follow-up's IQMs (results/gap_toy/long_k100), as "2.08"."""
    res = gap_eval.load_curves(OUT / "long_k100")
    return {f"{iqm(res[(m, v, k)][:, -1]):.2f}" for m in ("GAN", "GAP K=100") for v in VIEWS for k in METRICS}


def toy_texts() -> dict:
    md = (ROOT / "docs" / "results.md").read_text()
    start = md.index("**GAN vs GAP toy**")
    nb = json.loads((ROOT / "notebooks" / "00_gan_vs_gap.ipynb").read_text())
    return {"results.md": md[start: md.index("\n\n", start)], "notebook 00": "".join(nb["cells"][-1]["source"])}


def wrong_toy_quotes(text: str, rates: set, diffs: dict, follow: set) -> list:
    t = " ".join(text.split())
    bad = [f"difference {q.group(0)}: not the run's" for q in QUOTE.finditer(t)
           if f"{q.group(1)} [{q.group(2)}, {q.group(3)}]" not in diffs]
    bad += [f"rate {q.group(0)}: not the run's" for q in RATE.finditer(t)
            if f"{q.group(1)} [{q.group(2)}, {q.group(3)}]" not in rates]
    # each bold phrase on its own: wrong_words reads a bold phrase and the text up to the next bullet or paragraph
    starts = [m.start() for m in re.finditer(r"\*\*(.+?)\*\*", t)]
    bad += sorted({w for i in starts for w in wrong_words(t[i:], diffs)})
    for m in re.finditer(r"cover (\d\.\d\d) modes \(IQM\), the GAN's (\d\.\d\d)", t):  # the follow-up's estimates
        bad += [f"follow-up IQM {v}: not the run's" for v in m.groups() if v not in follow]
    return bad


@pytest.mark.parametrize("where", ["results.md", "notebook 00"])
def test_the_toys_prose_quotes_its_run(where):
    rates, diffs = toy_tables()
    text = toy_texts()[where]
    assert QUOTE.search(" ".join(text.split())), f"{where}: the toy's text quotes no difference"
    assert not wrong_toy_quotes(text, rates, diffs, follow_up_iqms())


@pytest.mark.parametrize("edit", [
    ("+0.25 [+0.00, +0.58]", "+0.25 [+0.05, +0.58]"),                 # a difference's bound
    ("1.50 [1.31, 1.69]", "1.50 [1.31, 1.79]"),                       # a method's interval
    ("no difference detected at any K", "ahead at any K"),            # the bold word
])
def test_an_edited_toy_number_is_caught(edit):
    rates, diffs = toy_tables()
    text = toy_texts()["results.md"]
    old, new = edit
    assert old in " ".join(text.split())
    assert wrong_toy_quotes(" ".join(text.split()).replace(old, new), rates, diffs, follow_up_iqms())


def test_an_edited_follow_up_estimate_is_caught():
    rates, diffs = toy_tables()
    text = " ".join(toy_texts()["notebook 00"].split())
    assert "cover 2.08 modes (IQM), the GAN's 1.50" in text
    assert wrong_toy_quotes(text.replace("cover 2.08 modes", "cover 2.58 modes"), rates, diffs, follow_up_iqms())
