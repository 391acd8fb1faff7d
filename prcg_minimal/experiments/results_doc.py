"""docs/results.md: the prose is written by hand, every table in it is generated from results/ by report.py.

Project dependencies: prcg_minimal.experiments.report, .agreement.

A table lives between two markers; `refresh` regenerates what is between them and leaves the rest alone:

    <!-- report: final FIGURE [FIDELITY] -->          report.markdown(FIGURE, fidelity=FIDELITY or kinematic)
    <!-- report: compare FIGURE [MEASURE] -->         report.markdown_compare(FIGURE), only MEASURE if given
    <!-- report: fidelity -->                         agreement.markdown_fidelity()
    ... generated lines ...
    <!-- /report -->

    python -m prcg_minimal.experiments.results_doc [docs/results.md] [results]     (after `reproduce`)
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from prcg_minimal.experiments import agreement, report

_BLOCK = re.compile(r"(<!-- report: (?P<spec>[^>]*?) -->\n)(?P<body>.*?)(<!-- /report -->)", re.S)


def render(spec: str, results_root="results") -> str:
    """The table a marker's spec names (see the module docstring)."""
    kind, _, rest = spec.strip().partition(" ")
    if kind == "fidelity":
        return agreement.markdown_fidelity(results_root)
    figure, _, arg = rest.strip().partition(" ")
    if kind == "final":
        return report.markdown(figure, results_root, fidelity=arg or "kinematic")
    if kind == "compare":
        return report.markdown_compare(figure, results_root, measures=(arg,) if arg else None)
    raise ValueError(f"results_doc: a marker's kind must be final, compare or fidelity; got {spec!r}")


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


if __name__ == "__main__":
    args = sys.argv[1:]
    count = refresh(*args[:2])
    print(f"refreshed {count} tables in {args[0] if args else 'docs/results.md'}")
