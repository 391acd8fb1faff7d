"""The hand-written verdicts quote the generated comparison tables: every "+0.32 [+0.02, +0.51]" they quote must be a
row of some results/FIGURE/compare.csv as it stands, so a re-run that changes a table and leaves the prose behind
fails here."""
import csv
import functools
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# a signed difference with its interval, as report_md.markdown_compare prints it; prose may wrap inside the brackets
QUOTE = re.compile(r"([+-]\d\.\d\d) \[([+-]\d\.\d\d), ([+-]\d\.\d\d)\]")


def quotes(text: str) -> set:
    return {f"{a} [{b}, {c}]" for a, b, c in QUOTE.findall(" ".join(text.split()))}


def printed(r: dict, d: str = "iqm_diff", lo: str = "ci_low", hi: str = "ci_high") -> str:
    """A compare.csv interval as report_md.markdown_compare prints it: "+0.32 [+0.02, +0.51]"."""
    return f"{float(r[d]):+.2f} [{float(r[lo]):+.2f}, {float(r[hi]):+.2f}]"


def compare_rows(root: Path) -> list:
    """Every row of every results/*/compare.csv."""
    out = []
    for f in root.glob("results/*/compare.csv"):
        with open(f) as fh:
            out += list(csv.DictReader(fh))
    return out


def table_rows(root: Path) -> set:
    """Every interval a compare.csv prints: the unpaired one of each row and, where given, its paired one."""
    return set(table_verdicts(root)) | {printed(r, "paired_diff", "paired_low", "paired_high")
                                        for r in compare_rows(root) if r.get("paired_low") not in (None, "")}


def table_verdicts(root: Path) -> dict:
    """{"+0.32 [+0.02, +0.51]": the verdict words of the rows that print so} over every compare.csv (rows without
    an interval, the exploratory ones, print none; a table from before the verdict column gives no word)."""
    out: dict = {}
    for r in compare_rows(root):
        if r.get("ci_low") not in (None, ""):
            out.setdefault(printed(r), set()).update({r["verdict"]} if r.get("verdict") else set())
    return out


WORDS = ("no difference detected", "exploratory", "ahead", "behind", "level")
BOLD = re.compile(r"\*\*(.+?)\*\*(.*?)(?=\n- |\n\n|$)", re.S)


def wrong_words(text: str, verdicts: dict) -> list:
    """The bold verdicts whose rule word disagrees with the table: for each bold phrase that uses a word of the
    rule (stats.verdict), the first interval quoted after it must be a row whose verdict is among the words used."""
    bad = []
    for m in BOLD.finditer(text):
        bold, rest = " ".join(m.group(1).split()), " ".join(m.group(2).split())
        used = {w for w in WORDS if re.search(rf"\b{w}\b", bold.lower())}
        quoted = QUOTE.search(rest)
        if not used or not quoted:
            continue
        words = verdicts.get(f"{quoted.group(1)} [{quoted.group(2)}, {quoted.group(3)}]", set())
        if words and not words & used:
            bad.append(f"{bold!r} says {sorted(used)}, its first interval's row says {sorted(words)}")
    return bad


def section(md: str, title: str) -> str:
    start = md.index(title)
    nxt = md.find("\n#", start + len(title))
    return md[start: nxt if nxt >= 0 else len(md)]


def verdict_cells(root: Path) -> dict:
    """{notebook: its "## Verdict" cell} of notebooks 03-07 and 09 (00 and 08 quote the toy's and DDPG's own tables)."""
    out = {}
    for nb in sorted(root.glob("notebooks/0[3-79]_*.ipynb")):  # the notebooks that read results/*/compare.csv
        for c in json.loads(nb.read_text())["cells"]:
            src = "".join(c["source"])
            if c["cell_type"] == "markdown" and src.startswith("## Verdict"):
                out[nb.name] = src
    return out


def test_quote_parser_reads_wrapped_prose():
    assert quotes("key +0.10 [+0.03,\n  +0.18] at 100; door -0.00 [-0.07, +0.09]") == {
        "+0.10 [+0.03, +0.18]", "-0.00 [-0.07, +0.09]"}
    assert quotes("0.97 [0.94, 0.99] agreement") == set()  # unsigned: a rate, not a difference


