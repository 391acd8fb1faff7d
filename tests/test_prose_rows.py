"""Each interval the verdicts quote is bound to the row it names: the task, the fidelity and the comparison the text
around it gives must be those of a compare.csv row that prints it, so an interval moved to another task, fidelity or
pair of methods is caught (tests/test_prose_numbers.py checks only that some row prints it).

What the text names, read left to right within one bullet or paragraph: the last task mentioned (grasp, door, key,
the U-maze, the Medium or Large maze; a maze section's own maze by its heading; a task in parentheses right after
the interval), the last pair of methods ("A minus B", "A - B", "A against B", "A is
ahead of B", "A beats B"; "minus B" or "against B" alone changes only B), and the fidelity word right after the
interval. What the text does not name is not constrained."""
import csv
import re
from pathlib import Path

import pytest
from test_prose_numbers import QUOTE, ROOT, printed, prose

MAZE_OF_HEADING = {"the U-maze": "pointmaze", "Medium maze": "maze-park", "Large maze": "maze-large"}
TASK = re.compile(r"\b(grasp|door|key|U-maze|Medium maze|Large maze)\b", re.I)
MAZE = {"u-maze": "pointmaze", "medium maze": "maze-park", "large maze": "maze-large"}
# a task named right after an interval, in parentheses, after an optional unit: "-0.03 [-0.06, +0.00] m (door)"
TASK_AFTER = re.compile(r"(?: m)? \((grasp|door|key)\)")
LINK = r" (?:minus|-|−|against|beats|is ahead of|is behind) "


def index(root: Path) -> tuple[dict, list]:
    """({printed interval: [(task, fidelity, a, b), ...]}, every method name) over every results/*/compare.csv; a maze
    table's task is its folder's name, and a row's paired interval is bound like its unpaired one."""
    out, methods = {}, set()
    for f in sorted(root.glob("results/*/compare.csv")):
        for r in csv.DictReader(open(f)):
            key = (r.get("task") or f.parent.name, r.get("fidelity") or None, r["a"], r["b"])
            methods |= {r["a"], r["b"]}
            if r.get("ci_low") not in (None, ""):
                out.setdefault(printed(r), []).append(key)
            elif r.get("iqm_diff") not in (None, ""):  # no interval (exploratory): the point estimate alone
                out.setdefault(("point", f"{float(r['iqm_diff']):+.2f}"), []).append(key)
            if r.get("paired_low") not in (None, ""):
                out.setdefault(printed(r, "paired_diff", "paired_low", "paired_high"), []).append(key)
    return out, sorted(methods, key=len, reverse=True)


def method_pattern(methods: list) -> str:
    """One alternation of the method names, longest first; "PPO from" may read "PPO trained from"; a name is not
    matched inside a longer word ("RCG" in "PRCG(4,20)")."""
    names = [re.escape(m).replace(r"PPO\ from", r"PPO\ (?:trained\ )?from").replace("PPO from", "PPO (?:trained )?from")
             for m in methods]
    return r"(?<![\w-])(" + "|".join(names) + r")(?![\w(])"


def canonical(name: str) -> str:
    return name.replace("PPO trained from", "PPO from")


POINT = re.compile(r"(?<![\w.\[,])([+-]\d\.\d\d)(?![\d\]])")  # a signed difference with no interval
FIDELITY = re.compile(r"\((kinematic|physics)\)|\bin (kinematic|physics)\b")  # "Key (kinematic):", "in physics"


def bindings(text: str, methods: list, default_task: str | None = None, points: bool = False) -> list:
    """[(quoted interval, task, fidelity, a, b)] for each interval in text, None where the text names nothing. With
    points, instead [(point estimate, ...)] for each signed difference quoted without an interval in the bullets that
    call themselves exploratory ("K = 5 +0.01", "grasp +0.07 physics"; "K = N" names PRCG(4,N))."""
    m_pat = method_pattern(methods)
    pair, alone = re.compile(m_pat + LINK + m_pat), re.compile(r"(?:\b[Mm]inus|\bagainst)(?: the control)? " + m_pat)
    out = []
    for chunk in re.split(r"\n(?=\s*- )|\n\s*\n", text):
        flat = " ".join(chunk.split())
        if points and "exploratory" not in flat.lower():
            continue
        events = [(m.start(), "task", MAZE.get(m.group(1).lower(), m.group(1).lower())) for m in TASK.finditer(flat)]
        pairs = list(pair.finditer(flat))
        events += [(m.start(), "pair", (canonical(m.group(1)), canonical(m.group(2)))) for m in pairs]
        events += [(m.start(), "b", canonical(m.group(1))) for m in alone.finditer(flat)
                   if not any(p.start() <= m.start() < p.end() for p in pairs)]
        events += [(m.start(), "a", f"PRCG(4,{m.group(1)})") for m in re.finditer(r"\bK = (\d+)\b", flat)
                   if f"PRCG(4,{m.group(1)})" in methods]
        events += [(m.start(), "fid", m.group(1) or m.group(2)) for m in FIDELITY.finditer(flat)]
        quotes = list(QUOTE.finditer(flat))
        if points:
            events += [(m.start(), "value", m) for m in POINT.finditer(flat)
                       if not any(q.start() <= m.start() < q.end() for q in quotes)]
        else:
            events += [(m.start(), "value", m) for m in quotes]
        task, fid, a, b = default_task, None, None, None
        for _, kind, v in sorted(events, key=lambda e: e[0]):
            if kind == "task":
                task, fid = v, None
            elif kind == "fid":
                fid = v
            elif kind == "pair":
                a, b = v
            elif kind in ("a", "b"):
                a, b = (v, b) if kind == "a" else (a, v)
            else:
                after = re.match(r",? (kinematic|physics)\b", flat[v.end():])
                named = TASK_AFTER.match(flat[v.end():])
                value = v.group(1) if points else f"{v.group(1)} [{v.group(2)}, {v.group(3)}]"
                out.append((value, named.group(1) if named else task, after.group(1) if after else fid, a, b))
    return out


