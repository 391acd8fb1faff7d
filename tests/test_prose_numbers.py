"""The hand-written verdicts quote the generated comparison tables: every "+0.32 [+0.02, +0.51]" they quote must be a
row of some results/FIGURE/compare.csv as it stands, so a re-run that changes a table and leaves the prose behind
fails here."""
import csv
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# a signed difference with its interval, as report.markdown_compare prints it; prose may wrap inside the brackets
QUOTE = re.compile(r"([+-]\d\.\d\d) \[([+-]\d\.\d\d), ([+-]\d\.\d\d)\]")


def quotes(text: str) -> set:
    return {f"{a} [{b}, {c}]" for a, b, c in QUOTE.findall(" ".join(text.split()))}


def table_rows(root: Path) -> set:
    out = set()
    for f in root.glob("results/*/compare.csv"):
        with open(f) as fh:
            for r in csv.DictReader(fh):
                out.add(f"{float(r['iqm_diff']):+.2f} [{float(r['ci_low']):+.2f}, {float(r['ci_high']):+.2f}]")
    return out


def section(md: str, title: str) -> str:
    start = md.index(title)
    nxt = md.find("\n#", start + len(title))
    return md[start: nxt if nxt >= 0 else len(md)]


def verdict_cells(root: Path) -> dict:
    """{notebook: its "## Verdict" cell} of notebooks 03-07 (00 and 08 quote the toy's and DDPG's own tables)."""
    out = {}
    for nb in sorted(root.glob("notebooks/0[3-7]_*.ipynb")):  # the figure notebooks that read results/*/compare.csv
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


@pytest.mark.parametrize("where", ["docs/results.md", "notebooks"])
def test_verdicts_quote_the_current_tables(where):
    rows = table_rows(ROOT)
    if where == "docs/results.md":
        texts = {"What this says": section((ROOT / where).read_text(), "### What this says")}
    else:
        texts = verdict_cells(ROOT)
        assert len(texts) == 5, sorted(texts)
    stale = stale_quotes(texts, rows)
    assert not stale, f"quoted intervals that no compare.csv holds (re-generate the prose): {stale}"
