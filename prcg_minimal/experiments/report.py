"""The tables and figures of one `reproduce` figure, from the runs it exported to results/runs/ (reproduce.py).

Project dependencies: prcg_minimal.evaluate; prcg_minimal.experiments.registry (figures, COMPARE), .stats,
.plots, .runs (the goal position of each task), .provenance (which runs may be pooled), .csvio.

The run (one seed) is the unit of every interval (stats.py says why):
    per experiment   each run's reported policy (selected == "True") gives one success rate per fidelity;
                     IQM over runs, 95% bootstrap interval over runs
    per claim        a - b over experiments E: each run's score is its mean over E, then stats.diff_ci over
                     the runs of a and the runs of b
    one trial        where an experiment is one deterministic trial per seed (n{e} == 1 in every run of the
                     group: door and key Experiments 1-3), also "k/S": seeds solved out of S
    per run already  coverage, reach, drawdown: one number per run, bootstrap_ci / diff_ci on them

    results/FIGURE/final.csv      per task, method, fidelity and experiment: IQM [CI] over runs, episodes per
                                  run, solved ("k/S" for a one-trial experiment, else empty)
    results/FIGURE/coverage.csv   the same statistics of coverage and reach (final, and by iteration); for
                                  training_strategies also the curves' drawdown (drawdown(): Q3's stability)
    results/FIGURE/walltime.csv   training wall time per run (mean, median) and in all, env steps per run
    results/FIGURE/compare.csv    the paper's claims (registry.COMPARE) as differences a - b with 95% intervals
    results/FIGURE/*.png          learning curves, learned initial positions, coverage over iterations
report_md.py renders them as markdown (agreement.py: the fidelities).

A run's final.csv (one row per policy and fidelity): task, method, seed, iteration, fidelity, policy, selected,
selection_score, episodes, exp1..exp6 (success rates), n1..n6 (episodes per experiment), out1..out6 (outcomes
'0'/'1' in test order; physics char i is the same episode as kinematic char i).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from prcg_minimal import evaluate
from prcg_minimal.experiments import csvio, plots, provenance, registry, runs, stats

STABILITY_EXPS = (3, 6)  # Q3 names Experiments 3 and 6
MIN_RUNS = 2  # a difference needs this many runs on each side: over one run a bootstrap resamples nothing
ONE_EXPERIMENT = "success, exp "  # compare.csv's measure for one rated experiment of a claim ("success, exp 5")


def trial_experiments(exps, *episodes) -> list:
    """The experiments of `exps` that are one trial in every run of every group (episodes: (runs, 6) episodes per
    experiment, one array a group): door and key 1-3. A claim's score averages the others; a trial is seeds solved."""
    return [e for e in exps if all((np.asarray(n)[:, e - 1] == 1).all() for n in episodes)]


def drawdown(curve) -> float:
    """Instability of a learning curve: the mean over its points of (best so far - now). 0 for a curve that never
    falls back; Q3's "less stable" as a number. curve: success rates in iteration order."""
    c = np.asarray(curve, float)
    return float(np.mean(np.maximum.accumulate(c) - c)) if len(c) else 0.0


def _run_drawdown(root: Path, spec, exps) -> float:
    """Mean drawdown of a run's reported-policy curves (curves.csv) over the experiments `exps`."""
    rows = csvio.read_csv(root / "runs" / spec.name / "curves.csv")
    return float(np.mean([drawdown([float(r[f"exp{e}_rep"]) for r in rows]) for e in exps]))


def _run_lost(root: Path, spec, e: int) -> bool:
    """Whether a one-trial experiment's curve was solved at some evaluation and is not at the end: Q3 in seeds."""
    c = [float(r[f"exp{e}_rep"]) for r in csvio.read_csv(root / "runs" / spec.name / "curves.csv")]
    return max(c) >= 0.5 > c[-1]


def stability(*episodes) -> tuple[list, list]:
    """Q3's experiments split by the rule: (rated ones, whose curves' drawdown is averaged; one-trial ones, whose 0/1
    curves count as seeds that lost a solve). episodes: as for trial_experiments."""
    trials = trial_experiments(STABILITY_EXPS, *episodes)
    return [e for e in STABILITY_EXPS if e not in trials], trials


