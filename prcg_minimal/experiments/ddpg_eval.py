"""Sample efficiency of DDPG, DDPG-AI, P-DDPG-AI(4, 20) and the 4-model no-swap control (PRCG Sec. 5.2, Q4).

Project dependencies: prcg_minimal.ddpg_ai (training; sweep and load_curves here write and read its curves),
prcg_minimal.experiments.stats (iqm, bootstrap_ci, diff_ci: run-level IQM and 95% percentile bootstrap over runs),
.csvio (the CSVs it writes).

At a budget of 50k env steps per model every method ends at the task's ceiling, so final returns cannot
separate them. What differs is how soon they get there. Two numbers per run (one training seed), computed
on its deterministic eval curve (ddpg_ai.evaluate: 10 evaluation-seed episodes, z = 0, no parameter noise;
a multi-model method reports the model picked on selection seeds, never on the evaluation seeds):

    steps_to_threshold: the first eval point (env steps per model) with return >= 0.9 * max_return, looking
                        only at points <= budget; a run that never gets there scores the budget (censored,
                        so its true value is > budget and the IQM is a lower bound wherever a run is censored)
    normalized_auc:     mean over the eval points <= budget of return / max_return (1 = at the ceiling from
                        the first evaluation; it rewards getting there early *and* staying there)

    per method and task: IQM over runs of each score, 95% bootstrap over runs (stats.bootstrap_ci)
    differences:         P-DDPG-AI - DDPG-AI and P-DDPG-AI - control, each method's runs resampled on their
                         own (stats.diff_ci)

max_return: InvertedPendulum-v5 pays 1 per step for 1000 steps, so 1000. InvertedDoublePendulum-v5 pays
10 - 0.01 x^2 - (y - 2)^2 - velocity penalty per step, where y is the tip's height: at most 1.2 (two 0.6
poles upright), so at most 10 - 0.64 = 9.36 per step and 9360 over 1000 steps (our runs top out at
9359.9). Thresholds: 900 and 8424.

Env steps are counted per model (the paper's x-axis). P-DDPG-AI and the control train 4 models, so they
spend 4x as many env steps in total; the tables give that total too (m * steps per model).

    python -m prcg_minimal.experiments.ddpg_eval                 # tables from the committed curves -> results CSV
    nice -n 19 python -m prcg_minimal.experiments.ddpg_eval --run --seeds 5-9 --env InvertedPendulum-v5   # more seeds
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import json
import os
from pathlib import Path

import numpy as np

from prcg_minimal import ddpg_ai
from prcg_minimal.ddpg_ai import METHODS, NO_SWAP, DDPGConfig
from prcg_minimal.experiments import csvio
from prcg_minimal.experiments.stats import bootstrap_ci, diff_ci

ENVS = ("InvertedPendulum-v5", "InvertedDoublePendulum-v5")
MAX_RETURN = {"InvertedPendulum-v5": 1000.0, "InvertedDoublePendulum-v5": 9360.0}
THRESHOLD = 0.9  # fraction of max_return that counts as "solved"
# Budgets (env steps per model) chosen on the committed 50k curves: the smallest multiple of 10k by which
# most runs of every method reach the threshold, so that the early phase, where the methods differ,
# dominates the AUC instead of the long plateau at the ceiling.
BUDGETS = {"InvertedPendulum-v5": 20_000, "InvertedDoublePendulum-v5": 30_000}
CONTROL = "p-ddpg-ai-noswap"
SHOWN = (*METHODS, CONTROL)
N_MODELS = {"ddpg": 1, "ddpg-ai": 1, "p-ddpg-ai": 4, CONTROL: 4}
ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ("results/ddpg_ai/curves_50k.csv", "results/ddpg_ai/noswap_50k.csv")
EXTRA_GLOB = "extra_*.csv"  # more seeds, written by --run into results/ddpg_ai/


def steps_to_threshold(steps, returns, threshold: float, budget: int) -> tuple[float, bool]:
    """(first env step with return >= threshold, True), or (budget, False) if no point <= budget gets there."""
    s, r = np.asarray(steps, float), np.asarray(returns, float)
    if s.shape != r.shape or s.ndim != 1:
        raise ValueError(f"steps and returns must be equal-length 1-D; got {s.shape}, {r.shape}")
    hit = np.nonzero((r >= threshold) & (s <= budget))[0]
    return (float(s[hit[0]]), True) if len(hit) else (float(budget), False)


def normalized_auc(steps, returns, max_return: float, budget: int) -> float:
    """Mean of return / max_return over the eval points <= budget (equally spaced points: the area under
    the normalized curve divided by its length)."""
    s, r = np.asarray(steps, float), np.asarray(returns, float)
    if not max_return > 0:
        raise ValueError(f"max_return must be > 0; got {max_return}")
    keep = s <= budget
    if not keep.any():
        raise ValueError(f"budget must be >= the first eval point {s.min() if len(s) else None}; got {budget}")
    return float(np.mean(r[keep] / max_return))


def run_scores(steps, curves, env_id: str, budget: int) -> dict:
    """Per run scores of one (task, method): curves (runs, T) -> {"steps", "reached", "auc"}, each (runs,)."""
    thr = THRESHOLD * MAX_RETURN[env_id]
    hits = [steps_to_threshold(steps, c, thr, budget) for c in curves]
    return {"steps": np.array([h[0] for h in hits]), "reached": np.array([h[1] for h in hits]),
            "auc": np.array([normalized_auc(steps, c, MAX_RETURN[env_id], budget) for c in curves])}


def load_curves(results_csv: str) -> dict:
    """{(env_id, method): (env_steps (T,), eval returns (seeds, T))} from a sweep results_csv."""
    with open(results_csv) as f:
        rows = list(csv.DictReader(f))
    out = {}
    for key in sorted({(r["env_id"], r["method"]) for r in rows}):
        sel = [r for r in rows if (r["env_id"], r["method"]) == key]
        seeds = sorted({int(r["seed"]) for r in sel})
        curves = np.array([[float(r["eval_return"]) for r in sel if int(r["seed"]) == s] for s in seeds])
        out[key] = (np.array([int(r["env_steps"]) for r in sel if int(r["seed"]) == seeds[0]]), curves)
    return out


def load_all(root: Path = ROOT) -> dict:
    """{(env_id, method): (steps (T,), returns (runs, T))}: the committed seeds plus any extra_*.csv seeds,
    each run cut to its task's budget, and per task only the seeds that every method has finished (so
    all methods of a task are compared on the same seeds). A seed in two files is kept once (the first)."""
    out: dict = {}
    files = [root / f for f in COMMITTED] + sorted((root / "results" / "ddpg_ai").glob(EXTRA_GLOB))
    for f in files:
        if not f.exists():
            continue
        for key, (steps, ret) in load_curves(str(f)).items():
            keep = steps <= BUDGETS.get(key[0], int(steps[-1]))
            runs = out.setdefault(key, {"steps": steps[keep], "seeds": {}})
            if len(steps[keep]) != len(runs["steps"]) or np.any(steps[keep] != runs["steps"]):
                raise ValueError(f"{f.name}: {key} has other eval points than earlier files")
            for seed, curve in zip(_seeds(f, key), ret):
                runs["seeds"].setdefault(seed, curve[keep])
    result = {}
    for env_id in {k[0] for k in out}:
        keys = [k for k in out if k[0] == env_id]
        common = sorted(set.intersection(*(set(out[k]["seeds"]) for k in keys)))
        for k in keys:
            result[k] = (out[k]["steps"], np.array([out[k]["seeds"][s] for s in common]))
    return result


def _seeds(csv_path: Path, key) -> list[int]:
    """The seeds of `key` in load_curves' order (sorted)."""
    with open(csv_path) as f:
        return sorted({int(r["seed"]) for r in csv.DictReader(f) if (r["env_id"], r["method"]) == key})


