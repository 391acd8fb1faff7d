"""Throughput of `reproduce` with the serial backend against the Ray backend on one small matrix, side by side.

    pip install -r requirements-cluster.txt
    python benchmarks/cluster_throughput.py [--cpus 2] [--seeds 4] [--iterations 30]

Both backends train the same runs (RCG on the point task, tiny networks, `seeds` seeds) from scratch into their
own temporary folders, in one invocation: serial first, then Ray with `cpus` CPUs (a local Ray started for the
call; its start-up time is counted, as a user waits for it too). Printed: runs, wall seconds and runs per minute of
each, and the ratio; and whether the two wrote the same CSV files (wall-time columns aside).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

from prcg_minimal.experiments import cluster, csvio, reproduce


def _csv_bytes(root: Path) -> dict:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.csv")) if p.name != "walltime.csv"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cpus", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--out", default="results/cluster_throughput.csv")
    args = ap.parse_args()
    torch.set_num_threads(1)
    kw = dict(tasks=["point"], tiny=True, iterations=args.iterations, seeds=args.seeds, episodes=20,
              physics_episodes=0, verbose=False)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.time()
        reproduce.reproduce("rcg_bias", runs_root=tmp / "runs_s", results_root=tmp / "serial", **kw)
        rows.append({"backend": "serial", "cpus": 1, "runs": args.seeds, "wall_s": time.time() - t0})
        t0 = time.time()
        cluster.reproduce_ray("rcg_bias", runs_root=tmp / "runs_r", results_root=tmp / "ray", num_cpus=args.cpus, **kw)
        rows.append({"backend": "ray", "cpus": args.cpus, "runs": args.seeds, "wall_s": time.time() - t0})
        same = _csv_bytes(tmp / "serial") == _csv_bytes(tmp / "ray")
    for r in rows:
        r["runs_per_min"] = r["runs"] / r["wall_s"] * 60
        r["same_csvs"] = same
        print(f"{r['backend']:7s} {r['cpus']} CPU(s): {r['runs']} runs in {r['wall_s']:.1f} s, "
              f"{r['runs_per_min']:.2f} runs/min")
    print(f"ray / serial throughput: {rows[1]['runs_per_min'] / rows[0]['runs_per_min']:.2f}x; "
          f"same CSV files (wall-time columns aside): {same}")
    csvio.write_rows(args.out, rows)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