def _ci_row(values, **key) -> dict:
    """One table row: the IQM over runs of one number per run, its 95% bootstrap interval over runs (none under
    stats.MIN_INTERVAL_RUNS runs, where its coverage falls well short, nor where every resample is equal), the range."""
    v = np.asarray(values, float)
    mid, lo, hi = stats.bootstrap_ci(v)
    if stats.shown_verdict(lo, hi, len(v)):
        lo = hi = None
    return {**key, "seeds": len(v), "iqm": mid, "ci_low": lo, "ci_high": hi, "run_min": float(v.min()),
            "run_max": float(v.max())}


def episodes_of(row: dict, e: int) -> int:
    """Episodes behind a final.csv row's exp{e}."""
    return int(float(row[f"n{e}"]))


def reported_row(path: Path, fid: str) -> dict | None:
    """The reported policy's row of one fidelity in a run's final.csv (None where that fidelity was not run)."""
    rows = [r for r in csvio.read_csv(path) if r["fidelity"] == fid and r["selected"] == "True"]
    if len(rows) > 1:
        raise ValueError(f"{path}: {len(rows)} reported policies in {fid} fidelity; expected one")
    return rows[0] if rows else None


def _solved(rates: np.ndarray, n: np.ndarray) -> str:
    """'k/S' where every run's experiment is one trial (n == 1): k of S seeds solved it; else ''."""
    return f"{int((rates >= 0.5).sum())}/{len(rates)}" if (n == 1).all() else ""


def _span(n: np.ndarray) -> str:
    """Episodes per run: '100', or '20-100' where the runs differ."""
    return str(int(n.min())) if n.min() == n.max() else f"{int(n.min())}-{int(n.max())}"


def _provenance(recorded: dict, task: str, a: str, b: str) -> str:
    """'recorded' where both arms' runs recorded their training commit (check_poolable keeps a group one kind), else
    which arm did not: such a row's verdict is read, but not stated in bold."""
    missing = [m for m in (a, b) if not recorded[(task, m)]]
    return "recorded" if not missing else "unrecorded: " + ", ".join(missing)