def tables(curves: dict) -> tuple[list[dict], list[dict]]:
    """(per method rows, difference rows) at BUDGETS; intervals: 95% run-level bootstrap, seeded."""
    rows, diffs = [], []
    for env_id in ENVS:
        budget = BUDGETS[env_id]
        sc = {m: run_scores(*curves[(env_id, m)], env_id, budget) for m in SHOWN if (env_id, m) in curves}
        for m, s in sc.items():
            st, au = bootstrap_ci(s["steps"]), bootstrap_ci(s["auc"])
            tot = bootstrap_ci(s["steps"] * N_MODELS[m])
            rows.append({"env_id": env_id, "method": m, "budget": budget, "runs": len(s["auc"]),
                         "reached": int(s["reached"].sum()), "steps_iqm": st[0], "steps_lo": st[1],
                         "steps_hi": st[2], "total_steps_iqm": tot[0], "total_steps_lo": tot[1],
                         "total_steps_hi": tot[2], "auc_iqm": au[0], "auc_lo": au[1], "auc_hi": au[2],
                         "per_run_steps": " ".join(f"{v:.0f}" for v in s["steps"]),
                         "per_run_auc": " ".join(f"{v:.3f}" for v in s["auc"])})
        for a, b in [("p-ddpg-ai", "ddpg-ai"), ("p-ddpg-ai", CONTROL), ("ddpg-ai", "ddpg")]:
            if a in sc and b in sc:
                d_st, d_au = diff_ci(sc[a]["steps"], sc[b]["steps"]), diff_ci(sc[a]["auc"], sc[b]["auc"])
                diffs.append({"env_id": env_id, "diff": f"{a} - {b}", "budget": budget,
                              "steps_diff": d_st[0], "steps_lo": d_st[1], "steps_hi": d_st[2],
                              "auc_diff": d_au[0], "auc_lo": d_au[1], "auc_hi": d_au[2]})
    return rows, diffs