def stale_quotes(texts: dict, rows: set) -> dict:
    """{name: quoted intervals that no table row holds} for the texts that quote any."""
    return {name: sorted(quotes(t) - rows) for name, t in texts.items() if quotes(t) - rows}


def test_a_stale_quote_is_caught(tmp_path):
    (tmp_path / "results" / "fig").mkdir(parents=True)
    (tmp_path / "results" / "fig" / "compare.csv").write_text(
        "task,a,b,iqm_diff,ci_low,ci_high\nkey,A,B,0.3249,0.0151,0.514\n")
    rows = table_rows(tmp_path)
    assert rows == {"+0.32 [+0.02, +0.51]"}  # rounded as the report prints it
    prose = {"now": "key +0.32 [+0.02,\n +0.51] kinematic", "old": "key +0.30 [-0.09, +0.57]"}
    assert stale_quotes(prose, rows) == {"old": ["+0.30 [-0.09, +0.57]"]}
    # a row's paired interval, where it has one, is quoted as well
    (tmp_path / "results" / "fig" / "compare.csv").write_text(
        "task,a,b,iqm_diff,ci_low,ci_high,paired_diff,paired_low,paired_high\n"
        "key,A,B,0.3249,0.0151,0.514,0.28,0.101,0.452\nkey,A,C,0.1,0.0,0.2,,,\n")
    assert table_rows(tmp_path) == {"+0.32 [+0.02, +0.51]", "+0.28 [+0.10, +0.45]", "+0.10 [+0.00, +0.20]"}


def prose(where: str) -> dict:
    """The verdict texts the checks read: docs/results.md's "What this says" and "Your own task", or the verdict cells
    of notebooks 03-07 and 09."""
    if where == "docs/results.md":
        md = (ROOT / where).read_text()
        own = {f"Your own task {k}": section(md[i:], "## Your own task")
               for k, i in enumerate(m.start() for m in re.finditer("## Your own task", md))}
        return {"What this says": section(md, "### What this says"), **own}
    texts = verdict_cells(ROOT)
    assert len(texts) == 6, sorted(texts)
    return texts


@pytest.mark.parametrize("where", ["docs/results.md", "notebooks"])
def test_verdicts_quote_the_current_tables(where):
    rows, texts = table_rows(ROOT), prose(where)
    stale = stale_quotes(texts, rows)
    assert not stale, f"quoted intervals that no compare.csv holds (re-generate the prose): {stale}"


def test_a_verdict_word_that_its_interval_does_not_allow_is_caught(tmp_path):
    (tmp_path / "results" / "fig").mkdir(parents=True)
    (tmp_path / "results" / "fig" / "compare.csv").write_text(
        "task,a,b,iqm_diff,ci_low,ci_high,verdict\nkey,A,B,0.05,-0.10,0.20,no difference detected\n"
        "key,A,C,0.30,0.10,0.50,ahead\nkey,A,D,0.30,,,exploratory\n")
    verdicts = table_verdicts(tmp_path)
    assert verdicts == {"+0.05 [-0.10, +0.20]": {"no difference detected"}, "+0.30 [+0.10, +0.50]": {"ahead"}}
    good = ("- **A is ahead of C** on key: +0.30 [+0.10, +0.50].\n"
            "- **No difference detected** against B: +0.05 [-0.10, +0.20].")
    assert wrong_words(good, verdicts) == []
    bad = "- **A is ahead of B** on key: +0.05 [-0.10,\n  +0.20] kinematic."
    assert wrong_words(bad, verdicts) == ["'A is ahead of B' says ['ahead'], its first interval's row says "
                                          "['no difference detected']"]


@pytest.mark.parametrize("where", ["docs/results.md", "notebooks"])
def test_bold_verdicts_use_the_word_their_interval_allows(where):
    verdicts, texts = table_verdicts(ROOT), prose(where)
    bad = {name: wrong_words(t, verdicts) for name, t in texts.items() if wrong_words(t, verdicts)}
    assert not bad, bad


