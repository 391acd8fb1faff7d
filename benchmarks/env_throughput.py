"""Env throughput of the KUKA tasks (the speed targets: docs/design.md, "Tasks and the two fidelities").

Dependencies: numpy, envs.kuka_envs.

Env steps/s and episodes/s under uniform random actions from the default start, T_max = 10, for each
task x fidelity, best of 3 runs taken in turns (the machine may be shared: load only ever slows a run, and
taking the fidelities in turns exposes both to the same spells of load); also the state-steps/s of the
kinematic batch_step on 1000 states (fast/lockstep.py). Prints the kinematic / physics ratio last
(targets: >= 20x, and >= 5,000 kinematic steps/s on grasp).

    python benchmarks/env_throughput.py [--quick]
Writes results/env_speed.csv (--quick writes to results/tmp/).
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from envs.kuka_envs import KukaDoorEnv, KukaGraspEnv, KukaKeyEnv

TASKS = {"grasp": KukaGraspEnv, "door": KukaDoorEnv, "key": KukaKeyEnv}
ROOT = Path(__file__).resolve().parents[1]


def speed_pair(cls, n_kin: int, n_phys: int, repeats: int = 3) -> tuple[tuple, tuple]:
    """Best of `repeats` runs per fidelity, (env steps/s, episodes/s) each, the two fidelities run in turns.

    Best-of, because the machine is shared (other processes only ever slow a run down); in turns, so that
    both fidelities see the same spells of load and their ratio means something."""
    kin, phys = [], []
    for _ in range(repeats):
        kin.append(_speed_once(cls, "kinematic", n_kin, 0))
        phys.append(_speed_once(cls, "physics", n_phys, 0))
    return max(kin), max(phys)


def _speed_once(cls, fidelity: str, n_steps: int, seed: int) -> tuple[float, float]:
    env = cls(fidelity=fidelity)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (n_steps, 7)).astype(np.float32)
    env.reset(seed=seed)
    episodes, t_ep = 0, 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, _, _ = env.step(a)
        t_ep += 1
        if terminated or t_ep == 10:
            env.reset()
            episodes, t_ep = episodes + 1, 0
    dt = time.perf_counter() - t0
    env.close()
    return n_steps / dt, episodes / dt


def batch_speed(cls, n_rows: int = 1000, n_iter: int = 20, seed: int = 0) -> float:
    """State-steps per second of the kinematic batch_step (fast/lockstep.py) on n_rows states."""
    env = cls()
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    s = env.goal_starts()[rng.integers(len(env.goal_starts()), size=n_rows)]
    t0 = time.perf_counter()
    for _ in range(n_iter):
        s = env.batch_step(s, rng.uniform(-1, 1, (n_rows, 7)))[0]
    return n_rows * n_iter / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small numbers; writes to results/tmp/")
    args = ap.parse_args()
    out = ROOT / "results" / ("tmp" if args.quick else "")
    out.mkdir(parents=True, exist_ok=True)
    n_kin, n_phys = (500, 50) if args.quick else (20000, 1000)

    rows = []
    for name, cls in TASKS.items():
        kin, phys = speed_pair(cls, n_kin, n_phys)
        for fid, (sps, eps), n in (("kinematic", kin, n_kin), ("physics", phys, n_phys)):
            rows.append({"task": name, "fidelity": fid, "steps": n, "steps_per_s": round(sps, 1),
                         "episodes_per_s": round(eps, 1), "kin_over_phys": round(kin[0] / phys[0], 1)})
            print(f"{name:6s} {fid:9s} {sps:9.1f} steps/s {eps:8.1f} episodes/s")
        n_it = 5 if args.quick else 20
        bsps = max(batch_speed(cls, n_iter=n_it) for _ in range(3))
        rows.append({"task": name, "fidelity": "kinematic batch_step x1000", "steps": 1000 * n_it,
                     "steps_per_s": round(bsps, 1), "episodes_per_s": "",
                     "kin_over_phys": round(bsps / phys[0], 1)})
        print(f"{name:6s} batch_step on 1000 states: {bsps:9.1f} state-steps/s")
    with open(out / "env_speed.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    for r in rows[::3]:
        print(f"ratio kinematic/physics steps/s, {r['task']}: {r['kin_over_phys']}x")


if __name__ == "__main__":
    main()
