"""The prose of the PPO-against-Stable-Baselines3 benchmark quotes its own table: every difference of returns it quotes
("-173.9 [-3603.7, +709.3]") and every speed ratio ("2.24x") is the compare.csv row of the task and the pair of arms
the text around it names, and a bold verdict word is that row's word."""
import csv
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "results" / "ppo_vs_sb3_tasks" / "compare.csv"
START, END = "**ppo.py against SB3's PPO on three MuJoCo tasks**", "**Environments**"
DIFF = re.compile(r"([+-]\d+\.\d) \[([+-]\d+\.\d), ([+-]\d+\.\d)\]")
RATIO = re.compile(r"\b(\d+\.\d\d)x\b")
TASK = re.compile(r"\b(InvertedPendulum|InvertedDoublePendulum|HalfCheetah)\b")
PAIR = re.compile(r"\b(ours-sb3|ours|sb3) (?:-|against|minus) (ours-sb3|ours|sb3)\b")
WORDS = ("no difference detected", "ahead", "behind", "level", "exploratory", "no spread")


def rows(path: Path = TABLE) -> dict:
    """{(task without its version, a, b): row} of the benchmark's compare.csv."""
    with open(path, newline="") as f:
        return {(r["task"].split("-v")[0], r["a"], r["b"]): r for r in csv.DictReader(f)}


def printed(r: dict) -> str | None:
    """The row's difference as the prose prints it, or None where the row has no interval."""
    if r["low"] == "":
        return None
    return f"{float(r['diff']):+.1f} [{float(r['low']):+.1f}, {float(r['high']):+.1f}]"


def wrong(text: str, table: dict) -> list:
    """What the text quotes that is not the row it names. Read left to right within one bullet or paragraph: the last
    task and the last pair of arms named bind the next interval, ratio or bold verdict word."""
    bad = []
    for para in re.split(r"\n- |\n\n", text):
        para = " ".join(para.split())
        task = pair = None
        tokens = [(m.start(), "task", m) for m in TASK.finditer(para)]
        tokens += [(m.start(), "pair", m) for m in PAIR.finditer(para)]
        tokens += [(m.start(), "diff", m) for m in DIFF.finditer(para)]
        tokens += [(m.start(), "ratio", m) for m in RATIO.finditer(para)]
        tokens += [(m.end(), "bold", m) for m in re.finditer(r"\*\*(.+?)\*\*", para)]  # after what it names
        for _, kind, m in sorted(tokens, key=lambda t: t[0]):
            if kind == "task":
                task = m.group(1)
            elif kind == "pair":
                pair = (m.group(1), m.group(2))
            else:
                r = table.get((task, *pair)) if task and pair else None
                if kind == "bold":
                    used = [w for w in WORDS if w in m.group(1).lower()]
                    if used and (r is None or r["verdict"] not in used):
                        bad.append(f"{m.group(0)!r} names {task} {pair}: its row says {r and r['verdict']}")
                    continue
                if r is None:
                    bad.append(f"{m.group(0)!r} names no row of the table ({task}, {pair})")
                elif kind == "diff" and m.group(0) != printed(r):
                    bad.append(f"{m.group(0)!r} for {task} {pair}: the row prints {printed(r)}")
                elif kind == "ratio" and float(m.group(1)) != float(r["speed_ratio"]):
                    bad.append(f"{m.group(0)!r} for {task} {pair}: the row's speed ratio is {r['speed_ratio']}")
    return bad


def section() -> str:
    md = (ROOT / "docs" / "results.md").read_text()
    start = md.index(START)
    return md[start: md.index(END, start)]


def test_the_benchmarks_prose_quotes_its_table():
    text = section()
    assert not wrong(text, rows())
    assert len(DIFF.findall(" ".join(text.split()))) >= 3  # the checked text quotes intervals at all


FIXTURE = ("task,a,b,runs_a,runs_b,diff,low,high,verdict,speed_ratio\n"
           "HalfCheetah-v5,ours-sb3,sb3,5,5,-120.4,-400.2,+90.0,no difference detected,2.10\n"
           "HalfCheetah-v5,ours,sb3,5,5,+800.0,+200.5,+1500.0,ahead,1.70\n"
           "InvertedDoublePendulum-v5,ours-sb3,sb3,5,5,-173.9,-3603.7,709.3,no difference detected,2.24\n")
GOOD = ("- **HalfCheetah: ours-sb3 against sb3, no difference detected**, -120.4 [-400.2, +90.0], at 2.10x the speed;\n"
        "  ours - sb3 **ahead** +800.0 [+200.5, +1500.0] (1.70x).\n"
        "- InvertedDoublePendulum, ours-sb3 - sb3: -173.9 [-3603.7, +709.3].\n")


@pytest.mark.parametrize("old, new", [
    ("-120.4 [-400.2, +90.0]", "-120.4 [-400.2, +95.0]"),           # an edited bound
    ("+800.0 [+200.5", "+750.0 [+200.5"),                             # an edited estimate
    ("InvertedDoublePendulum, ours-sb3", "HalfCheetah, ours-sb3"),     # an interval moved to another task
    ("ours - sb3 **ahead**", "ours-sb3 - sb3 **ahead**"),              # ... or to another pair
    ("2.10x", "2.40x"),                                               # an edited speed ratio
    ("sb3, no difference detected**", "sb3, behind**"),              # a verdict word the interval does not allow
])
def test_each_edit_of_the_benchmarks_prose_is_caught(tmp_path, old, new):
    (tmp_path / "compare.csv").write_text(FIXTURE)
    table = rows(tmp_path / "compare.csv")
    assert not wrong(GOOD, table)
    assert old in GOOD
    assert wrong(GOOD.replace(old, new), table)
