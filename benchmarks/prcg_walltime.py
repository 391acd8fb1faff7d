"""Wall time of PRCG iterations on the kinematic grasp task, broken into its parts: the one path against the pinned
commit's fast path, side by side in one run, and against the floor of the update's arithmetic.

For PRCG(4, 20) and RCG (m = 1), each in one process with one torch and one BLAS thread, it trains a few iterations
with the paper's settings (PPO batch 2056, N_new 200, N_old 100, M = 10,000 Brownian steps) from this checkout (the
one path: swap.py, rcg.py, lanes.py, ppo.py) and, with --pinned DIR, from a worktree of the pinned commit (its
prcg_minimal/fast/: lockstep walks and rollouts, the hand-written stacked update), each in a fresh subprocess. Per
iteration and summed over the models it reports SampleNearby (Procedure 1), the rollouts, the start evaluation and
filter (critic pass + Alg. 1 l. 10-12) and the PPO update (Alg. 1 l. 13-14). For the one path it also times PRCG(4,
20) with its learners in two worker processes (workers.py) and RCG with two torch threads (both cores for one model:
the fair baseline of the two-worker m=4 / m=1 ratio); with workers the parts are summed over both processes, so they
add up to more than the wall time. The first iteration is a warm-up and is left out of the means when there are at
least three. The configurations run round-robin, `--repeats` times, and each reports the median of its repeats (a
busy or throttled host moves single runs by a third).

    python benchmarks/prcg_walltime.py --pinned ../pinned [--task grasp] [--iterations 6] [--repeats 3]
                                       [--out results/prcg_walltime.csv]

The floor: the update's unavoidable arithmetic alone, the forward and backward matrix products of the m actors and
critics for one iteration's 10 epochs x 33 minibatches of 64, as bare batched matmuls in the chosen update's
formulation (ppo.ppo_update: nn.Linear's (out, in) layout, the linear second hidden layer folded into the output
layer; no loss, optimizer or data movement). The floor of an iteration is its measured non-update parts plus
that: the fastest this iteration could run in float32 on this core with this update. A second floor adds the
elementwise work no update with these networks and this optimizer avoids: one fused Adam step over the m models'
stacked parameters per minibatch and the tanh hidden layer's forward and backward (bare aten ops); it shows how
much of the 1.3x allowance over the first floor they use up.

Caveat: early iterations only. Later iterations differ (episodes get shorter as the policy succeeds sooner, which
makes rollouts and SampleNearby walks cheaper or dearer), so the projection to 500 iterations is a rough guide.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

from prcg_minimal.experiments import csvio

ROOT = Path(__file__).resolve().parents[1]

# What each checkout's subprocess runs: its own train_run, a few iterations, the history's timing columns as JSON.
_TRAIN = """
import json, sys, tempfile, torch
torch.set_num_threads({threads})
{imports}
with tempfile.TemporaryDirectory() as tmp:
    hist, _, _ = runs.train_run({task!r}, {method!r}, tmp, seed=0, m={m}, K=20, iterations=500, eval_every=0,
                                checkpoint_every=0, stop_after={iterations}, verbose=False, {path})
