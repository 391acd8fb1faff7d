"""The confirmatory verdict quotes the confirmatory analysis (experiments/confirm.py): each difference with its
interval, each "k/n against k/n" count, each mean, p-value and power in the texts that state it must be a number
that confirm.analyse gives, and each hypothesis is called by the word its row says (design.md 5b's words).

The texts: docs/results.md's confirmatory section (the hand-written lines around its generated table), the bullets of
its "What this says" that name the replication, and the verdict cells of notebooks 04 and 05. Numbers of the
confirmatory analysis are printed with three decimals (differences, intervals, means) or four (p-values), which the
checks of the main tables (two decimals) do not read."""
import json
import re

import pytest
from test_prose_numbers import ROOT, compare_rows

from prcg_minimal.experiments import confirm

INTERVAL = re.compile(r"([+-]\d\.\d{3}) \[([+-]\d\.\d{3}), ([+-]\d\.\d{3})\]")
THREE = re.compile(r"(?<![\d.])[+-]?\d\.\d{3}(?!\d)")
FOUR = re.compile(r"(?<![\d.])\d\.\d{4}(?!\d)")
SOLVED = re.compile(r"(\d+/\d+) against (\d+/\d+)")
POWER = re.compile(r"\bpower (\d\.\d\d)")
POWER_AT = re.compile(r"\bpower (\d\.\d\d) at (\d\.\d\d (?:vs|against) \d\.\d\d|[+-]\d\.\d{3})")
EFFECT = re.compile(r"(?<![\d./])(\d\.\d\d) (?:vs|against) (\d\.\d\d)(?![\d/])")
NEGATED = re.compile(r"\bnot (?:called |calling |be called )?(?:level|confirmed)\b(?! at this power)")
WORDS = {"not confirmed at this power": "not confirmed at this power", "confirmed: ahead": "confirmed",
         "reversed": "reversed", "level": "level"}


def texts(root=ROOT) -> dict:
    """{name: text}: results.md's confirmatory section and the bullets of "What this says" that name it, and the
    verdicts of notebooks 04 and 05."""
    md = (root / "docs" / "results.md").read_text()
    start = md.index("### The confirmatory replication")
    end = md.index("\n### ", start + 1)
    # the R check's paragraph closes the section; tests/test_prose_replication.py binds it to its own analysis
    r_check = md.find("**What carries R", start)
    end = r_check if 0 <= r_check < end else end
    out = {"results.md": md[start:end]}
    says = md[md.index("### What this says"):]
    says = says[: says.index("\n### ", 1)] if "\n### " in says[1:] else says
    out["results.md, What this says"] = "\n".join(b for b in says.split("\n- ")[1:] if "confirmatory replication" in b)
    for nb in ("04_prcg_initial_positions", "05_prcg_learning_curves"):
        cells = json.loads((root / "notebooks" / f"{nb}.ipynb").read_text())["cells"]
        out[nb] = "".join(cells[-1]["source"])
    return out


def allowed(res: dict) -> dict:
    rows, bl = res["rows"], res.get("blocks")
    triples = [(r["diff"], r["ci_low"], r["ci_high"]) for r in rows]
    pairs = [(rows[0]["a_value"], rows[0]["b_value"])] + list(res.get("table_pairs", ()))
    values = {rows[1]["a_value"], rows[1]["b_value"]}
    if bl:  # each arm's two blocks, and seeds 0-19's arms against each other
        pairs += [bl[arm]["H1"][:2] for arm in confirm.ARMS] + [tuple(bl[arm]["H1"][0] for arm in confirm.ARMS)]
        values |= {v for arm in confirm.ARMS for v in bl[arm]["H2"][:2]}
        values |= {f"{bl[arm][h][2]:.3f}" for arm in confirm.ARMS for h in confirm.FAMILY}  # blocks' agreement ps
    intervals = {f"{d:+.3f} [{lo:+.3f}, {hi:+.3f}]" for d, lo, hi in triples}
    fresh = res.get("power_fresh", {"sds": (), "H2": []})
    power_at = {(f"{p:.2f}", e.replace(" vs ", " against ")) for at in res["power"].values() for e, p in at}
    power_at |= {(f"{p:.2f}", e) for e, p in fresh["H2"]}
    effects = {tuple(e.split(" vs ")) for e, _ in res["power"]["H1"]}
    return {"intervals": intervals, "pairs": set(pairs), "power_at": power_at, "effects": effects,
            "three": values | {f"{x:+.3f}" for t in triples for x in t} | {e for e, _ in res["power"]["H2"]}
            | {f"{s:.3f}" for s in fresh["sds"]},
            "four": {f"{r[k]:.4f}" for r in rows for k in ("p", "p_holm")},
            "power": {f"{p:.2f}" for at in [*res["power"].values(), fresh["H2"]] for _, p in at},
            "called": {r["hypothesis"]: r["called"] for r in rows}}


