"""CSV in and out for the harness: every table of results/ and every run folder's CSV goes through here.

Project dependencies: none (the standard library).
"""
from __future__ import annotations

import csv
from pathlib import Path


def write_rows(path, rows: list) -> None:
    """Write a list of flat dicts as CSV (the union of their keys as columns, in first-seen order)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def read_csv(path) -> list:
    """The rows of a CSV file as dicts of strings."""
    with open(path) as f:
        return list(csv.DictReader(f))
