"""Seconds per env step of the README's own-task example (PRCG(2,5) on InvertedPendulum-v5 wrapped by
envs/start_state.py), this checkout against another revision, side by side in one run.

For each checkout the files the README copies (swap.py, rcg.py, ppo.py, evaluate.py, lanes.py where the revision
has it, and envs/start_state.py) are written into an empty folder (`git show REV:path`; this checkout's working
tree for "this"), and a fresh subprocess there, with one torch and one BLAS thread, trains the README's env and
config for a few iterations. Every env step is counted, whatever path takes it: StartStateEnv.step calls and the
rows of StartStateEnv.batch_step (SampleNearby's walks, the rollouts, the evaluations), but not the steps of the
construction check, whose time is counted all the same; torch's one-time import of its optimizers (seconds, the
same in every checkout) happens before the clock starts. Reported per
checkout: the training's wall and CPU seconds, the env steps, microseconds per env step (wall and CPU), and the
parts (SampleNearby, rollouts, filter, update) as the history times them. The env is built as the README builds
it; where the checkout's StartStateEnv takes is_terminal it gets the pendulum's own rule (|qpos[1]| > 0.2, as
InvertedPendulum-v5's step decides), which turns on the batched stepping through mujoco.rollout; `--no-batch`
leaves it out, to time this checkout's copies path. The configurations run round-robin, `--repeats` times; each
reports its median repeat by CPU seconds per env step.

    python benchmarks/own_task_speed.py --baseline REV [--iterations 4] [--repeats 3] [--out results/own_task_speed.csv]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from prcg_minimal.experiments import csvio

ROOT = Path(__file__).resolve().parents[1]
FILES = ["prcg_minimal/swap.py", "prcg_minimal/rcg.py", "prcg_minimal/ppo.py", "prcg_minimal/evaluate.py",
         "prcg_minimal/lanes.py", "envs/start_state.py"]

_TRAIN = """
import sys
sys.modules["prcg_minimal"] = None  # the copies beside this script, never an installed package (ImportError)
import inspect, json, time
import gymnasium as gym, numpy as np, torch
import rcg, swap
import start_state
from start_state import StartStateEnv
torch.set_num_threads(1)
torch.optim.Adam([torch.zeros(1, requires_grad=True)])  # torch's one-time import of its optimizers, untimed
steps, checking = [0], [False]
step = StartStateEnv.step
def counted_step(self, action):
    steps[0] += not checking[0]
    return step(self, action)
StartStateEnv.step = counted_step
if hasattr(StartStateEnv, "batch_step"):
    batch_step, check = StartStateEnv.batch_step, StartStateEnv._check_batching
    def counted_batch_step(self, states, actions):
        steps[0] += 0 if checking[0] else len(states)
        return batch_step(self, states, actions)
    def uncounted_check(self, *args, **kw):  # the construction check's steps are timed, not counted
        checking[0] = True
        try:
            return check(self, *args, **kw)
        finally:
            checking[0] = False
    StartStateEnv.batch_step, StartStateEnv._check_batching = counted_batch_step, uncounted_check
batch = {batch} and "is_terminal" in inspect.signature(StartStateEnv).parameters
def env_fn():
    base = gym.make("InvertedPendulum-v5").unwrapped
    upright = np.zeros(base.model.nq + base.model.nv)
    tilted = {{lvl: np.array([0.0, a, 0.0, 0.0]) for lvl, a in (("near", 0.07), ("mid", 0.1), ("far", 0.14))}}
    more = {{"is_terminal": lambda env: abs(env.state()[1]) > 0.2}} if batch else {{}}
    return gym.wrappers.TimeLimit(StartStateEnv(
        base, goal_states=[upright], eval_starts=tilted, perturb_scale=0.02,
        is_success=lambda env: abs(env.state()[1]) < 0.05, **more), max_episode_steps=50)
