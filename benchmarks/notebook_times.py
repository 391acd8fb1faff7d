"""How long each notebook takes, in quick mode (PRCG_QUICK=1, what CI runs) and in full mode, against the runtime its
first cell states. Run it on a quiet machine: every notebook states its time for one.

    python benchmarks/notebook_times.py [NOTEBOOK ...] [--modes quick full] [--out results/notebook_times.csv]

Each notebook runs in a fresh kernel through nbclient, in notebooks/, its outputs not written back (the committed
notebook is left as it is). Prints one line per run with the host's CPU count and load average at the start, so
that a time measured beside other work says so, and writes the table to --out.
"""
from __future__ import annotations

import argparse
import csv
import os
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(path: Path, quick: bool) -> float:
    import nbformat
    from nbclient import NotebookClient

    env_before = os.environ.get("PRCG_QUICK")
    os.environ.pop("PRCG_QUICK", None)
    if quick:
        os.environ["PRCG_QUICK"] = "1"
    try:
        nb = nbformat.read(path, as_version=4)
        t0 = time.perf_counter()
        NotebookClient(nb, timeout=3600, kernel_name="python3",
                       resources={"metadata": {"path": str(ROOT / "notebooks")}}).execute()
        return time.perf_counter() - t0
    finally:
        os.environ.pop("PRCG_QUICK", None)
        if env_before is not None:
            os.environ["PRCG_QUICK"] = env_before


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("notebooks", nargs="*", help="file names in notebooks/ (default: all)")
    ap.add_argument("--modes", nargs="+", choices=["quick", "full"], default=["quick", "full"])
    ap.add_argument("--out", default=str(ROOT / "results" / "notebook_times.csv"))
    args = ap.parse_args(argv)
    paths = [ROOT / "notebooks" / n for n in args.notebooks] or sorted((ROOT / "notebooks").glob("*.ipynb"))
    missing = [p.name for p in paths if not p.exists()]
    if missing:
        raise SystemExit(f"notebook_times: no notebooks/{missing[0]}")
    rows = []
    for path in paths:
        for mode in args.modes:
            load = os.getloadavg()[0]
            seconds = run(path, mode == "quick")
            rows.append({"notebook": path.name, "mode": mode, "seconds": round(seconds, 1),
                         "cpus": os.cpu_count(), "load_at_start": round(load, 2), "host": platform.node()})
            print(f"{path.name:36s} {mode:5s} {seconds:7.1f} s   ({os.cpu_count()} CPUs, load {load:.2f} at the "
                  "start)", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out}")
    return rows


if __name__ == "__main__":
    main()