keys = [k for k in hist[0] if k.split("_")[0] in ("nearby", "rollout", "filter") or k in ("update_s", "time_s")]
print("ROWS" + json.dumps([{{k: r[k] for k in keys}} for r in hist]))
"""
_ONE_PATH = dict(imports="from prcg_minimal.experiments import runs", path="n_workers={workers}")
_PINNED = dict(imports="from prcg_minimal import runs\nfrom prcg_minimal.fast import FastPath",
               path="fast=FastPath(workers={workers})")


def measure(checkout: Path, pinned: bool, task: str, method: str, m: int, iterations: int, workers: int = 1,
            threads: int = 1) -> dict:
    """One timed run in a fresh subprocess of `checkout` (its own package first on the path)."""
    spec = _PINNED if pinned else _ONE_PATH
    code = _TRAIN.format(threads=threads, imports=spec["imports"], task=task, method=method, m=m,
                         iterations=iterations, path=spec["path"].format(workers=workers))
    t0 = time.time()
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", code], cwd=checkout, capture_output=True, text=True, env=env)
    if out.returncode:
        raise RuntimeError(f"the timed run in {checkout} failed:\n{out.stderr[-3000:]}")
    total = time.time() - t0
    hist = json.loads(out.stdout.split("ROWS", 1)[1])
    rows = hist[1:] if len(hist) >= 3 else hist
    part = lambda key: float(np.mean([sum(r[f"{key}_{n}"] for n in range(m)) for r in rows]))  # noqa: E731
    it = float(np.mean([r["time_s"] for r in rows]))
    return {"task": task, "method": method, "m": m, "checkout": "pinned fast path" if pinned else "one path",
            "workers": workers, "threads": threads, "iterations_timed": len(rows),
            "sample_nearby_s": part("nearby_s"), "rollouts_s": part("rollout_s"), "start_filter_s": part("filter_s"),
            "update_s": float(np.mean([r["update_s"] for r in rows])), "iteration_s": it,
            "projected_500_min": it * 500 / 60, "run_total_s": total}


def _best_seconds(one_step, steps: int, repeats: int) -> float:
    """The fastest of `repeats` timings of `steps` calls of one_step, after 20 warm-up calls."""
    for _ in range(20):
        one_step()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            one_step()
        best = min(best, time.perf_counter() - t0)
    return best


def matmul_floor(m: int, T: int = 2056, epochs: int = 10, minibatch: int = 64, obs: int = 19, act: int = 7,
                 hidden: int = 256, repeats: int = 3) -> float:
    """Seconds per iteration of the update's matrix products alone (both networks, forward + backward, m models),
    in ppo.ppo_update's formulation: weights (m, out, in) as nn.Linear stores them, the linear second hidden layer
    folded into the output layer, V = W3 W2."""
    g = torch.Generator().manual_seed(0)
    nets = [[torch.randn(m, *s, generator=g) for s in ((hidden, obs), (hidden, hidden), (o, hidden))] for o in (act, 1)]
    x = torch.randn(m, minibatch, obs, generator=g)
    steps = epochs * -(-T // minibatch)

    def one_step():
        for w1, w2, w3 in nets:
            h1 = torch.bmm(x, w1.transpose(1, 2))            # forward: h1 = x W1^T, V = W3 W2, out = h1 V^T
            v = torch.bmm(w3, w2)
            out = torch.bmm(h1, v.transpose(1, 2))
            dv = torch.bmm(out.transpose(1, 2), h1)          # backward: dV = g^T h1, dW3 = dV W2^T, dW2 = W3^T dV,
            torch.bmm(dv, w2.transpose(1, 2))                # dh1 = g V, dW1 = dh1^T x
            torch.bmm(w3.transpose(1, 2), dv)
            torch.bmm(torch.bmm(out, v).transpose(1, 2), x)

    return _best_seconds(one_step, steps, repeats)


def elementwise_floor(m: int, T: int = 2056, epochs: int = 10, minibatch: int = 64, obs: int = 19, act: int = 7,
                      hidden: int = 256, repeats: int = 3) -> float:
    """Seconds per iteration of the update's unavoidable elementwise work: torch.optim.Adam(fused=True) over the m
    actors' and critics' stacked parameters once per minibatch step, and tanh forward + backward of both networks'
    hidden layer (m, minibatch, hidden)."""
    g = torch.Generator().manual_seed(0)
    shapes = [(hidden, obs), (hidden,), (hidden, hidden), (hidden,), (act, hidden), (act,), (act,),
              (hidden, obs), (hidden,), (hidden, hidden), (hidden,), (1, hidden), (1,)]
    leaves = [torch.randn(m, *s, generator=g).requires_grad_() for s in shapes]
    for leaf in leaves:
        leaf.grad = 1e-3 * torch.randn(leaf.shape, generator=g)
    adam = torch.optim.Adam(leaves, lr=3e-4, fused=True)
    x = torch.randn(m, minibatch, hidden, generator=g)
    steps = epochs * -(-T // minibatch)

    def one_step():
        adam.step()
        for _ in range(2):  # actor and critic
            y = torch.tanh(x)
            torch.ops.aten.tanh_backward(x, y)

    return _best_seconds(one_step, steps, repeats)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pinned", default=None,
                    help="a worktree of the pinned commit (git worktree add ../pinned 8ba9314)")
    ap.add_argument("--task", default="grasp", choices=["grasp", "door", "key", "point"])
    ap.add_argument("--iterations", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="results/prcg_walltime.csv")
    args = ap.parse_args()
    torch.set_num_threads(1)
    configs = [(ROOT, False, "prcg", 4, 1, 1), (ROOT, False, "rcg", 1, 1, 1)]
    if args.pinned:
        pinned = Path(args.pinned).resolve()
        configs += [(pinned, True, "prcg", 4, 1, 1), (pinned, True, "rcg", 1, 1, 1)]
    configs += [(ROOT, False, "prcg", 4, 2, 1), (ROOT, False, "rcg", 1, 1, 2)]
    runs_of = {c: [] for c in configs}
    for rep in range(args.repeats):
        for c in configs:
            checkout, pin, method, m, workers, threads = c
            runs_of[c].append(measure(checkout, pin, args.task, method, m, args.iterations, workers, threads))
        print(f"repeat {rep + 1}/{args.repeats}: " + ", ".join(f"{r[-1]['checkout']} {r[-1]['method']} W{c[4]} "
                                                               f"t{c[5]} {r[-1]['iteration_s']:.2f} s"
                                                               for c, r in runs_of.items()), flush=True)
    res = []
    for reps in runs_of.values():  # the median repeat of each configuration, by its iteration time
        res.append({**sorted(reps, key=lambda r: r["iteration_s"])[len(reps) // 2], "repeats": len(reps)})
    for r in res:
        r["update_matmul_floor_s"] = matmul_floor(r["m"] // r["workers"])  # each worker updates m / W models
        r["floor_iteration_s"] = r["iteration_s"] - r["update_s"] + r["update_matmul_floor_s"]
        r["update_elementwise_floor_s"] = elementwise_floor(r["m"] // r["workers"])
        r["floor_with_elementwise_iteration_s"] = r["floor_iteration_s"] + r["update_elementwise_floor_s"]
    print(f"\n{'checkout':17s} {'method':6s} {'m':>2s} {'W':>2s} {'thr':>3s} {'nearby':>7s} {'rollouts':>8s} "
          f"{'filter':>6s} {'update':>6s} {'iter':>6s} {'500 its':>8s} {'floor':>6s} {'+elem':>6s}")
    for r in res:
        print(f"{r['checkout']:17s} {r['method']:6s} {r['m']:2d} {r['workers']:2d} {r['threads']:3d} "
              f"{r['sample_nearby_s']:7.2f} {r['rollouts_s']:8.2f} {r['start_filter_s']:6.2f} {r['update_s']:6.2f} "
              f"{r['iteration_s']:6.2f} {r['projected_500_min']:5.1f}min {r['floor_iteration_s']:6.2f} "
              f"{r['floor_with_elementwise_iteration_s']:6.2f}")
    by = {(r["checkout"], r["method"], r["workers"], r["threads"]): r for r in res}
    for method in ("prcg", "rcg"):
        o = by["one path", method, 1, 1]
        line = (f"{method.upper()} one path: iteration / floor {o['iteration_s'] / o['floor_iteration_s']:.2f}; "
                f"1.3 x floor leaves {0.3 * o['floor_iteration_s']:.2f} s over the matmuls, Adam and tanh take "
                f"{o['update_elementwise_floor_s']:.2f} s of it; iteration / (floor + Adam, tanh) "
                f"{o['iteration_s'] / o['floor_with_elementwise_iteration_s']:.2f}")
        if args.pinned:
            p = by["pinned fast path", method, 1, 1]
            line += f"; iteration / the pinned fast path's {o['iteration_s'] / p['iteration_s']:.2f}"
        print(line)
    w2, t2 = by["one path", "prcg", 2, 1], by["one path", "rcg", 1, 2]
    print(f"ratio m=4 / m=1 per-iteration time: one process "
          f"{by['one path', 'prcg', 1, 1]['iteration_s'] / by['one path', 'rcg', 1, 1]['iteration_s']:.2f}; "
          f"both on two cores (m=4 in two worker processes, m=1 with two torch threads) "
          f"{w2['iteration_s'] / t2['iteration_s']:.2f}\n"
          f"PRCG(4,20) 500 iterations projected: one process {by['one path', 'prcg', 1, 1]['projected_500_min']:.1f} "
          f"min, two worker processes {w2['projected_500_min']:.1f} min")
    csvio.write_rows(args.out, res)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
