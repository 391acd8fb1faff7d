"""The GAN vs GAP experiment of notebook 00: runs of gap_toy.py over seeds and K, their files, and the readers.

Project dependencies: prcg_minimal.gap_toy; prcg_minimal.experiments.csvio.

    run_experiment(cfg, seeds, out_dir, ks)   GAN (K = 0) and GAP at each K, every seed: config.json, curves.csv,
                                              snapshots.csv in out_dir (results/gap_toy/), run folders in runs_dir
    load_curves(out_dir), load_snapshots(out_dir)
    python -m prcg_minimal.experiments.gap_eval --out results/gap_toy [--seeds 5] [--ks 100,500,2000]
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from prcg_minimal import gap_toy as gt
from prcg_minimal.experiments import csvio
from prcg_minimal.gap_toy import GapToyConfig


def write_run(run_dir: Path, cfg: GapToyConfig, seed: int, h: dict, pop: gt.Population) -> None:
    """A run folder: config.json, progress.csv (metrics per evaluation) and checkpoint.pt (tensors and plain values)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps({**asdict(cfg), "seed": seed}, indent=1))
    keys = ["step", "best", *[f"{k}_{i}" for k in (*gt.METRICS, "d_id") for i in range(cfg.m)]]
    rows = [dict(zip(keys, [h["step"][t], h["best"][t], *h["modes_covered"][t], *h["modes_reached"][t],
                            *[f"{q:.4f}" for q in h["hq_share"][t]], *h["d_id"][t]]))
            for t in range(len(h["step"]))]
    csvio.write_rows(run_dir / "progress.csv", rows)
    torch.save({"seed": seed, "step": h["step"][-1], "d_id": list(pop.d_id),
                "generators": [g.state_dict() for g in pop.G],
                "discriminators": [d.state_dict() for d in pop.D],
                "opt_G": [o.state_dict() for o in pop.opt_G],
                "opt_D": [o.state_dict() for o in pop.opt_D]}, run_dir / "checkpoint.pt")


def method_name(k: int) -> str:
    return "GAN" if k == 0 else f"GAP K={k}"