def called_in(chunk: str) -> set:
    """The plan's words a text uses ("not confirmed at this power" is not also "confirmed")."""
    used, rest = set(), NEGATED.sub(" ", chunk.lower())  # "not called level" calls nothing
    for word in ("not confirmed at this power", "confirmed", "reversed", "level"):
        if re.search(rf"\b{re.escape(word)}\b", rest):
            used.add(word)
            rest = re.sub(rf"\b{re.escape(word)}\b", " ", rest)
    return used


def unquoted(t: str, ok: dict) -> list:
    """What a text (its whitespace collapsed) quotes that ok's allowed sets do not hold: intervals, three- and
    four-decimal numbers, "k/n against k/n" counts and powers."""
    return ([f"interval {m.group(0)!r}" for m in INTERVAL.finditer(t) if m.group(0) not in ok["intervals"]]
            + [f"number {m.group(0)!r}" for m in THREE.finditer(t) if m.group(0) not in ok["three"]]
            + [f"p-value {m.group(0)!r}" for m in FOUR.finditer(t) if m.group(0) not in ok["four"]]
            + [f"seeds solved {m.group(0)!r}" for m in SOLVED.finditer(t) if m.groups() not in ok["pairs"]]
            + [f"power {m.group(1)!r}" for m in POWER.finditer(t) if m.group(1) not in ok["power"]])


def wrong(text: str, res: dict) -> list:
    """What a text quotes that the analysis does not give, and hypotheses called by another word than their row's."""
    text = re.sub(r"<!-- report: confirm -->.*?<!-- /report -->", " ", text, flags=re.S)  # right by making
    ok, t = allowed(res), " ".join(text.split())
    bad = unquoted(t, ok)
    bad += [f"power {m.group(1)} at {m.group(2)}" for m in POWER_AT.finditer(t)
            if (m.group(1), m.group(2).replace(" vs ", " against ")) not in ok["power_at"]]
    bad += [f"effect {m.group(0)!r}" for m in EFFECT.finditer(t) if m.groups() not in ok["effects"]]
    # each sentence calls the hypotheses it names, or else those its bullet's lead names, by their rows' words (one
    # naming both, by words of both rows); a sentence naming none, in a bullet naming none, may not say "confirmed"
    # unless a row is confirmed
    confirmed = any(c == "confirmed: ahead" for c in ok["called"].values())
    for part in re.split(r"\n- |\n\n", text):
        part = " ".join(part.split())
        chunks = re.split(r"(?<=\.) |(?<=\.\*\*) |; ", part)
        in_part = [h for h in confirm.FAMILY if re.search(rf"\b{h}\b", chunks[0])]  # the hypotheses its lead names
        for chunk in chunks:
            own = [h for h in confirm.FAMILY if re.search(rf"\b{h}\b", chunk)]
            # a sentence naming none speaks of its bullet's hypotheses, unless it quotes an interval of its own
            named = own or ([] if re.search(r"\[[+-]\d\.\d\d, [+-]\d\.\d\d\]", chunk) else in_part)
            want = {WORDS[ok["called"][h]] for h in named}
            used = called_in(chunk)
            if named and used and not used <= want:
                bad.append(f"{'/'.join(named)} called {sorted(used)}, the rows say {sorted(want)}: {chunk[:80]!r}")
            if not named and "confirmed" in used and not confirmed:
                bad.append(f"'confirmed' where no hypothesis is: {chunk[:80]!r}")
    return bad