def compare_row(key: dict, measure: str, a, b, seeds_a, seeds_b) -> dict:
    """One compare.csv row of a difference a - b (one score per run): the unpaired IQM difference with its 95%
    bootstrap interval, the paired one over the seeds both methods ran (from stats.MIN_PAIRED_RUNS of them), the
    verdict word (stats.verdict) and every run's score. No interval is written where the method cannot give one:
    fewer than stats.MIN_INTERVAL_RUNS runs on a side (exploratory: the runs are shown instead) or a bootstrap of
    zero width (every resample equal)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d, lo, hi = stats.diff_ci(a, b)
    word, lo, hi = stats.worded(lo, hi, len(a), len(b))
    row = {**key, "measure": measure, "seeds_a": len(a), "seeds_b": len(b), "iqm_diff": d, "ci_low": lo,
           "ci_high": hi, "verdict": word, "p_boot": stats.diff_p(a, b), "scores_a": " ".join(f"{v:.3f}" for v in a),
           "scores_b": " ".join(f"{v:.3f}" for v in b)}
    common = sorted(set(seeds_a) & set(seeds_b))
    if len(common) >= stats.MIN_PAIRED_RUNS:
        ia, ib = ({s: i for i, s in enumerate(seeds)} for seeds in (seeds_a, seeds_b))
        pd, plo, phi = stats.paired_diff_ci(a[[ia[s] for s in common]], b[[ib[s] for s in common]])
        row.update({"paired_seeds": len(common), "paired_diff": pd, "paired_low": plo, "paired_high": phi})
    return row


def tables(figure: str, done: list, results_root: Path) -> dict:
    """Aggregate the exported runs `done` [(spec, summary)] into results/FIGURE/{final,coverage,walltime}.csv, and
    the figure's claims (COMPARE) into compare.csv: IQM difference a - b over runs with a 95% bootstrap interval
    over runs, where a run's score is its mean over the claim's experiments (together, and one by one)."""
    root = Path(results_root)
    groups: dict = {}
    for spec, summ in done:
        groups.setdefault((spec.task, spec.label), []).append((spec, summ))
    final_rows, cov_rows, wall_rows, per, recorded = [], [], [], {}, {}
    for (task, label), members in groups.items():
        provenance.check_poolable(f"{task} {label}", [root / "runs" / sp.name for sp, _ in members])
        recorded[(task, label)] = provenance.read(root / "runs" / members[0][0].name).get("source") == "recorded"
        for fid in ("kinematic", "physics"):
            rows = [r for r in (reported_row(root / "runs" / sp.name / "final.csv", fid) for sp, _ in members) if r]
            if not rows:
                continue
            exps = list(evaluate.EXPERIMENTS)
            rates = np.array([[float(r[f"exp{e}"]) for e in exps] for r in rows])  # (runs, 6)
            n = np.array([[episodes_of(r, e) for e in exps] for r in rows])            # (runs, 6) episodes each
            seeds = np.array([int(r["seed"]) for r in rows])
            per[(task, label, fid)] = (rates, n, seeds)
            for e in exps:
                final_rows.append({**_ci_row(rates[:, e - 1], task=task, method=label, fidelity=fid, experiment=e),
                                   "episodes": _span(n[:, e - 1]), "solved": _solved(rates[:, e - 1], n[:, e - 1])})
        for k in ("coverage_union", "coverage_mean_model", "reach_p90", "reach_max"):
            cov_rows.append(_ci_row([s[k] for _, s in members], task=task, method=label, metric=k))
        if figure == "training_strategies":  # Q3: the curves' stability on the claim's experiments
            rated, trials = stability(per[(task, label, "kinematic")][1])
            cov_rows.append(_ci_row([_run_drawdown(root, sp, rated) for sp, _ in members], task=task,
                                    method=label, metric="drawdown_exps" + "".join(map(str, rated))))
            for e in trials:
                lost = [_run_lost(root, sp, e) for sp, _ in members]
                cov_rows.append({"task": task, "method": label, "metric": f"solve_lost_exp{e}",
                                 "seeds": len(lost), "solved": f"{sum(lost)}/{len(lost)}"})
        for k in ("coverage_at", "reach_p90_at"):
            for t in sorted({t for _, s in members for t in s.get(k, {})}, key=int):
                vals = [s[k][t] for _, s in members if t in s.get(k, {})]
                cov_rows.append(_ci_row(vals, task=task, method=label, metric=f"{k}_{t}"))
        minutes = np.array([s["train_wall_s"] for _, s in members]) / 60
        # the median too: a run that waited (a paused queue, a busy host) inflates the mean, not the median
        wall_rows.append({"task": task, "method": label, "seeds": len(members),
                          "train_minutes_mean": float(minutes.mean()),
                          "train_minutes_median": float(np.median(minutes)),
                          "train_hours_total": float(minutes.sum()) / 60,
                          "env_steps_mean": float(np.mean([s["env_steps"] for _, s in members]))})
    cmp_rows = []
    for a, b, exps in registry.COMPARE.get(figure, []):
        for (task, label, fid), (ra, na, sa) in per.items():
            if label != a or (task, b, fid) not in per:
                continue
            rb, nb, sb = per[(task, b, fid)]
            if min(len(ra), len(rb)) < MIN_RUNS:
                continue
            key = {"task": task, "a": a, "b": b, "fidelity": fid, "provenance": _provenance(recorded, task, a, b)}
            # door and key Experiments 1-3 are one deterministic trial per seed: they are counted as seeds solved
            # (solved_diff_ci), never averaged with the 100-episode rates of the others (docs/design.md)
            trials = trial_experiments(exps, na, nb)
            rated = [e for e in exps if e not in trials]
            # the claim's score, then each of its experiments alone (where it has more than one: else the same row)
            for name, cols in ([("success, exps " + ",".join(map(str, rated)), [e - 1 for e in rated])] if rated
                               else []) + [(f"{ONE_EXPERIMENT}{e}", [e - 1]) for e in rated if len(rated) > 1]:
                # the run is the unit: its mean over the measure's experiments is its one score
                cmp_rows.append(compare_row(key, name, ra[:, cols].mean(1), rb[:, cols].mean(1), sa, sb))
            for e in trials:
                ka, kb = int((ra[:, e - 1] >= 0.5).sum()), int((rb[:, e - 1] >= 0.5).sum())
                d, lo, hi = stats.solved_diff_ci(ka, len(ra), kb, len(rb))
                word, lo, hi = stats.worded(lo, hi, len(ra), len(rb))  # under 5 seeds a side: the counts only
                cmp_rows.append({**key, "measure": f"seeds solved, exp {e}", "seeds_a": len(ra), "seeds_b": len(rb),
                                 "iqm_diff": d, "ci_low": lo, "ci_high": hi, "verdict": word,
                                 "solved_a": f"{ka}/{len(ra)}", "solved_b": f"{kb}/{len(rb)}"})
        if figure not in ("initial_positions", "training_strategies"):
            continue
        for task in dict.fromkeys(t for t, _ in groups):  # Q1: how far and how fast the good starts spread
            ga, gb = groups.get((task, a)), groups.get((task, b))
            if not ga or not gb or min(len(ga), len(gb)) < MIN_RUNS:
                continue
            key = {"task": task, "a": a, "b": b, "fidelity": "-", "provenance": _provenance(recorded, task, a, b)}
            sa, sb = [sp.seed for sp, _ in ga], [sp.seed for sp, _ in gb]
            if figure == "training_strategies":  # Q3: "common pools are less stable": a - b < 0 means a is steadier
                rated, trials = stability(per[(task, a, "kinematic")][1], per[(task, b, "kinematic")][1])
                cmp_rows.append(compare_row(key, "curve drawdown, exps " + ",".join(map(str, rated)),
                                            [_run_drawdown(root, sp, rated) for sp, _ in ga],
                                            [_run_drawdown(root, sp, rated) for sp, _ in gb], sa, sb))
                for e in trials:  # seeds that lost a solve of a one-trial experiment, counted like seeds solved
                    ka, kb = (sum(_run_lost(root, sp, e) for sp, _ in g) for g in (ga, gb))
                    d, lo, hi = stats.solved_diff_ci(ka, len(ga), kb, len(gb))
                    word, lo, hi = stats.worded(lo, hi, len(ga), len(gb))
                    cmp_rows.append({**key, "measure": f"seeds that lost a solve, exp {e}", "seeds_a": len(ga),
                                     "seeds_b": len(gb), "iqm_diff": d, "ci_low": lo, "ci_high": hi,
                                     "verdict": word, "solved_a": f"{ka}/{len(ga)}", "solved_b": f"{kb}/{len(gb)}"})
            for k, short in (("coverage_at", "coverage"), ("reach_p90_at", "reach p90")):
                for t in sorted(set.intersection(*(set(s.get(k, {})) for _, s in ga + gb)), key=int):
                    cmp_rows.append(compare_row(key, f"{short} @ it {t}", [s[k][t] for _, s in ga],
                                                [s[k][t] for _, s in gb], sa, sb))
    out = root / figure
    for name, rows in (("final", final_rows), ("coverage", cov_rows), ("walltime", wall_rows),
                       ("compare", cmp_rows)):
        if rows:
            csvio.write_rows(out / f"{name}.csv", rows)
        else:  # nothing to say (e.g. every difference under MIN_RUNS): a table of other runs must not stay
            (out / f"{name}.csv").unlink(missing_ok=True)
    return {"final": final_rows, "coverage": cov_rows, "walltime": wall_rows, "compare": cmp_rows}


def figures(figure: str, done: list, results_root: Path) -> list:
    """PNGs: learning curves (IQM band over seeds of the reported policy) per task, and the learned initial
    positions of seed 0 per task and method (x-y view). Returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root, out, paths = Path(results_root), Path(results_root) / figure, []
    out.mkdir(parents=True, exist_ok=True)
    for task in dict.fromkeys(s.task for s, _ in done):
        members = [(s, summ) for s, summ in done if s.task == task]
        labels = list(dict.fromkeys(s.label for s, _ in members))
        if figure in ("learning_curves", "parameter_search", "training_strategies"):
            curves = {}
            for lab in labels:
                rows = [csvio.read_csv(root / "runs" / s.name / "curves.csv") for s, _ in members if s.label == lab]
                T = min(len(r) for r in rows)
                its = np.array([int(r["iteration"]) for r in rows[0][:T]])
                curves[lab] = {e: (its, np.array([[float(r[f"exp{e}_rep"]) for r in rr[:T]] for rr in rows]))
                               for e in evaluate.EXPERIMENTS}
            fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
            plots.plot_experiment_curves(axes, curves)
            fig.suptitle(f"{task}: success rate of the reported policy (IQM over seeds, 95% bootstrap band or, under "
                         f"{stats.MIN_INTERVAL_RUNS} seeds, the runs; 10 test episodes per point)")
            fig.tight_layout()
            p = out / f"curves_{task}.png"
            fig.savefig(p, dpi=90), plt.close(fig), paths.append(p)
        if figure in ("rcg_bias", "initial_positions", "training_strategies"):
            shown = [(s, summ) for s, summ in members if s.seed == 0] if figure != "rcg_bias" else members[:2]
            # one x and y range for every panel, so that "spreads further" can be judged by eye
            fig, axes = plt.subplots(1, len(shown), figsize=(max(6.5, 4.2 * len(shown)), 4), squeeze=False,
                                     sharex=True, sharey=True)
            target = runs.target_position(task)
            # early starts drawn last, on top: the core the curriculum grew from stays visible
            pools = [sorted(csvio.read_csv(root / "runs" / s.name / "pool.csv"), key=lambda r: -int(r["found"]))
                     for s, _ in shown]
            xy = np.array([[float(r["x"]), float(r["y"])] for pool in pools for r in pool] + [list(target[:2])])
            pad = 0.05 * max(np.ptp(xy, axis=0).max(), 1e-3)
            for k, (ax, (s, _), pool) in enumerate(zip(axes[0], shown, pools)):
                pos = np.array([[float(r["x"]), float(r["y"])] for r in pool])
                sc = plots.plot_initial_positions(ax, pos, np.array([int(r["found"]) for r in pool]),
                                                  f"{s.label} seed {s.seed}", target=target[:2])
                ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
                ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
                ax.set_aspect("equal", adjustable="box")
                if k:
                    ax.set_ylabel("")  # shared y: one label, on the first panel
                ax.title.set_fontsize(10 if len(shown) <= 3 else 8.5)  # four long titles side by side overlap
            fig.colorbar(sc, ax=axes[0].tolist(), label="iteration found", shrink=0.8)
            fig.suptitle(f"{task}: learned initial positions (gripper x-y, all models' good starts)")
            p = out / f"positions_{task}.png"
            fig.savefig(p, dpi=90), plt.close(fig), paths.append(p)
            fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
            for k, (ax, key) in enumerate(zip(axes, ("coverage_at", "reach_p90_at"))):
                for c, lab in enumerate(labels):
                    rows = [summ[key] for s, summ in members if s.label == lab and key in summ]
                    if not rows:
                        continue
                    ts = sorted(set.intersection(*(set(r) for r in rows)), key=int)
                    plots.plot_band(ax, [int(t) for t in ts], [[r[t] for t in ts] for r in rows], lab, color=f"C{c}")
                ax.set_xlabel("iteration"), ax.grid(alpha=0.3)
                ax.set_ylabel(["coverage of the test-start region", "reach: 90th pct distance from goal"][k])
            axes[0].legend(fontsize=7)
            fig.suptitle(f"{task}: how far the good starts spread (IQM over seeds, 95% bootstrap band or, under "
                         f"{stats.MIN_INTERVAL_RUNS} seeds, the runs)")
            fig.tight_layout()
            p = out / f"coverage_{task}.png"
            fig.savefig(p, dpi=90), plt.close(fig), paths.append(p)
    return paths


def figure_runs(results_root, figures=("learning_curves",)) -> list:
    """[(method order, summary.json path, summary)] of the exported runs of the figures' methods at the figures'
    iterations, tiny runs left out. A run's label does not name its iterations (a 100-iteration K-search run and a
    500-iteration main-comparison run are both "PRCG(4,20)"): group runs through this, not by label alone."""
    wanted: dict = {}
    for fig in figures:
        if fig not in registry.FIGURES:
            raise ValueError(f"figures must be among {sorted(registry.FIGURES)}; got {fig!r}")
        for meth, m, K in registry.FIGURES[fig]["methods"]:
            wanted.setdefault((meth, m, K), []).append(registry.FIGURES[fig].get("iterations"))
    out = []
    for sp in sorted((Path(results_root) / "runs").glob("*/summary.json")):
        s = json.loads(sp.read_text())
        key = (s["method"], s["m"], s.get("K"))
        its = [it or registry.PAPER_ITERATIONS.get(s["task"]) for it in wanted.get(key, [])]
        if s["iterations"] in its and not s.get("name", sp.parent.name).endswith("_tiny"):
            out.append((list(wanted).index(key), sp, s))
    return out