# --- the numbers around the intervals: seeds solved, run counts, "beyond" figures, words outside bold --------------
SOLVED = re.compile(r"(\d+/\d+) against (\d+/\d+)")
RUNS = re.compile(r"\b(\d+) against (\d+)(?: runs)?\)")
BEYOND = re.compile(r"beyond \+?(\d\.\d\d)")
WORD_AFTER = re.compile(QUOTE.pattern + r"(?: (?:kinematic|physics))?,? \((" + "|".join(WORDS) + r")\b")


@functools.cache
def confirm_pairs() -> frozenset:
    """The "k/n against k/n" counts of the confirmatory analysis (its fresh seeds; each arm's two blocks of seeds,
    and seeds 0-19's arms against each other), which a
    verdict may quote beside the tables' (tests/test_prose_confirm.py binds them to their hypotheses)."""
    from prcg_minimal.experiments import confirm
    res = confirm.analyse(ROOT / confirm.ROOT, ROOT / "results")
    if not res["complete"]:
        return frozenset()
    bl = res["blocks"]
    blocks = ({bl[arm]["H1"][:2] for arm in confirm.ARMS} | {tuple(bl[arm]["H1"][0] for arm in confirm.ARMS)}
              if bl else set())
    return frozenset({(res["rows"][0]["a_value"], res["rows"][0]["b_value"])} | blocks)


def wrong_numbers(text: str, rows: list) -> list:
    """What a text quotes that its tables do not hold: a "k/S against k/S" pair of seeds solved that no row has, a
    "N against M runs" that no comparison has, a "beyond X" that is not max(-low, high) of the nearest interval
    quoted before it, and a verdict word in parentheses after an interval that the interval's row does not say."""
    t = " ".join(text.split())
    solved = {(r.get("solved_a"), r.get("solved_b")) for r in rows if r.get("solved_a")} | confirm_pairs()
    runs = {(r.get("seeds_a") or r.get("runs_a"), r.get("seeds_b") or r.get("runs_b")) for r in rows}
    verdicts = {}
    for r in rows:
        if r.get("ci_low") not in (None, ""):
            verdicts.setdefault(printed(r), set()).add(r.get("verdict"))
    bad = [f"seeds solved {m.group(0)!r}: no row" for m in SOLVED.finditer(t) if m.groups() not in solved]
    bad += [f"run counts {m.group(0)!r}: no row" for m in RUNS.finditer(t) if m.groups() not in runs]
    for m in BEYOND.finditer(t):
        prev = list(QUOTE.finditer(t[:m.start()]))
        allowed = f"{max(-float(prev[-1].group(2)), float(prev[-1].group(3))):.2f}" if prev else None
        if m.group(1) != allowed:
            bad.append(f"{m.group(0)!r} after {prev[-1].group(0) if prev else 'no interval'}: its bound is {allowed}")
    for m in WORD_AFTER.finditer(t):
        quoted, word = f"{m.group(1)} [{m.group(2)}, {m.group(3)}]", m.group(4)
        if verdicts.get(quoted) and word not in verdicts[quoted]:
            bad.append(f"{quoted} ({word}...): its row says {sorted(verdicts[quoted])}")
    return bad


@pytest.mark.parametrize("where", ["docs/results.md", "notebooks"])
def test_the_numbers_around_the_intervals_are_the_tables(where):
    rows, bad = compare_rows(ROOT), {}
    for name, text in prose(where).items():
        if wrong_numbers(text, rows):
            bad[name] = wrong_numbers(text, rows)
    assert not bad, bad


@pytest.mark.parametrize("edit", [
    ("14/20 against 3/20", "18/20 against 3/20"),                    # a seeds-solved count
    ("Key (20 against 20 runs)", "Key (25 against 20 runs)"),        # a run count
    ("the interval excludes differences beyond 0.11", "the interval excludes differences beyond 0.05"),
    ("+0.10 [-0.17, +0.35] (no difference detected)", "+0.10 [-0.17, +0.35] (ahead)"),  # a word outside bold
])
def test_each_edit_of_the_prose_is_caught(edit):
    text = prose("docs/results.md")["What this says"]
    old, new = edit
    assert old in " ".join(text.split()), old
    mutated = " ".join(text.split()).replace(old, new)
    rows = compare_rows(ROOT)
    assert not wrong_numbers(text, rows) and wrong_numbers(mutated, rows)


