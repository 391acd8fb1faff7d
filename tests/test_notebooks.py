"""Every notebook runs top to bottom in quick mode (PRCG_QUICK=1) and leaves every committed file as it was; no
notebook file passes 300 KB."""
import re
import subprocess
from pathlib import Path

import pytest
from conftest import ROOT, run_notebook

NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def git_status() -> str:
    """git status of the checkout, untracked files included (a notebook must write under runs/ only)."""
    return subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_in_quick_mode_and_changes_no_committed_file(path: Path):
    before = git_status()
    nb = run_notebook(path)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors, errors
    assert git_status() == before, "running the notebook changed the checkout:\n" + git_status()
    out = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    if path.stem.startswith("03_"):  # the hand-walked iteration is one where the filter keeps starts
        added = re.search(r"pool before \d+, added (\d+)", out)
        assert added and int(added.group(1)) >= 1, "the filter of the hand-walked iteration kept no new start"
    if path.stem.startswith("04_"):  # the lesson shows the swap acting, in quick mode too
        flips = re.search(r"starts that change side: (\d+)", out)
        assert flips and int(flips.group(1)) >= 1, "no start passes with one critic and fails with the other"


@pytest.mark.parametrize("stem", ["00_gan_vs_gap", "02_kuka_envs"])
def test_full_mode_changes_no_committed_file_either(stem: str):
    """The two notebooks that reproduce committed files (the GAP toy's figures, the physics GIF) in full mode."""
    before = git_status()
    nb = run_notebook(ROOT / "notebooks" / f"{stem}.ipynb", quick=False)
    assert not [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                if o.get("output_type") == "error"]
    assert git_status() == before, "running the notebook in full mode changed the checkout:\n" + git_status()


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_file_is_under_300_kb(path: Path):
    assert path.stat().st_size < 300_000, f"{path.name}: {path.stat().st_size / 1e3:.0f} KB"


def _tags(path: Path) -> list:
    import json
    return [set(c.get("metadata", {}).get("tags", [])) for c in json.loads(path.read_text())["cells"]]


@pytest.mark.parametrize("path", [p for p in NOTEBOOKS if p.stem[:2] != "00"], ids=lambda p: p.stem)
def test_every_lesson_has_an_exercise_with_a_solution_that_runs_a_check(path: Path):
    import json
    cells = json.loads(path.read_text())["cells"]
    ex = [i for i, c in enumerate(cells) if "exercise" in c.get("metadata", {}).get("tags", [])]
    assert ex, f"{path.name}: no cell tagged 'exercise'"
    for i in ex:
        sol = cells[i + 1]
        calls = lambda c: "checks." in "".join(c["source"]) or "mechanisms." in "".join(c["source"])  # noqa: E731
        assert calls(cells[i]) and "solution" in sol["metadata"].get("tags", [])
        assert sol["metadata"].get("jupyter", {}).get("source_hidden") is True  # collapsed
        assert calls(sol)
    # one exercise, at least, where the student writes the mechanism (a function, or 09's wrapper) and a check
    # runs it (notebooks/mechanisms.py; 09: checks.start_state_api)
    written = "checks.start_state_api(" if path.stem.startswith("09") else "mechanisms."
    assert any(written in "".join(cells[i]["source"]) for i in ex), f"{path.name}: no exercise that writes code"


def test_at_least_three_notebooks_stage_a_bug():
    assert sum(any("bug" in t for t in _tags(p)) for p in NOTEBOOKS) >= 3


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_every_notebook_ends_with_a_short_verdict(path: Path):
    import json
    last = json.loads(path.read_text())["cells"][-1]
    text = "".join(last["source"]).strip()
    assert last["cell_type"] == "markdown" and text.startswith("## Verdict"), f"{path.name}: last cell is no verdict"
    body = [line for line in text.split("\n")[1:] if line.strip()]
    assert 1 <= len(body) <= 6, f"{path.name}: the verdict has {len(body)} lines (at most 6)"
    assert not re.search(r"\b(earlier|current|previous) evaluation", text), f"{path.name}: the verdict carries history"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_stated_runtime_is_the_measured_one(path: Path):
    """The first cell's "full mode about F s" and "quick mode ... about Q s" are the quiet machine's times in
    results/notebook_times.csv (benchmarks/notebook_times.py), to the second as rounded."""
    import csv
    import json
    first = "".join(json.loads(path.read_text())["cells"][0]["source"])
    measured = {r["mode"]: float(r["seconds"]) for r in csv.DictReader(open(ROOT / "results" / "notebook_times.csv"))
                if r["notebook"] == path.name}
    assert set(measured) == {"quick", "full"}, f"{path.name}: no quiet timing; run benchmarks/notebook_times.py"
    for mode in ("full", "quick"):
        m = re.search(rf"{mode} mode(?:\s*\([^)]*\))?\s+about (\d+) s", first)
        assert m, f"{path.name}: the first cell states no '{mode} mode ... about N s'"
        assert abs(int(m.group(1)) - measured[mode]) <= 1, (path.name, mode, m.group(1), measured[mode])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_committed_outputs_show_no_machine_path_or_build_banner(path: Path):
    """What a lesson printed must read the same on any clone: no absolute path of the machine that ran it, no
    pybullet build banner (course.py imports pybullet with its output pointed away)."""
    import json

    text = "".join(o.get("text", "") if isinstance(o.get("text", ""), str) else "".join(o["text"])
                   for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"
                   for o in c.get("outputs", []))
    assert "pybullet build time" not in text, path.name
    assert str(ROOT) not in text and not re.search(r"(?<![\w.])/(work|home|root|tmp)/", text), path.name
