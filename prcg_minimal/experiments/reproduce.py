"""`python -m prcg_minimal reproduce FIGURE`: train (or resume) the runs behind one figure, evaluate them, and
write the figure's small tables and PNGs to results/.

Project dependencies: prcg_minimal.evaluate; prcg_minimal.experiments.registry (figures, run names), .runs,
.report (the tables and figures), .agreement (the fidelities on the same episodes), .checkpoints, .csvio,
.policy_file (the exported policies), .provenance (provenance.json of every export).

    FIGURE               runs, per task and seed                                           notebook
    rcg_bias             RCG (grasp only)                                                  03
    initial_positions    RCG, PRCG(2,20), PRCG(4,20), and the control RCG best-of-4        04
    learning_curves      RCG, PRCG(2,20), PRCG(4,20), ensemble of 2 RCG, ARCG(2,10),        05
                         and RCG best-of-4 (4 RCG models, no swap, best on the selection set)
    parameter_search     RCG and PRCG(4,K), K in 5, 10, 20, 50; 100 iterations             06
    training_strategies  PRCG(4,20), PRCG(4,20)-i, PRCG(4,20)-ci, RCG(4)-ci               07

Iterations are the paper's (grasp 500, door and key 200) unless the figure fixes them. Figures share runs:
a run is identified by its task, method, m, K, iterations and seed, and lives in two places:
    runs/full/NAME/       config.json, progress.csv, checkpoint.pt: everything needed to resume (not committed)
    results/runs/NAME/    curves.csv (reported policy's success every 10 iterations), pool.csv (good starts:
                          gripper position, iteration found, model; a subsample of at most 2000), final.csv
                          (every policy of the run, 100 test episodes per experiment in kinematic and 20 in
                          physics fidelity, outcome by outcome, with its selection score), policies.npz (the
                          final actors, folded: policy_file.py), summary.json (wall time, env steps, coverage),
                          provenance.json (configs, the task's predicate tolerances, training and export commits,
                          package versions: provenance.py)
and results/FIGURE/ holds the figure's aggregate tables (IQM and 95% bootstrap interval over runs, each run
scored first), the paper's claims as differences, and PNGs (report.py). A reproduction can be interrupted: kill it
at any time; the next call resumes each run from its last checkpoint (every 25 iterations) and skips what is
finished or already exported to results/runs/ (all a clean clone has: delete results/runs/NAME to redo
one). Two processes (one per core; --first-seed) can share a figure: a lock file per run folder keeps them
off each other's runs. The tables aggregate every exported seed of the figure's runs, also those past --seeds.

Reported policy (the curves and tables): best of the m models on the selection set for RCG/PRCG and its
variants, the combined policy for the ensemble, the global model for ARCG (runs.reported_policy).

Coverage (Q1, "learned initial positions are more uniform and expand further"), per run, from its pools (final,
and restricted to the starts found by iteration 50, 100, 200, ...: how fast the curriculum spreads):
    reference set  the gripper positions of 600 test-like starts: 200 variable starts (eval_start) at each of
                   near, mid, far, drawn from a fixed seed (the region the six experiments start from)
    coverage       share of the reference set within COVER_RADIUS of the gripper position of some good start
                   (all m models' pools together; and the mean over models of each model's own coverage)
    reach          the 90th percentile and the maximum distance of good starts from the goal's gripper position
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from prcg_minimal import evaluate
from prcg_minimal.experiments import agreement, checkpoints, csvio, policy_file, provenance, registry, report, runs
from prcg_minimal.experiments.registry import FIGURES, RunSpec

COVER_RADIUS = 0.05  # metres (grasp/door/key) or units of the point task
POOL_ROWS = 2000     # good starts kept in results/runs/NAME/pool.csv (a uniform subsample, split over the pools)
COVER_AT = (50, 100, 200, 300, 400)  # coverage and reach also of the starts found by these iterations
SUMMARY_VERSION = 3  # summary.json's layout; a summary of another layout is recomputed from the checkpoint


def specs(figure: str, seeds: int = 3, tasks=None, iterations: int | None = None, tiny: bool = False,
          first_seed: int = 0) -> list:
    """The runs of a figure, ordered seed-major so that a partial reproduction has every method at low seeds."""
    if figure not in FIGURES:
        raise ValueError(f"figure must be one of {sorted(FIGURES)}; got {figure!r}")
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1; got {seeds}")
    fig = FIGURES[figure]
    tasks = tuple(tasks) if tasks else fig["tasks"]
    bad = [t for t in tasks if t not in registry.TASKS]
    if bad:
        raise ValueError(f"tasks must be among {sorted(registry.TASKS)}; got {bad}")
    if not 0 <= first_seed < seeds:
        raise ValueError(f"first_seed must be in [0, seeds); got {first_seed} with seeds={seeds}")
    if iterations is not None and iterations < 1:
        raise ValueError(f"iterations must be >= 1; got {iterations}")
    return [RunSpec(t, meth, m, K, iterations or fig.get("iterations") or registry.PAPER_ITERATIONS[t], s, tiny)
            for s in range(first_seed, seeds) for t in tasks for meth, m, K in fig["methods"]]


# ---------------------------------------------------------------------------------------------------
# One run: train or resume, then export its small results
# ---------------------------------------------------------------------------------------------------
_CK_ITERATION: dict = {}


def _finished(run_dir: Path, spec: RunSpec) -> bool:
    """Whether run_dir's checkpoint has reached spec.iterations. A checkpoint holds the whole history and pools
    (tens of MB); its iteration is remembered per (path, mtime) so one reproduce call loads each file once here."""
    ck = run_dir / "checkpoint.pt"
    if not ck.exists():
        return False
    key = (str(ck), ck.stat().st_mtime_ns)
    if key not in _CK_ITERATION:
        _CK_ITERATION[key] = checkpoints.load_checkpoint(ck)["iteration"]
    return _CK_ITERATION[key] >= spec.iterations


def _lock(run_dir: Path) -> bool:
    """Claim run_dir for this process (run_dir/.lock holds the pid); False if a live process holds it. Lets
    several `reproduce` processes (one per core) work through the same figures without training a run twice."""
    run_dir.mkdir(parents=True, exist_ok=True)
    lock = run_dir / ".lock"
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                pid = int(lock.read_text() or 0)
                os.kill(pid, 0)  # raises if no such process
                return pid == os.getpid()
            except (ValueError, ProcessLookupError, FileNotFoundError):
                lock.unlink(missing_ok=True)  # stale: its process is gone
                continue
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return True
    return False


def train(spec: RunSpec, runs_root: Path, eval_episodes: int = 10, verbose: bool = True,
          checkpoint_every: int = 25) -> bool:
    """Train spec into runs_root/NAME, resuming from its checkpoint if one exists (written every checkpoint_every
    iterations and at the end). Returns whether it is finished (False: another process is training it)."""
    run_dir = Path(runs_root) / spec.name
    if _finished(run_dir, spec):
        return True
    if not _lock(run_dir):
        if verbose:
            print(f"== {spec.name}: another process is training it; skipped", flush=True)
        return False
    try:
        resume = (run_dir / "checkpoint.pt").exists()
        if verbose:
            print(f"== {spec.name}: {'resume' if resume else 'start'} ({spec.label}, {spec.iterations} iterations)",
                  flush=True)
        runs.train_run(spec.task, spec.method, run_dir, seed=spec.seed, m=spec.m, K=spec.K,
                       iterations=spec.iterations, resume=resume, eval_every=min(10, spec.iterations),
                       eval_episodes=eval_episodes, checkpoint_every=checkpoint_every, tiny=spec.tiny, verbose=verbose,
                       rcg_overrides=spec.rcg_overrides)
    finally:
        (run_dir / ".lock").unlink(missing_ok=True)
    return True


_REFERENCE: dict = {}


def reference_positions(task: str, n_per_level: int = 200) -> np.ndarray:
    """(3 * n_per_level, D) gripper positions of variable test-like starts at near, mid and far (fixed seed)."""
    if task not in _REFERENCE:
        env = registry.env_fn_for(task)()
        rng = np.random.default_rng(3 * 10**6)  # disjoint from training, test and selection seeds
        starts = [env.unwrapped.eval_start(lv, True, rng) for lv in ("near", "mid", "far") for _ in range(n_per_level)]
        env.close()
        _REFERENCE[task] = runs.start_positions(task, starts)
    return _REFERENCE[task]


def coverage(positions: np.ndarray, reference: np.ndarray, radius: float = COVER_RADIUS) -> float:
    """Share of reference points within `radius` of some point of `positions` ((N, D) and (R, D))."""
    if len(positions) == 0:
        return 0.0
    d2 = ((reference[:, None, :] - positions[None, :, :]) ** 2).sum(-1)  # (R, N)
    return float((d2.min(1) <= radius ** 2).mean())


def _pool_metrics(spec: RunSpec, ck: dict, out: Path) -> dict:
    """pool.csv and the Q1 numbers: coverage and reach of the final pools, and of the starts found by
    iteration t for t in COVER_AT (how fast the curriculum expands)."""
    pools = ck["learners"][:1] if spec.method.endswith("-ci") else ck["learners"]  # -ci: one shared pool
    ref, target = reference_positions(spec.task), runs.target_position(spec.task)
    pos_rows, per_model, all_pos, all_found, keep_rng = [], [], [], [], np.random.default_rng(0)
    for n, sd in enumerate(pools):
        pos = runs.start_positions(spec.task, sd["pool"]["starts"].numpy())
        found = sd["pool"]["found"].numpy()
        all_pos.append(pos), all_found.append(found)
        per_model.append(coverage(pos, ref))
        # the CSV keeps a uniform subsample (the metrics use every start): pools reach thousands of starts
        keep = np.sort(keep_rng.permutation(len(pos))[:POOL_ROWS // len(pools)])
        pos_rows += [{"model": n, **{c: round(float(v), 4) for c, v in zip("xyz", pos[i])}, "found": int(found[i])}
                     for i in keep]
    csvio.write_rows(out / "pool.csv", pos_rows)
    all_pos, all_found = np.concatenate(all_pos), np.concatenate(all_found)
    dist = np.linalg.norm(all_pos - target, axis=1)
    at = [t for t in COVER_AT if t < ck["iteration"]] + [ck["iteration"]]
    return {"pool_sizes": [len(sd["pool"]["found"]) for sd in pools],
            "coverage_union": coverage(all_pos, ref), "coverage_mean_model": float(np.mean(per_model)),
            "reach_p90": float(np.percentile(dist, 90)), "reach_max": float(dist.max()),
            "coverage_at": {str(t): coverage(all_pos[all_found <= t], ref) for t in at},
            "reach_p90_at": {str(t): float(np.percentile(dist[all_found <= t], 90)) for t in at}}


def run_actors(method: str, agents: list, exchange=None) -> tuple[dict, dict]:
    """The actors and combined policies a method is judged by, as policy_file.save takes them: each model
    "0".."m-1", the ensemble's "ens" = mean of all its models, ARCG's global model "global"."""
    actors = {str(n): a.actor for n, a in enumerate(agents)}
    kind = registry.method(method).reported
    combined = {registry.REPORTED_NAME[kind]: list(actors)} if kind == "ensemble" else {}
    if kind == "global":
        actors[registry.REPORTED_NAME[kind]] = exchange.global_agent(agents[0]).actor
    return actors, combined


def _write_policies(spec: RunSpec, run_dir: Path, out: Path, chosen: str) -> None:
    """out/policies.npz: the run's final actors, folded and small (policy_file.py), so that anyone can re-evaluate,
    render or re-select them without the checkpoint."""
    ld = runs.load_run(run_dir)
    ld.env.close()
    actors, combined = run_actors(spec.method, ld.agents, ld.exchange)
    meta = {"task": spec.task, "method": spec.method, "label": spec.label, "m": spec.m, "K": spec.K,
            "seed": spec.seed, "iteration": ld.checkpoint["iteration"], "reported": chosen,
            "fidelity": ld.info["fidelity"]}
    policy_file.save(out / "policies.npz", actors, combined, meta=meta)


def export(spec: RunSpec, run_dir: Path, results_root: Path, episodes: int = 100, physics_episodes: int = 20,
           verbose: bool = True) -> dict:
    """Write results/runs/NAME/{curves,pool,final}.csv, policies.npz and summary.json from a finished run; returns
    the summary. final.csv holds every policy of the run in both fidelities (physics: physics_episodes per
    experiment, the first episodes of the kinematic ones), each with its selection score and its outcomes
    episode by episode. A current summary is returned as is; a missing piece is written again from the
    checkpoint (final.csv, the expensive part, is kept when it is in the current format). An export made from
    another training of the same name (another run folder's training record) is refused, not kept or mixed."""
    out = Path(results_root) / "runs" / spec.name
    _check_same_training(out, run_dir)
    old = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else None
    if (old is not None and old.get("version") == SUMMARY_VERSION and (out / "policies.npz").exists()
            and (out / provenance.FILE).exists()):
        return old
    t0 = time.time()
    ck = checkpoints.load_checkpoint(run_dir / "checkpoint.pt")
    hist = ck["history"]
    keys = ["iteration", "env_steps", "chosen"] + [f"exp{e}_rep" for e in evaluate.EXPERIMENTS]
    keys += [k for k in hist[-1] if k.startswith("pool_")]
    csvio.write_rows(out / "curves.csv", [{k: r.get(k) for k in keys} for r in hist if "exp1_rep" in r])
    pool = _pool_metrics(spec, ck, out)
    final = csvio.read_csv(out / "final.csv") if (out / "final.csv").exists() else []
    if not final or "out1" not in final[0]:
        final = runs.evaluate_run(run_dir, episodes, "kinematic", verbose=verbose, write=False)
        chosen = next(r["policy"] for r in final if r["selected"])
        if spec.task != "point" and physics_episodes > 0:
            scores = {r["policy"]: r["selection_score"] for r in final}
            final += runs.evaluate_run(run_dir, physics_episodes, "physics", verbose=verbose, reported=chosen,
                                       selection=scores, write=False)
        csvio.write_rows(out / "final.csv", final)
        final = csvio.read_csv(out / "final.csv")
    chosen = next(r["policy"] for r in final if r["selected"] == "True" and r["fidelity"] == "kinematic")
    _write_policies(spec, run_dir, out, chosen)
    summary = {"version": SUMMARY_VERSION, "name": spec.name, "label": spec.label, "task": spec.task,
               "method": spec.method, "m": spec.m, "K": spec.K, "seed": spec.seed, "iterations": ck["iteration"],
               "train_wall_s": float(sum(r["time_s"] for r in hist)),
               "env_steps": int(sum(r["env_steps"] for r in hist)), "reported_policy": chosen, **pool,
               "eval_wall_s": old["eval_wall_s"] if old and old.get("version") == SUMMARY_VERSION
               else time.time() - t0}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    info = json.loads((run_dir / "run.json").read_text())
    (out / provenance.FILE).write_text(json.dumps(provenance.export_record(ck["meta"], info), indent=1))
    return summary


def _check_same_training(out: Path, run_dir: Path) -> None:
    """Raise ValueError where the export `out` records another training than run_dir's run.json (its commits and
    iterations): re-exporting would keep the other run's summary, or mix its final.csv with this checkpoint."""
    made = provenance.read(out)
    if made is None or not (run_dir / "run.json").exists():
        return
    this = json.loads((run_dir / "run.json").read_text()).get("code")
    if made.get("trained_at") != this:
        raise ValueError(f"{out} is the export of another training of {out.name} (trained at "
                         f"{made.get('trained_at')}), not of {run_dir} (trained at {this}): export to another "
                         f"results folder, or delete {out} to replace it")


def _exported_beyond(figure: str, seeds: int, tasks, iterations, tiny: bool, results_root: Path) -> list:
    """The figure's runs with a seed >= seeds that are exported to results_root/runs/, seed-major."""
    extra = []
    for base in specs(figure, 1, tasks, iterations, tiny):
        stem = base.name.rpartition("_s0")[0]
        for d in (results_root / "runs").glob(f"{stem}_s*"):
            seed = d.name[len(stem) + 2:].split("_")[0]
            spec = replace(base, seed=int(seed)) if seed.isdigit() else None
            # RunSpec.name decides whether the folder is this run (a tiny run's "_s3_tiny" is not a full one's)
            if spec and spec.seed >= seeds and spec.name == d.name and (d / "summary.json").exists():
                extra.append(spec)
    return sorted(extra, key=lambda s: s.seed)


def reproduce(figure: str, seeds: int = 3, tasks=None, train_runs: bool = True, runs_root="runs/full",
              results_root="results", episodes: int = 100, physics_episodes: int = 20, eval_episodes: int = 10,
              iterations: int | None = None, tiny: bool = False, first_seed: int = 0, verbose: bool = True) -> dict:
    """Train (or resume) every run of `figure` not yet exported, export each finished one, and write the
    figure's tables and PNGs from all exported runs. train_runs=False only aggregates what is already
    exported. first_seed > 0 trains only seeds first_seed .. seeds-1 (a second process on another core) but
    aggregates all of them. Exported runs of the figure at seeds >= seeds are aggregated as well (a longer
    reproduction made them), so the tables always hold every exported seed."""
    # seeds past `seeds` that a longer reproduction exported join the loop (never trained here, but re-exported
    # from a finished checkpoint like the others), so a re-aggregation with the default --seeds keeps them
    todo = specs(figure, seeds, tasks, iterations, tiny) + _exported_beyond(figure, seeds, tasks, iterations, tiny,
                                                                            Path(results_root))
    done = []
    trainable = {s.name for s in specs(figure, seeds, tasks, iterations, tiny, first_seed)}
    t0 = time.time()
    for n, spec in enumerate(todo, 1):
        exported = Path(results_root) / "runs" / spec.name / "summary.json"
        run_dir = Path(runs_root) / spec.name
        # an exported run is not trained again (see the module docstring)
        if (train_runs and spec.name in trainable and not exported.exists()
                and not train(spec, Path(runs_root), eval_episodes, verbose)):
            continue  # another process holds it
        if _finished(run_dir, spec):  # (re)export from the checkpoint
            export(spec, run_dir, Path(results_root), episodes, physics_episodes, verbose)
        elif not exported.exists():  # neither a finished checkpoint nor an export (a clean clone, an unfinished run)
            continue
        done.append((spec, json.loads(exported.read_text())))
        if verbose:
            print(f"[{figure}] {n}/{len(todo)} runs done ({(time.time() - t0) / 60:.1f} min this call)", flush=True)
    if not done:
        print(f"[{figure}] no exported runs yet")
        return {"runs": 0, "of": len(todo), "pngs": [], "summaries": []}
    tab = report.tables(figure, done, Path(results_root))
    if figure == "learning_curves":  # the fidelities' agreement on the reported policies' own test episodes
        agreement.fidelity_agreement_onpolicy(results_root, figures=(figure,))
    pngs = report.figures(figure, done, Path(results_root))
    if verbose:
        print(f"[{figure}] {len(done)}/{len(todo)} runs; wrote {Path(results_root) / figure}/ "
              f"({', '.join(p.name for p in pngs)})")
    return {"runs": len(done), "of": len(todo), **tab, "pngs": pngs, "summaries": [summ for _, summ in done]}


def queue(names: list, runs_root="runs/full", results_root="results", verbose: bool = True) -> list:
    """Train (or resume) and export a list of runs by name, one after the other. The long queues of a table run this
    from a git worktree of one pinned commit (docs/design.md, "Provenance"). Returns {name, s} per run. Refuses,
    before training anything, a name exported to results_root/runs/ already whose run folder does not exist: its
    export would be another training's."""
    specs_ = [RunSpec.parse(n) for n in names]
    taken = [s.name for s in specs_ if (Path(results_root) / "runs" / s.name / "summary.json").exists()
             and not (Path(runs_root) / s.name / "run.json").exists()]
    if taken:
        raise ValueError(f"already exported to {Path(results_root) / 'runs'} from other run folders: "
                         f"{', '.join(taken)}; give the queue another --results folder, or delete those exports")
    done = []
    for n, spec in enumerate(specs_, 1):
        t0 = time.time()
        if train(spec, Path(runs_root), verbose=verbose):
            export(spec, Path(runs_root) / spec.name, Path(results_root), verbose=verbose)
        item = {"name": spec.name}
        item["s"] = round(time.time() - t0, 1)
        done.append(item)
        print(f"[queue] {n}/{len(specs_)} {item}", flush=True)
    return done