# --- Q4 (DDPG-AI): its differences are rows of results/ddpg_ai/sample_efficiency_diffs.csv ------------------------
STEPS_QUOTE = re.compile(r"([+-][\d,]*\d) \[([+-]?[\d,]*\d), ([+-]?[\d,]*\d)\]")  # signed: a difference
AUC_QUOTE = re.compile(r"([+-]\d\.\d{3}) \[([+-]\d\.\d{3}), ([+-]\d\.\d{3})\]")


def _steps(v: float) -> str:
    return "0" if round(v) == 0 else f"{v:+,.0f}"


def ddpg_rows(root: Path) -> set:
    """Every difference the Q4 table holds, as the prose prints it: steps '-4,667 [-8,333, -1,667]' and AUC
    '+0.335 [+0.187, +0.465]'."""
    out = set()
    with open(root / "results" / "ddpg_ai" / "sample_efficiency_diffs.csv") as f:
        for r in csv.DictReader(f):
            out.add(" ".join([_steps(float(r["steps_diff"])), f"[{_steps(float(r['steps_lo']))},",
                              f"{_steps(float(r['steps_hi']))}]"]))
            out.add(f"{float(r['auc_diff']):+.3f} [{float(r['auc_lo']):+.3f}, {float(r['auc_hi']):+.3f}]")
    return out


def ddpg_quotes(text: str) -> set:
    t = " ".join(text.split())
    return ({f"{a} [{b}, {c}]" for a, b, c in STEPS_QUOTE.findall(t) if "," in a + b + c}
            | {f"{a} [{b}, {c}]" for a, b, c in AUC_QUOTE.findall(t)})


def ddpg_texts() -> dict:
    md = (ROOT / "docs" / "results.md").read_text()
    start = md.index("**DDPG, DDPG-AI, P-DDPG-AI**")
    nb = json.loads((ROOT / "notebooks" / "08_ddpg_ai.ipynb").read_text())["cells"][-1]
    return {"results.md Q4": md[start: md.index("**Our DDPG vs SB3 DDPG**", start)],
            "08 verdict": "".join(nb["source"])}


def test_q4_quotes_are_rows_of_its_table():
    rows = ddpg_rows(ROOT)
    stale = {name: sorted(ddpg_quotes(t) - rows) for name, t in ddpg_texts().items() if ddpg_quotes(t) - rows}
    assert not stale, stale
    assert len(ddpg_quotes(ddpg_texts()["results.md Q4"])) >= 8


def test_an_edited_q4_difference_is_caught():
    text = ddpg_texts()["results.md Q4"]
    assert "-4,667 [-8,333, -1,667]" in " ".join(text.split())
    mutated = " ".join(text.split()).replace("-4,667 [-8,333, -1,667]", "-4,000 [-8,333, -1,667]")
    assert ddpg_quotes(mutated) - ddpg_rows(ROOT)


HALFWIDTHS = re.compile(r"half-widths of (\d\.\d\d)-(\d\.\d\d)")


def wrong_halfwidths(text: str) -> list:
    """The "half-widths of A-B" ranges a text quotes that are not the min and max of the unpaired half-widths the
    comparisons of many seeds reached (report_md.markdown_halfwidths, design.md section 5a)."""
    from prcg_minimal.experiments import report_md
    table = report_md.markdown_halfwidths("learning_curves", ROOT / "results").splitlines()[2:]
    unpaired = [float(line.split(" | ")[5]) for line in table]
    want = (f"{min(unpaired):.2f}", f"{max(unpaired):.2f}")
    return [f"{a}-{b}, the table's {want[0]}-{want[1]}" for a, b in HALFWIDTHS.findall(" ".join(text.split()))
            if (a, b) != want]


def test_the_half_width_range_quoted_is_the_tables():
    text = " ".join(prose("docs/results.md")["What this says"].split())
    quoted = HALFWIDTHS.search(text)
    assert quoted and not wrong_halfwidths(text)
    assert wrong_halfwidths(text.replace(quoted.group(0), f"half-widths of 0.01-{quoted.group(2)}"))