def misbound(text: str, idx: dict, methods: list, default_task: str | None = None, points: bool = False) -> list:
    """The intervals quoted where the text names a task, fidelity or pair that no row printing them has; with points,
    the exploratory point estimates that no row without an interval has, there or anywhere."""
    bad = []
    for quoted, task, fid, a, b in bindings(text, methods, default_task, points):
        rows = idx.get(("point", quoted) if points else quoted, [])
        if points and not rows:
            bad.append(f"{quoted}: no exploratory row has this difference")
        elif rows and not any((task is None or r[0] == task) and (fid is None or r[1] == fid)
                            and (a is None or r[2] == a) and (b is None or r[3] == b) for r in rows):
            bad.append(f"{quoted} read as task {task}, fidelity {fid}, {a} - {b}; its rows: {rows}")
    return bad


def texts_with_tasks(where: str) -> dict:
    """{name: (text, its default task)}: a maze section's default task is the maze its heading names."""
    out = {}
    for name, text in prose(where).items():
        heading = text.split("\n", 1)[0]
        maze = [v for k, v in MAZE_OF_HEADING.items() if k in heading]
        out[name] = (text, maze[0] if maze else None)
    return out


@pytest.mark.parametrize("where", ["docs/results.md", "notebooks"])
def test_every_quoted_interval_is_a_row_of_what_the_text_names(where):
    idx, methods = index(ROOT)
    bad = {n: misbound(t, idx, methods, d) for n, (t, d) in texts_with_tasks(where).items()}
    bad = {n: v for n, v in bad.items() if v}
    assert not bad, bad


def test_the_reader_binds_task_pair_and_fidelity():
    methods = ["RCG best-of-4", "PRCG(4,20)", "PPO from the far start", "RCG"]
    got = bindings("- PRCG(4,20) minus RCG best-of-4, key: +0.05 [-0.02, +0.11] kinematic; grasp +0.03 [-0.06, "
                   "+0.10] physics.\n- RCG against PPO trained from the far start: +0.57 [-0.10, +0.61]", methods, "m")
    assert got == [("+0.05 [-0.02, +0.11]", "key", "kinematic", "PRCG(4,20)", "RCG best-of-4"),
                   ("+0.03 [-0.06, +0.10]", "grasp", "physics", "PRCG(4,20)", "RCG best-of-4"),
                   ("+0.57 [-0.10, +0.61]", "m", None, "RCG", "PPO from the far start")]


def _fixture(tmp_path: Path) -> tuple[dict, list]:
    (tmp_path / "results" / "fig").mkdir(parents=True)
    (tmp_path / "results" / "fig" / "compare.csv").write_text(
        "task,a,b,fidelity,iqm_diff,ci_low,ci_high\n"
        "key,\"PRCG(4,20)\",RCG,kinematic,0.20,0.09,0.30\n"
        "key,\"PRCG(4,20)\",RCG,physics,0.21,0.09,0.32\n"
        "grasp,\"PRCG(4,20)\",RCG,physics,0.17,0.08,0.25\n"
        "grasp,\"PRCG(4,20)\",RCG best-of-4,physics,0.03,-0.06,0.10\n")
    return index(tmp_path)