def run_experiment(cfg: GapToyConfig, seeds, out_dir, ks=None, runs_dir=None, snapshot_steps=None,
                   n_snapshot: int = 100, log=print) -> dict:
    """Train GAN (cfg with swap_every = 0: m independent GANs) and GAP at each K in ks (default
    (cfg.swap_every,)) for each seed. Writes to out_dir: config.json (cfg, seeds, ks, and at the end
    the wall and CPU time), curves.csv (method, seed, step, generator, METRICS..., selected) and
    snapshots.csv (first seed only: method, step, generator, x, y). Per-run folders with checkpoints
    go to runs_dir if given (keep them out of results/). Returns load_curves(out_dir)."""
    ks = [cfg.swap_every] if ks is None else [int(k) for k in ks]
    if not ks or min(ks) <= 0:
        raise ValueError(f"run_experiment: ks (GAP's K values) must be integers > 0, GAN uses 0; got {ks}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in seeds]
    if snapshot_steps is None:
        snapshot_steps = sorted({0, cfg.steps // 10, cfg.steps // 4, cfg.steps // 2, cfg.steps})
    meta = {**asdict(cfg), "seeds": seeds, "ks": ks, "snapshot_steps": list(snapshot_steps)}
    (out / "config.json").write_text(json.dumps(meta, indent=1))
    methods = {method_name(k): replace(cfg, swap_every=k) for k in [0, *ks]}
    wall, cpu0 = time.time(), time.process_time()
    curves, snapshots = [], []
    for seed in seeds:
        for name, c in methods.items():
            run = None if runs_dir is None else Path(runs_dir) / f"{name.replace(' ', '_')}_seed{seed}"
            cpu = time.process_time()
            h, pop = gt.train(c, seed, snapshot_steps if seed == seeds[0] else (), n_snapshot)
            if run is not None:
                write_run(run, c, seed, h, pop)
            for t, step in enumerate(h["step"]):
                for i in range(c.m):
                    curves.append({"method": name, "seed": seed, "step": step, "generator": i,
                                   "modes_covered": h["modes_covered"][t][i], "modes_reached": h["modes_reached"][t][i],
                                   "hq_share": f"{h['hq_share'][t][i]:.4f}", "selected": int(h["best"][t] == i)})
            for step, per_gen in h["snapshots"].items():
                for i, pts in enumerate(per_gen):
                    snapshots += [{"method": name, "step": step, "generator": i, "x": f"{x:.3f}", "y": f"{y:.3f}"}
                                  for x, y in pts]
            b, cov = h["best"][-1], h["modes_covered"][-1]
            log(f"{name} seed {seed}: final modes covered per generator {cov}, best {cov[b]} "
                f"(hq {h['hq_share'][-1][b]:.3f}); hq per generator {[round(q, 3) for q in h['hq_share'][-1]]}; "
                f"{time.process_time() - cpu:.0f} s CPU")
            # written after every run, so that an interrupted experiment leaves the runs it finished
            csvio.write_rows(out / "curves.csv", curves)
            csvio.write_rows(out / "snapshots.csv", snapshots)
    meta.update(wall_s=round(time.time() - wall), cpu_s=round(time.process_time() - cpu0))
    (out / "config.json").write_text(json.dumps(meta, indent=1))
    return load_curves(out)


def load_curves(out_dir) -> dict:
    """Read curves.csv into arrays. Returns {'steps': (T,), (method, view, metric): (rows, T)}, metric one
    of METRICS, view: 'per_generator' (rows = seeds x m, seed-major: every plain GAN or GAP member, for
    plots that show each one), 'member_mean' (rows = seeds: each run's mean over its m members) or 'best'
    (rows = seeds: the member picked on the selection batch). The m members of a run share its seed and,
    in GAP, each other's discriminators, so they are not independent: intervals go over the seed rows of
    'member_mean' or 'best', never over the rows of 'per_generator'."""
    with open(Path(out_dir) / "curves.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    steps = sorted({int(r["step"]) for r in rows})
    col = {s: j for j, s in enumerate(steps)}
    res: dict = {"steps": np.array(steps)}
    for method in sorted({r["method"] for r in rows}):
        mine = [r for r in rows if r["method"] == method]
        seeds = sorted({int(r["seed"]) for r in mine})
        gens = sorted({int(r["generator"]) for r in mine})
        for metric in gt.METRICS:
            per = np.full((len(seeds), len(gens), len(steps)), np.nan)
            best = np.full((len(seeds), len(steps)), np.nan)
            for r in mine:
                s, g, t = seeds.index(int(r["seed"])), int(r["generator"]), col[int(r["step"])]
                per[s, g, t] = float(r[metric])
                if r["selected"] == "1":
                    best[s, t] = float(r[metric])
            res[(method, "per_generator", metric)] = per.reshape(-1, len(steps))
            res[(method, "member_mean", metric)] = per.mean(axis=1)
            res[(method, "best", metric)] = best
    return res


def load_snapshots(out_dir) -> dict:
    """Read snapshots.csv: {(method, step, generator): (n, 2) array}."""
    pts: dict = {}
    with open(Path(out_dir) / "snapshots.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        key = (r["method"], int(r["step"]), int(r["generator"]))
        pts.setdefault(key, []).append((float(r["x"]), float(r["y"])))
    return {k: np.array(v) for k, v in pts.items()}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description="GAN vs GAP on a ring of Gaussians (the full experiment: "
                                "python -m prcg_minimal.experiments.gap_eval --out results/gap_toy)")
    p.add_argument("--out", default="results/gap_toy")
    p.add_argument("--runs", default=None, help="folder for per-run checkpoints (not results/)")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--steps", type=int, default=GapToyConfig.steps)
    p.add_argument("--ks", default="100,500,2000", help="GAP's K values, comma separated")
    a = p.parse_args(argv)
    run_experiment(GapToyConfig(steps=a.steps), range(a.seeds), a.out, [int(k) for k in a.ks.split(",")], a.runs)


if __name__ == "__main__":
    main()