def test_the_confirmatory_verdict_quotes_the_analysis():
    res = confirm.analyse(ROOT / confirm.ROOT, ROOT / "results")
    res["table_pairs"] = {(r["solved_a"], r["solved_b"]) for r in compare_rows(ROOT) if r.get("solved_a")}
    if not res["complete"]:
        for name, t in texts().items():  # before all runs are in, nothing is quoted as a confirmatory result
            assert not INTERVAL.search(" ".join(t.split())), name
        pytest.skip(f"the confirmatory runs are not all in: {res['in']} of {res['of']}")
    found = {name: wrong(t, res) for name, t in texts().items()}
    assert not any(found.values()), found
    md = " ".join(texts()["results.md"].split())
    assert all(h in md for h in confirm.FAMILY) and "estimate" in md and POWER.search(md)


FAKE = {"complete": True, "level": 0.975, "power": {"H1": [("0.70 vs 0.30", 0.912), ("0.60 vs 0.40", 0.29)],
                                                    "H2": [("+0.050", 0.65), ("+0.026", 0.19)]},
        "rows": [{"hypothesis": "H1", "a_value": "25/40", "b_value": "18/40", "diff": 0.175, "ci_low": -0.062,
                  "ci_high": 0.389, "p": 0.1195, "p_holm": 0.2390, "called": "not confirmed at this power"},
                 {"hypothesis": "H2", "a_value": "0.351", "b_value": "0.330", "diff": 0.021, "ci_low": -0.018,
                  "ci_high": 0.060, "p": 0.2912, "p_holm": 0.2912, "called": "not confirmed at this power"}],
        "blocks": {"n": (20, 40), "PRCG(4,20)": {"H1": ("14/20", "25/40", 0.05), "H2": ("0.353", "0.351", 0.9)},
                   "RCG best-of-4": {"H1": ("6/20", "18/40", 0.4), "H2": ("0.327", "0.330", 0.8)}}}
PROSE = ("- **H1, Experiment 3 seeds solved: not confirmed at this power** (power 0.91 at 0.70 vs 0.30). PRCG(4,20)\n"
         "  25/40 against 18/40, +0.175 [-0.062, +0.389], p 0.1195, Holm 0.2390.\n"
         "- **H2, Experiments 5 and 6: not confirmed at this power**: 0.351 against 0.330, +0.021 [-0.018, +0.060].\n"
         "- The blocks apart: PRCG(4,20) 14/20 against 25/40 (seeds 0-19 against 20-59); H2 0.353 against 0.351.\n"
         "- **H1 and H2 not confirmed at this power.** Seeds 0-19 had 14/20 against 6/20.\n"
         "- H2's interval passes -0.05, so the two are not called level either.\n"
         "- An effect as large as seeds 0-19's (0.70 against 0.30) would most likely have shown.\n\n"
         "Swapping critics adds nothing detectable here.")


def test_the_fake_prose_reads_clean():
    assert wrong(PROSE, FAKE) == []


@pytest.mark.parametrize("old, new", [
    ("25/40 against 18/40", "28/40 against 18/40"),                    # a seeds-solved count
    ("+0.175 [-0.062, +0.389]", "+0.175 [-0.012, +0.389]"),            # a bound
    ("+0.021 [-0.018, +0.060]", "+0.250 [-0.018, +0.060]"),            # an estimate's point in another's interval
    ("p 0.1195", "p 0.0195"),                                          # a p-value
    ("(power 0.91 at", "(power 0.86 at"),                              # a power
    ("0.351 against 0.330", "0.361 against 0.330"),                    # a mean
    ("H1, Experiment 3 seeds solved: not confirmed at this power", "H1, Experiment 3 seeds solved: confirmed"),
    ("H2, Experiments 5 and 6: not confirmed at this power", "H2, Experiments 5 and 6: level"),
    ("H1 and H2 not confirmed at this power", "H1 and H2 confirmed"),  # a sentence naming both
    ("14/20 against 6/20", "14/20 against 3/20"),                      # seeds 0-19's counts
    ("adds nothing detectable here", "is confirmed to help"),          # "confirmed" naming no hypothesis
    ("(power 0.91 at 0.70 vs 0.30)", "(power 0.29 at 0.70 vs 0.30)"),  # a power swapped for another allowed one
    ("so the two are not called level either", "so the two are called level"),  # a negation dropped
    ("(0.70 against 0.30)", "(0.80 against 0.30)"),                    # an effect in parentheses
])
def test_each_edit_of_the_confirmatory_prose_is_caught(old, new):
    assert old in PROSE
    assert wrong(PROSE.replace(old, new), FAKE)