def format_tables(rows: list[dict], diffs: list[dict]) -> str:
    """The two tables as aligned text."""
    out = [f"{'task':26s} {'method':17s} {'budget':>6s} {'reached':>7s}  {'steps to 90% /model, IQM [95% CI]':>34s}"
           f"  {'total env steps, IQM':>20s}  {'normalized AUC, IQM [95% CI]':>28s}"]
    for r in rows:
        out.append(f"{r['env_id']:26s} {r['method']:17s} {r['budget']:6d} {r['reached']:3d}/{r['runs']:<3d}"
                   f"  {r['steps_iqm']:10.0f} [{r['steps_lo']:7.0f}, {r['steps_hi']:7.0f}]       "
                   f"  {r['total_steps_iqm']:20.0f}  {r['auc_iqm']:14.3f} [{r['auc_lo']:.3f}, {r['auc_hi']:.3f}]")
    out.append("")
    out.append(f"{'task':26s} {'difference':28s} {'steps to 90%, IQM diff [95% CI]':>34s}"
               f"  {'AUC, IQM diff [95% CI]':>26s}")
    for d in diffs:
        out.append(f"{d['env_id']:26s} {d['diff']:28s} {d['steps_diff']:+10.0f} [{d['steps_lo']:+7.0f}, "
                   f"{d['steps_hi']:+7.0f}]         {d['auc_diff']:+8.3f} [{d['auc_lo']:+.3f}, {d['auc_hi']:+.3f}]")
    return "\n".join(out)


# ---- full-scale runs: seed-major so that whatever finishes covers every method ----
def finished(run: str, cfg: DDPGConfig) -> bool:
    """run holds a run of cfg (epochs aside) with at least cfg.epochs epochs in its progress.csv."""
    try:
        with open(os.path.join(run, "config.json")) as f:
            same = {**json.load(f), "epochs": cfg.epochs} == dataclasses.asdict(cfg)
        with open(os.path.join(run, "progress.csv")) as f:
            return same and len(list(csv.DictReader(f))) >= cfg.epochs
    except FileNotFoundError:
        return False


