"""`reproduce FIGURE --backend ray`: the runs of a figure as Ray tasks, on one machine or a cluster.

Project dependencies: prcg_minimal.experiments.reproduce (train, export and the aggregation); ray, imported inside the
functions (requirements-cluster.txt), so that no other module needs it and this file imports without it.

The unit of work is the run (one method, task and seed); the m learners inside a run stay in one process.

    driver (this process)                               a Ray worker, one task per run
    for each run not yet in results/runs/:   ----->     reproduce.train(spec, RUNS)    resumes RUNS/NAME's
        submit run_task(spec)                                                          checkpoint if any
                                                        reproduce.export(spec, ..., a temporary results root)
    as each task finishes (ray.wait):        <-----     the run's small files, as bytes
        write results/runs/NAME/*, print one line (name, wall time, runs left, ETA)
    when all are in: reproduce.reproduce(figure, train_runs=False): the same tables and PNGs as the serial backend

Workers need no shared disk for results: the driver writes results/ itself. Checkpoints go under RUNS (--runs),
which must be a path every node sees (an NFS mount, say) for a retried task to resume: Ray retries a task whose
worker died (max_retries), and the retry resumes from the run's last checkpoint (every `checkpoint_every`
iterations) and ends with the numbers of an uninterrupted run (resume is bit-identical). Where RUNS is a node's
local disk, a retry on another node starts the run again from iteration 1 (same numbers, more time).
The same seeds give the same CSV files as the serial backend, byte for byte, except the wall-time columns.
"""
from __future__ import annotations

import tempfile
import time
from dataclasses import asdict
from pathlib import Path

from prcg_minimal.experiments import registry, reproduce


def run_task(fields: dict, runs_root: str, episodes: int, physics_episodes: int, eval_episodes: int,
             checkpoint_every: int, threads: int = 1) -> dict:
    """One run, inside a Ray worker: train (or resume) into runs_root, export to a temporary folder, and return
    {"name", "files": {file name: bytes}, "wall_s"}."""
    import torch

    torch.set_num_threads(threads)
    spec = registry.RunSpec(**fields)
    t0 = time.time()
    while not reproduce.train(spec, Path(runs_root), eval_episodes, verbose=False, checkpoint_every=checkpoint_every):
        time.sleep(2.0)  # a live process holds the run's lock (a driver's serial call, say): wait for it
    with tempfile.TemporaryDirectory() as tmp:
        reproduce.export(spec, Path(runs_root) / spec.name, Path(tmp), episodes, physics_episodes, verbose=False)
        folder = Path(tmp) / "runs" / spec.name
        files = {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}
    return {"name": spec.name, "files": files, "wall_s": time.time() - t0}


def reproduce_ray(figure: str, seeds: int = 3, tasks=None, runs_root="runs/full", results_root="results",
                  episodes: int = 100, physics_episodes: int = 20, eval_episodes: int = 10,
                  iterations: int | None = None, tiny: bool = False, first_seed: int = 0, address: str | None = None,
                  cpus_per_run: int = 1, num_cpus: int | None = None, checkpoint_every: int = 25,
                  max_retries: int = 3, verbose: bool = True) -> dict:
    """Train and export every run of `figure` not yet in results_root/runs/ as one Ray task each, then write the
    figure's tables and PNGs as reproduce.reproduce does. address None starts a local Ray for this call (num_cpus
    CPUs, default all); "auto" or "HOST:PORT" joins a running cluster. cpus_per_run: CPUs Ray reserves per run
    (and torch threads inside it)."""
    try:
        import ray
    except ImportError as err:
        raise ValueError("--backend ray needs ray: pip install -r requirements-cluster.txt") from err
    if cpus_per_run < 1:
        raise ValueError(f"cpus_per_run must be >= 1; got {cpus_per_run}")
    results_root, runs_root = Path(results_root), Path(runs_root).resolve()
    todo = [s for s in reproduce.specs(figure, seeds, tasks, iterations, tiny, first_seed)
            if not (results_root / "runs" / s.name / "summary.json").exists()]
    started_here = not ray.is_initialized()
    if started_here:
        kw = {"num_cpus": num_cpus} if address is None else {"address": address}
        ctx = ray.init(**kw, log_to_driver=False, include_dashboard=None)
        url = getattr(ctx, "dashboard_url", None)
        if verbose:
            print(f"[{figure}] Ray: {ray.cluster_resources().get('CPU', 0):.0f} CPUs"
                  + (f", dashboard at http://{url}" if url else ", no dashboard (pip install 'ray[default]')"),
                  flush=True)
    try:
        task = ray.remote(num_cpus=cpus_per_run, max_retries=max_retries)(run_task)
        pending = {task.remote(asdict(s), str(runs_root), episodes, physics_episodes, eval_episodes,
                               checkpoint_every, cpus_per_run): s for s in todo}
        t0, n_done = time.time(), 0
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            spec = pending.pop(ready[0])
            out = ray.get(ready[0])
            folder = results_root / "runs" / out["name"]
            folder.mkdir(parents=True, exist_ok=True)
            for name, data in out["files"].items():
                (folder / name).write_bytes(data)
            n_done += 1
            if verbose:
                eta = (time.time() - t0) / n_done * len(pending)
                print(f"[{figure}] {spec.name}: {out['wall_s'] / 60:.1f} min; {len(pending)} runs left, "
                      f"ETA {eta / 60:.1f} min", flush=True)
    finally:
        if started_here:
            ray.shutdown()
    return reproduce.reproduce(figure, seeds, tasks, train_runs=False, runs_root=runs_root, results_root=results_root,
                               episodes=episodes, physics_episodes=physics_episodes, iterations=iterations, tiny=tiny,
                               first_seed=first_seed, verbose=verbose)
