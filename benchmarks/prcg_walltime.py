"""Wall time of PRCG iterations on the kinematic grasp task, broken into its parts, and the projection to
the paper's 500-iteration run.

For m = 4 (PRCG(4, 20)) and m = 1 (RCG) in one process with one torch thread, for PRCG(4, 20) with its
learners in two worker processes (fast/parallel.py: the two cores each run two learners), and for RCG with
two torch threads (both cores for one model: the fair baseline of the two-worker m=4 / m=1 ratio), all on the
fast path the figure runs use (prcg_minimal/fast/), and for PRCG(4, 20) on the plain path, it trains a
few iterations with the paper's settings (PPO batch 2056, N_new 200, N_old 100, M = 10,000 Brownian steps) and
reports, per iteration and summed over the models: SampleNearby (Procedure 1), the PPO rollouts, the start
evaluation and filter (critic pass + Alg. 1 l. 10-12), and the PPO update (Alg. 1 l. 13-14; with workers,
the slower worker's). With workers the parts are summed over both processes, so they add up to more than the
wall time. The first iteration is a warm-up and is left out of the means when there are at least three.

    python benchmarks/prcg_walltime.py [--task grasp] [--iterations 4] [--out results/prcg_walltime.csv]

It also times the update's unavoidable arithmetic alone: the forward and backward matrix products of the m
actors and critics for one iteration's 10 epochs x 33 minibatches of 64, as bare batched matmuls in the
hand-written update's formulation (the linear second hidden layer folded into the output layer; no loss,
optimizer or data movement). That floor, plus the measured non-update parts, is the fastest this iteration could
run in float32 on this core with this formulation; it says how far the implementation is from the hardware.

Caveat: early iterations only. Later iterations differ (episodes get shorter as the policy succeeds sooner,
which makes rollouts and SampleNearby walks cheaper or dearer), so the projection is a rough guide.
"""
from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from prcg_minimal.experiments import registry, runs
from prcg_minimal.fast.path import FastPath


def measure(task: str, method: str, m: int, iterations: int, workers: int = 1, threads: int = 1,
            plain: bool = False) -> dict:
    torch.set_num_threads(threads)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.time()
        fast = None if plain else FastPath(workers=workers)  # the figure runs' path unless plain
        hist, _, _ = runs.train_run(task, method, tmp, seed=0, m=m, K=20, iterations=500, eval_every=0,
                                    checkpoint_every=0, stop_after=iterations, verbose=True, fast=fast)
        total = time.time() - t0
    rows = hist[1:] if len(hist) >= 3 else hist
    part = lambda key: float(np.mean([sum(r[f"{key}_{n}"] for n in range(m)) for r in rows]))  # noqa: E731
    it = float(np.mean([r["time_s"] for r in rows]))
    torch.set_num_threads(1)
    return {"task": task, "method": method, "m": m, "path": fast.name if fast else "plain", "workers": workers,
            "threads": threads,
            "iterations_timed": len(rows),
            "sample_nearby_s": part("nearby_s"), "rollouts_s": part("rollout_s"), "start_filter_s": part("filter_s"),
            "update_s": float(np.mean([r["update_s"] for r in rows])), "iteration_s": it,
            "projected_500_min": it * 500 / 60, "run_total_s": total}


def matmul_floor(m: int, T: int = 2056, epochs: int = 10, minibatch: int = 64, obs: int = 19, act: int = 7,
                 hidden: int = 256, repeats: int = 3) -> float:
    """Seconds per iteration of the update's matrix products alone (both networks, forward + backward, m models),
    in the hand-written update's formulation ((in, out) weights): the linear second hidden layer folded into the
    output layer, V = W2 W3."""
    g = torch.Generator().manual_seed(0)
    nets = [[torch.randn(m, *s, generator=g) for s in ((obs, hidden), (hidden, hidden), (hidden, o))] for o in (act, 1)]
    x = torch.randn(m, minibatch, obs, generator=g)
    steps = epochs * -(-T // minibatch)

    def one_step():
        for w1, w2, w3 in nets:
            h1 = torch.bmm(x, w1)                            # forward: h1 = x W1, V = W2 W3, out = h1 V
            v = torch.bmm(w2, w3)
            out = torch.bmm(h1, v)
            s = torch.bmm(h1.transpose(1, 2), out)           # backward: S = h1^T g, dW3 = W2^T S, dW2 = S W3^T,
            torch.bmm(w2.transpose(1, 2), s)                 # dh1 = g V^T, dW1 = x^T dh1
            torch.bmm(s, w3.transpose(1, 2))
            torch.bmm(x.transpose(1, 2), torch.bmm(out, v.transpose(1, 2)))

    for _ in range(20):
        one_step()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            one_step()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="grasp", choices=sorted(registry.TASKS))
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--out", default="results/prcg_walltime.csv")
    args = ap.parse_args()
    torch.set_num_threads(1)
    res = [measure(args.task, "prcg", 4, args.iterations), measure(args.task, "rcg", 1, args.iterations),
           measure(args.task, "prcg", 4, args.iterations, workers=2),
           measure(args.task, "rcg", 1, args.iterations, threads=2),  # RCG given both cores: torch threads
           measure(args.task, "prcg", 4, args.iterations, plain=True)]  # the plain path the modules describe
    for r in res:
        r["update_matmul_floor_s"] = matmul_floor(r["m"] // r["workers"])  # each worker updates m / W models
        r["floor_500_min"] = (r["iteration_s"] - r["update_s"] + r["update_matmul_floor_s"]) * 500 / 60
    print(f"\n{'method':8s} {'m':>2s} {'W':>2s} {'thr':>3s} {'nearby':>8s} {'rollouts':>9s} {'filter':>7s} "
          f"{'update':>7s} {'iter':>7s} {'500 its':>8s} {'matmul floor':>13s} {'floor 500 its':>14s}")
    for r in res:
        print(f"{r['method']:8s} {r['m']:2d} {r['workers']:2d} {r['threads']:3d} {r['sample_nearby_s']:8.2f} "
              f"{r['rollouts_s']:9.2f} {r['start_filter_s']:7.2f} {r['update_s']:7.2f} {r['iteration_s']:7.2f} "
              f"{r['projected_500_min']:6.1f}min {r['update_matmul_floor_s']:12.2f}s "
              f"{r['floor_500_min']:11.1f}min")
    print(f"\nratio m=4 / m=1 per-iteration time (target <= 2.5): one process "
          f"{res[0]['iteration_s'] / res[1]['iteration_s']:.2f}; both on two cores (m=4 in two worker processes, "
          f"m=1 with two torch threads) {res[2]['iteration_s'] / res[3]['iteration_s']:.2f}\n"
          f"PRCG(4,20) 500 iterations projected: one process {res[0]['projected_500_min']:.1f} min, "
          f"two worker processes {res[2]['projected_500_min']:.1f} min (target < 10)\n"
          f"float32 floor with the update's matmuls alone: one process {res[0]['floor_500_min']:.1f} min, "
          f"two {res[2]['floor_500_min']:.1f} min\n"
          f"the fast path (lockstep walks and rollouts, batched update) against the plain path, PRCG(4,20) in one "
          f"process: {res[4]['iteration_s'] / res[0]['iteration_s']:.2f}x faster per iteration")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(res[0]))
        w.writeheader()
        w.writerows(res)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
