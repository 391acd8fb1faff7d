"""A run folder: what the harness hangs on swap.train's Hooks (resume, evaluation, progress, checkpoints).

Project dependencies: prcg_minimal.swap (Hooks, state, restore); prcg_minimal.experiments.csvio (progress rows).

    RUN_DIR/config.json     the three configs, the seed and the code path (meta)
    RUN_DIR/progress.csv    one row per iteration: swap.log_row, the evaluation's columns, timings, ETA
    RUN_DIR/checkpoint.pt   swap.state(...) and meta, every checkpoint_every iterations and at the last one;
                            tensors and plain Python values only (torch.load(..., weights_only=True))

A resumed run (resume=True) loads checkpoint.pt into the fresh learners, refuses one written with another meta, and
ends bit-identical to an uninterrupted run. stop_after ends the call after that iteration, with a checkpoint.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from prcg_minimal import swap
from prcg_minimal.experiments import csvio, provenance


def save_checkpoint(state: dict, path) -> None:
    """torch.save to a temporary file beside `path`, then os.replace: a kill during the save leaves the last
    complete checkpoint in place (a save in place would leave a truncated file and lose the run)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def load_checkpoint(path) -> dict:
    """torch.load(path, weights_only=True); a truncated or foreign file raises one ValueError naming it."""
    try:
        return torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as err:  # torch raises RuntimeError, EOFError, UnpicklingError, KeyError... by the damage
        first = (str(err).strip().split(". ")[0].splitlines() or [type(err).__name__])[0][:120]
        raise ValueError(f"checkpoint {path} is corrupt or not a checkpoint ({first}); delete it to restart "
                         "the run") from None


def run_meta(cfg, rcg_cfg, ppo_cfg, seed: int, workers: int = 1) -> dict:
    """config.json and the checkpoint's meta, in plain JSON types (so that a loaded checkpoint's copy compares
    equal): the three configs, the seed and the code path: "lanes" (the one path: walks and rollouts side by side,
    the batched update), with the worker processes where there are several (a checkpoint resumes only with the
    worker count that wrote it: the batched update over fewer models rounds differently)."""
    path = "lanes" + (f"+{workers} workers" if workers > 1 else "")
    return json.loads(json.dumps({"prcg": asdict(cfg), "rcg": asdict(rcg_cfg), "ppo": asdict(ppo_cfg), "seed": seed,
                                  "path": path}))


class RunFolder(swap.Hooks):
    """swap.Hooks for a run folder. evaluate_fn(learners) -> extra columns, every eval_every iterations and at the
    last (0: never); checkpoint_every 0 writes only at the end. out_dir None keeps everything in memory (the
    evaluation, timings and progress lines without any file; no resume). run_info: the task's record for run.json,
    which begin() writes with the provenance of this start or resume (provenance.training_record)."""

    def __init__(self, out_dir, cfg, meta: dict, resume: bool = False, evaluate_fn=None, eval_every: int = 0,
                 checkpoint_every: int = 25, stop_after: int | None = None, verbose: bool = True,
                 run_info: dict | None = None):
        for name, value in (("eval_every", eval_every), ("checkpoint_every", checkpoint_every)):
            if value < 0:
                raise ValueError(f"{name} must be >= 0; got {value}")
        if out_dir is None and resume:
            raise ValueError("resume needs a run folder (out_dir)")
        self.out = Path(out_dir) if out_dir is not None else None
        self.cfg, self.meta, self.resume = cfg, meta, resume
        self.evaluate_fn, self.eval_every, self.checkpoint_every = evaluate_fn, eval_every, checkpoint_every
        self.last = min(cfg.iterations, stop_after) if stop_after else cfg.iterations
        self.verbose, self.times, self.run_info = verbose, [], run_info

    def begin(self, learners, team_rng, exchange) -> list:
        history = []
        if self.resume:
            if not (self.out / "checkpoint.pt").exists():
                raise FileNotFoundError(f"resume: no checkpoint.pt in {self.out}")
            ck = load_checkpoint(self.out / "checkpoint.pt")
            if ck["meta"] != self.meta:
                raise ValueError(f"resume: {self.out}/checkpoint.pt was written with another config, seed or path")
            history = swap.restore(ck, self.cfg, learners, team_rng, exchange)
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            (self.out / "config.json").write_text(json.dumps(self.meta, indent=1))
            if self.run_info is not None:  # the commit and versions of every start or resume
                rj = self.out / "run.json"
                previous = json.loads(rj.read_text()) if self.resume and rj.exists() else None
                rj.write_text(json.dumps({**self.run_info, **provenance.training_record(previous, len(history))},
                                         indent=1))
        self.t_run = self.t_last = time.time()
        self.first = len(history) + 1
        return history

    def end_iteration(self, history, team, team_rng, exchange) -> bool:
        row, it = history[-1], history[-1]["iteration"]
        self.times.append(time.time() - self.t_last)  # Alg. 1's work only: evaluation and saving come after
        if self.evaluate_fn is not None and self.eval_every and (it % self.eval_every == 0
                                                                 or it == self.cfg.iterations):
            row.update(self.evaluate_fn(team.local()))
        row.update(time_s=self.times[-1], steps_per_s=row["env_steps"] / self.times[-1],
                   eta_s=float(np.mean(self.times)) * (self.cfg.iterations - it))
        if self.verbose:
            print(swap.progress_line(row, self.cfg, row["time_s"], row["eta_s"]), flush=True)
        if self.out is not None:
            csvio.write_rows(self.out / "progress.csv", history)
        if self.out is not None and (it == self.last or (self.checkpoint_every and it % self.checkpoint_every == 0)):
            save_checkpoint({"meta": self.meta, **swap.state(history, team.local(), team_rng, exchange)},
                            self.out / "checkpoint.pt")
        if it == self.last and self.verbose:
            print(f"done: {it - self.first + 1} iterations in this call, {time.time() - self.t_run:.0f} s", flush=True)
        self.t_last = time.time()
        return it == self.last
