"""docs/results.md and docs/design.md: the prose is written by hand, every marked table is generated from results/.

Project dependencies: prcg_minimal.experiments.report_md, .agreement, .headline, .confirm, .claims, .replication,
.r_check.

A table lives between two markers; `refresh` regenerates what is between them and leaves the rest alone:

    <!-- report: final FIGURE [FIDELITY] -->          report_md.markdown(FIGURE, fidelity=FIDELITY or kinematic)
    <!-- report: compare FIGURE [MEASURE[; ...]] -->  report_md.markdown_compare(FIGURE), only these MEASUREs if given
    <!-- report: fidelity -->                         agreement.markdown_fidelity()
    <!-- report: halfwidths FIGURE [MIN_SEEDS] -->    report_md.markdown_halfwidths(FIGURE, min_seeds=MIN_SEEDS or 10)
    <!-- report: walltime FIGURE -->                  report_md.markdown_walltime(FIGURE)
    <!-- report: headline -->                         headline.markdown(): the nine bold verdicts, Holm
    <!-- report: confirm -->                          confirm.markdown(): design.md 5b's replication, or how many are in
    <!-- report: claims -->                           claims.markdown(): design.md 5c's families, or how many are in
    <!-- report: r_check -->                          r_check.markdown(): 5c's R check (exploratory), or how many are in
    <!-- report: replication -->                      replication.markdown(): section 7's one path against the pinned
    <!-- report: table PATH -->                       the CSV results/PATH as it is, one row per line (a benchmark's)
    <!-- report: maze TASK -->                        maze_arms(): results/TASK/arms.csv (`prcg_minimal maze`)
                                                      (maze_compare() renders its compare.csv, for notebook 09)
    ... generated lines ...
    <!-- /report -->

    python -m prcg_minimal.experiments.results_doc [DOC ...]     (after `reproduce`; default: both docs)
"""
from __future__ import annotations

import csv
import re
import sys
from pathlib import Path

from prcg_minimal.experiments import agreement, claims, confirm, headline, r_check, replication, report_md

_BLOCK = re.compile(r"(<!-- report: (?P<spec>[^>]*?) -->\n)(?P<body>.*?)(<!-- /report -->)", re.S)


def render(spec: str, results_root="results") -> str:
    """The table a marker's spec names (see the module docstring)."""
    kind, _, rest = spec.strip().partition(" ")
    if kind == "fidelity":
        return agreement.markdown_fidelity(results_root)
    if kind == "headline":
        return headline.markdown(results_root)
    if kind == "confirm":
        return confirm.markdown(Path(results_root) / "confirm")
    if kind == "claims":
        return claims.markdown(Path(results_root) / "claims", Path(results_root) / "confirm")
    if kind == "r_check":
        return r_check.markdown(Path(results_root) / "r_check")
    if kind == "replication":
        return replication.markdown(Path(results_root) / "replication", results_root)
    if kind == "table":
        return csv_table(Path(results_root) / rest.strip())
    if kind == "maze":
        return maze_arms(Path(results_root) / rest.strip() / "arms.csv")
    figure, _, arg = rest.strip().partition(" ")
    if kind == "final":
        return report_md.markdown(figure, results_root, fidelity=arg or "kinematic")
    if kind == "compare":
        # measure names hold commas ("success, exps 5,6"), so several are separated by ";"
        measures = tuple(m.strip() for m in arg.split(";") if m.strip())
        return report_md.markdown_compare(figure, results_root, measures=measures or None)
    if kind == "halfwidths":
        return report_md.markdown_halfwidths(figure, results_root, min_seeds=int(arg) if arg else 10)
    if kind == "walltime":
        return report_md.markdown_walltime(figure, results_root)
    raise ValueError("results_doc: a marker's kind must be final, compare, fidelity, headline, confirm, claims, "
                     f"r_check, replication, halfwidths, walltime, table or maze; got {spec!r}")


def maze_arms(path: Path) -> str:
    """A maze result's arms: success from the far start (IQM over runs with its 95% interval, or why there is none,
    and every run's), from uniform starts, and the seeds that solved the far start itself."""
    def rate(r: dict, k: str) -> str:
        if r[f"{k}_note"]:
            return f"{float(r[k]):.2f} ({'every run' if r[f'{k}_note'] == 'no spread' else r[f'{k}_note']})"
        return f"{float(r[k]):.2f} {report_md.bounds(float(r[f'{k}_low']), float(r[f'{k}_high']))}"
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    lines = ["| method | far start (IQM [95%]) | its runs | uniform starts | far start solved |",
             "|---|---|---|---|---|"]
    lines += [f"| {r['label']} | {rate(r, 'far')} | {r['far_runs']} | {rate(r, 'uniform')} | "
              f"{r['far_fixed_solved']}/{r['runs']} |" for r in rows]
    return "\n".join(lines) + "\n"


def maze_compare(path: Path) -> str:
    """A maze result's differences (its compare.csv): a - b with its 95% interval and, where given, the paired one,
    or the word for why there is none, and the verdict."""
    def diff(d: dict, k: str, lo: str, hi: str) -> str:
        if d.get(k) in (None, ""):
            return "-"
        if d[lo] == "":
            return f"{float(d[k]):+.2f} ({d['verdict']})"
        return f"{float(d[k]):+.2f} {report_md.bounds(float(d[lo]), float(d[hi]), '+')}"
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    lines = ["| difference | score | a - b [95%] | paired [95%] | verdict |", "|---|---|---|---|---|"]
    lines += [f"| {d['a']} - {d['b']} | {d['score']} | {diff(d, 'iqm_diff', 'ci_low', 'ci_high')} | "
              f"{diff(d, 'paired_diff', 'paired_low', 'paired_high')} | {d['verdict']} |" for d in rows]
    return "\n".join(lines) + "\n"


def csv_table(path: Path) -> str:
    """A CSV file as a markdown table, its header and cells as they are."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"results_doc: {path} is empty")
    lines = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows[1:]]) + "\n"


def refresh(path="docs/results.md", results_root="results") -> int:
    """Regenerate every marked table of `path` in place; returns how many there were."""
    path = Path(path)
    text = path.read_text()
    n = 0

    def sub(m: re.Match) -> str:
        nonlocal n
        n += 1
        return m.group(1) + render(m.group("spec"), results_root).rstrip("\n") + "\n" + m.group(4)

    path.write_text(_BLOCK.sub(sub, text))
    return n


DOCS = ("docs/results.md", "docs/design.md")

if __name__ == "__main__":
    for doc in sys.argv[1:] or DOCS:
        print(f"refreshed {refresh(doc)} tables in {doc}")