def sweep(out_dir: str, results_csv: str, env_ids, methods, seeds, epochs: int, make=DDPGConfig):
    """Run every run not yet finished (an unfinished one starts again: DDPG runs are minutes long); after each,
    rewrite results_csv with the curves of the finished runs: one row per (env_id, method, seed, epoch), read
    by load_curves. make: DDPGConfig or DDPGConfig.tiny."""
    for seed in seeds:
        for env_id in env_ids:
            for method in methods:
                run = os.path.join(out_dir, f"{env_id}_{method}_s{seed}")
                cfg = make(env_id=env_id, method=method, seed=seed, epochs=epochs)
                if finished(run, cfg):
                    continue
                ddpg_ai.train(cfg, run, verbose=True)
                rows = []
                for name in sorted(os.listdir(out_dir)):
                    with open(os.path.join(out_dir, name, "config.json")) as f:
                        c = json.load(f)
                    with open(os.path.join(out_dir, name, "progress.csv")) as f:
                        hist = list(csv.DictReader(f))
                    if len(hist) >= epochs:  # finished runs only, cut to the common budget
                        label = c["method"] + ("-noswap" if c["swap_every"] >= NO_SWAP else "")
                        rows += [{"env_id": c["env_id"], "method": label, "seed": c["seed"], **h}
                                 for h in hist[:epochs]]
                os.makedirs(os.path.dirname(results_csv) or ".", exist_ok=True)
                csvio.write_rows(results_csv, rows)


def run_extra(env_id: str, seeds, out_dir: str = "runs/ddpg_se", root: Path = ROOT):
    """More seeds of all four methods on one task, at the Baselines defaults, up to the task's budget.
    Seed-major, so whatever finishes covers every method; finished runs are kept (sweep)."""
    epochs = BUDGETS[env_id] // (DDPGConfig().cycles * DDPGConfig().rollout_steps)  # 2000 steps per epoch
    short = env_id.split("-")[0]
    res = root / "results" / "ddpg_ai"
    for seed in seeds:
        sweep(os.path.join(out_dir, short), str(res / f"extra_{short}.csv"), [env_id], METHODS, [seed], epochs)
        sweep(os.path.join(out_dir, short + "_noswap"), str(res / f"extra_{short}_noswap.csv"), [env_id],
              ["p-ddpg-ai"], [seed], epochs, functools.partial(DDPGConfig, swap_every=NO_SWAP))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", action="store_true", help="train more seeds (--env, --seeds) before the tables")
    ap.add_argument("--sweep", action="store_true",
                    help="the full-scale curves instead: every method on both tasks, --epochs, seeds --seeds")
    ap.add_argument("--no-swap", action="store_true", help="with --sweep: p-ddpg-ai's m models, best-of-m, no swap")
    ap.add_argument("--epochs", type=int, default=15, help="with --sweep: epochs per run (2000 steps each)")
    ap.add_argument("--runs", default="runs/ddpg_ai", help="with --sweep: where the run folders go")
    ap.add_argument("--results", default="results/ddpg_ai/curves.csv", help="with --sweep: the curves CSV")
    ap.add_argument("--env", choices=ENVS, default=ENVS[0])
    ap.add_argument("--seeds", default="5-9", help="first-last, inclusive")
    ap.add_argument("--out", default=str(ROOT / "results" / "ddpg_ai" / "sample_efficiency.csv"))
    a = ap.parse_args()
    lo, hi = (int(v) for v in a.seeds.split("-"))
    if a.sweep:
        sweep(a.runs, a.results, ENVS, ["p-ddpg-ai"] if a.no_swap else METHODS, range(lo, hi + 1), a.epochs,
              functools.partial(DDPGConfig, swap_every=NO_SWAP) if a.no_swap else DDPGConfig)
        return
    if a.run:
        run_extra(a.env, range(lo, hi + 1))
    curves = load_all(ROOT)
    if not curves:
        ap.exit(2, f"ddpg_eval: no curves found: {', '.join(COMMITTED)} under {ROOT}\n")
    rows, diffs = tables(curves)
    print(format_tables(rows, diffs))
    csvio.write_rows(a.out, rows)
    csvio.write_rows(Path(a.out).with_name(Path(a.out).stem + "_diffs.csv"), diffs)


if __name__ == "__main__":
    main()