wall, cpu = time.perf_counter(), time.process_time()
hist, learners = swap.train(swap.PRCGConfig(m=2, K=5, iterations={iterations}), env_fn, seed=0,
                            rcg_cfg=rcg.RCGConfig(), verbose=False)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
part = lambda key: sum(r.get(f"{{key}}_{{n}}", 0.0) for r in hist for n in range(2))
print("ROW" + json.dumps({{"batched": bool(batch), "wall_s": wall, "cpu_s": cpu, "env_steps": steps[0],
                          "sample_nearby_s": part("nearby_s"), "rollouts_s": part("rollout_s"),
                          "start_filter_s": part("filter_s"), "update_s": sum(r["update_s"] for r in hist)}}))
"""


def copies(rev: str | None, folder: Path) -> None:
    """The README's files of revision `rev` (None: this working tree) into `folder`, flat."""
    for path in FILES:
        if rev is None:
            src = ROOT / path
            text = src.read_text() if src.exists() else None
        else:
            out = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=ROOT, capture_output=True, text=True)
            text = out.stdout if out.returncode == 0 else None
        if text is not None:
            (folder / Path(path).name).write_text(text)


def measure(rev: str | None, iterations: int, batch: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        copies(rev, Path(tmp))
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
               "PYTHONPATH": ""}
        code = _TRAIN.format(iterations=iterations, batch=batch)
        out = subprocess.run([sys.executable, "-c", code], cwd=tmp, capture_output=True, text=True, env=env)
    if out.returncode:
        raise RuntimeError(f"the timed run of {rev or 'this checkout'} failed:\n{out.stderr[-3000:]}")
    row = json.loads(out.stdout.split("ROW", 1)[1])
    return {"checkout": rev or "this", **row, "us_per_step_wall": 1e6 * row["wall_s"] / row["env_steps"],
            "us_per_step_cpu": 1e6 * row["cpu_s"] / row["env_steps"], "iterations": iterations}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", required=True, help="the git revision to compare against")
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-batch", action="store_true", help="also time this checkout without is_terminal")
    ap.add_argument("--out", default="results/own_task_speed.csv")
    args = ap.parse_args()
    configs = [(None, True), (args.baseline, True)] + ([(None, False)] if args.no_batch else [])
    runs_of = {c: [] for c in configs}
    for rep in range(args.repeats):
        for c in configs:
            runs_of[c].append(measure(c[0], args.iterations, c[1]))
        print(f"repeat {rep + 1}/{args.repeats}: " + ", ".join(
            f"{r[-1]['checkout']}{'' if r[-1]['batched'] else ' (copies)'} {r[-1]['us_per_step_cpu']:.0f} us/step CPU"
            for r in runs_of.values()), flush=True)
    res = [{**sorted(r, key=lambda x: x["us_per_step_cpu"])[len(r) // 2], "repeats": len(r)}
           for r in runs_of.values()]
    print(f"{'checkout':>12s} {'batched':>7s} {'steps':>7s} {'wall s':>7s} {'CPU s':>6s} {'us/step wall':>12s} "
          f"{'us/step CPU':>11s} {'nearby':>6s} {'rollout':>7s} {'update':>6s}")
    for r in res:
        print(f"{r['checkout'][:12]:>12s} {str(r['batched']):>7s} {r['env_steps']:7d} {r['wall_s']:7.1f} "
              f"{r['cpu_s']:6.1f} {r['us_per_step_wall']:12.1f} {r['us_per_step_cpu']:11.1f} "
              f"{r['sample_nearby_s']:6.1f} {r['rollouts_s']:7.1f} {r['update_s']:6.1f}")
    this, base = res[0], res[1]
    print(f"seconds per env step, {args.baseline} / this checkout: CPU "
          f"{base['us_per_step_cpu'] / this['us_per_step_cpu']:.2f}x, wall "
          f"{base['us_per_step_wall'] / this['us_per_step_wall']:.2f}x")
    csvio.write_rows(ROOT / args.out, res)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