@pytest.mark.parametrize("mutated", [
    "PRCG(4,20) minus RCG: grasp +0.20 [+0.09, +0.30] kinematic",       # key's interval said of the grasp
    "PRCG(4,20) minus RCG: key +0.20 [+0.09, +0.30] physics",           # the kinematic one said of physics
    "PRCG(4,20) minus RCG: grasp +0.03 [-0.06, +0.10] physics",         # another comparison's interval
])
def test_an_interval_moved_to_another_row_is_caught(tmp_path, mutated):
    idx, methods = _fixture(tmp_path)
    right = "PRCG(4,20) minus RCG: key +0.20 [+0.09, +0.30] kinematic, +0.21 [+0.09, +0.32] physics; grasp +0.17 " \
            "[+0.08, +0.25] physics. Minus RCG best-of-4: grasp +0.03 [-0.06, +0.10] physics"
    assert misbound(right, idx, methods) == []
    assert len(misbound(mutated, idx, methods)) == 1


@pytest.mark.parametrize("edit", [
    ("Experiments 5 and 6: +0.20 [+0.09, +0.30] kinematic", "Experiments 5 and 6: +0.17 [+0.08, +0.25] kinematic"),
    ("+0.21 [+0.09, +0.32] physics", "+0.21 [+0.09, +0.32] kinematic"),
    ("Minus Ensemble(2): key +0.31", "Minus ARCG(2,10): key +0.31"),
])
def test_an_interval_moved_in_results_md_is_caught(edit):
    """The same edits on the committed text: key's interval replaced by the grasp's, a fidelity changed, a comparison
    renamed."""
    idx, methods = index(ROOT)
    bullets = prose("docs/results.md")["What this says"].split("\n- ")[1:]
    text = "".join("\n- " + " ".join(b.split()) for b in bullets)  # one line per bullet, so that an edit matches
    old, new = edit
    assert old in text and not misbound(text, idx, methods)
    assert misbound(text.replace(old, new), idx, methods)


@pytest.mark.parametrize("where", ["docs/results.md", "notebooks"])
def test_every_exploratory_point_estimate_is_a_row_of_what_the_text_names(where):
    idx, methods = index(ROOT)
    bad = {n: misbound(t, idx, methods, d, points=True) for n, (t, d) in texts_with_tasks(where).items()}
    bad = {n: v for n, v in bad.items() if v}
    assert not bad, bad


@pytest.mark.parametrize("edit", [
    ("K = 20 +0.05, K = 50 +0.06", "K = 20 +0.05, K = 50 +0.16"),   # a K's estimate changed
    ("door +0.01, grasp -0.02", "door -0.02, grasp +0.01"),         # two tasks' estimates exchanged
])
def test_an_edited_exploratory_estimate_is_caught(edit):
    idx, methods = index(ROOT)
    bullets = prose("docs/results.md")["What this says"].split("\n- ")[1:]
    text = "".join("\n- " + " ".join(b.split()) for b in bullets)
    old, new = edit
    assert old in text and not misbound(text, idx, methods, points=True)
    assert misbound(text.replace(old, new), idx, methods, points=True)


# --- the range of an arm's runs ("its five runs score 0.77-0.93", "PRCG(4,20)'s 0.57-0.93", "K = 20's 0.015-0.105")
RUN_RANGE = re.compile(r"(?:runs(?: score)?|'s| on) (\d\.\d{2,3})-(\d\.\d{2,3})\b(?! (?:m|rad)\b)")


def run_ranges(root: Path) -> set:
    """Every (lowest, highest) run score of an arm a table lists (compare.csv's scores_a and scores_b, a maze's
    arms.csv runs), at two and at three decimals."""
    lists = []
    for f in sorted(root.glob("results/*/compare.csv")):
        lists += [r[k] for r in csv.DictReader(open(f)) for k in ("scores_a", "scores_b") if r.get(k)]
    for f in sorted(root.glob("results/*/arms.csv")):
        lists += [r[k] for r in csv.DictReader(open(f)) for k in ("far_runs", "uniform_runs") if r.get(k)]
    out = set()
    for text in lists:
        x = [float(v) for v in text.split()]
        out |= {(f"{min(x):.{d}f}", f"{max(x):.{d}f}") for d in (2, 3)}
    return out


def wrong_ranges(text: str, ranges: set) -> list:
    return [m.group(0) for m in RUN_RANGE.finditer(" ".join(text.split())) if m.groups() not in ranges]


@pytest.mark.parametrize("where", ["docs/results.md", "notebooks"])
def test_every_quoted_range_of_runs_is_an_arms_runs(where):
    ranges = run_ranges(ROOT)
    bad = {n: wrong_ranges(t, ranges) for n, t in prose(where).items()}
    assert not {n: v for n, v in bad.items() if v}, bad


def test_an_edited_range_of_runs_is_caught():
    ranges, text = run_ranges(ROOT), " ".join(prose("docs/results.md")["What this says"].split())
    old = "its five runs score 0.77-0.93"
    assert old in text and not wrong_ranges(text, ranges)
    assert wrong_ranges(text.replace(old, "its five runs score 0.67-0.93"), ranges) == ["runs score 0.67-0.93"]
