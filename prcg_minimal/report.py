"""The tables and figures of one `reproduce` figure, from the runs it exported to results/runs/ (reproduce.py).

Project dependencies: prcg_minimal.evaluate, .plots, .runs (the goal position of each task).

    results/FIGURE/final.csv      per task, method, fidelity and experiment: the final success rate of the
                                  reported policy, IQM over seeds with a 95% stratified-bootstrap interval
    results/FIGURE/coverage.csv   the same statistics of coverage and reach (final, and by iteration); for
                                  training_strategies also the curves' drawdown (drawdown(): Q3's stability)
    results/FIGURE/walltime.csv   mean training wall time and env steps per run
    results/FIGURE/compare.csv    the paper's claims (COMPARE) as differences a - b with 95% intervals
    results/FIGURE/*.png          learning curves, learned initial positions, coverage over iterations
markdown() and markdown_compare() render final.csv and compare.csv for the notebooks and the README.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from prcg_minimal import evaluate, plots, runs

# the paper's claims as differences (a - b), each over the experiments it names (PRCG Sec. 5.2)
COMPARE = {
    "initial_positions": [("PRCG(4,20)", "RCG", (2, 3, 5, 6)), ("PRCG(2,20)", "RCG", (2, 3, 5, 6)),
                          ("PRCG(4,20)", "RCG best-of-4", (2, 3, 5, 6))],  # the control: 4 pools without swaps
    "learning_curves": [("PRCG(4,20)", "RCG", (2, 3, 5, 6)), ("PRCG(2,20)", "RCG", (2, 3, 5, 6)),
                        ("PRCG(4,20)", "Ensemble(2)", (1, 2, 3, 4, 5, 6)),
                        ("PRCG(4,20)", "ARCG(2,10)", (1, 2, 3, 4, 5, 6)),
                        # the control: does swapping add anything to training 4 models and keeping the best?
                        ("PRCG(4,20)", "RCG best-of-4", (2, 3, 5, 6))],
    "parameter_search": [(f"PRCG(4,{K})", "RCG", (4, 5)) for K in (5, 10, 20, 50)],
    "training_strategies": [("PRCG(4,20)", "PRCG(4,20)-i", (3, 6)), ("PRCG(4,20)", "PRCG(4,20)-ci", (3, 6)),
                            ("PRCG(4,20)", "RCG(4)-ci", (3, 6))],
}

STABILITY_EXPS = (3, 6)  # Q3 names Experiments 3 and 6


def drawdown(curve) -> float:
    """Instability of a learning curve: the mean over its points of (best so far - now). 0 for a curve that never
    falls back; Q3's "less stable" as a number. curve: success rates in iteration order."""
    c = np.asarray(curve, float)
    return float(np.mean(np.maximum.accumulate(c) - c)) if len(c) else 0.0


def _run_drawdown(root: Path, spec, exps) -> float:
    """Mean drawdown of a run's reported-policy curves (curves.csv) over the experiments `exps`."""
    rows = read_csv(root / "runs" / spec.name / "curves.csv")
    return float(np.mean([drawdown([float(r[f"exp{e}_rep"]) for r in rows]) for e in exps]))


def read_csv(path: Path) -> list:
    with open(path) as f:
        return list(csv.DictReader(f))


def _ci_row(values, **key) -> dict:
    v = np.asarray(values, float)
    lo, hi = plots.stratified_bootstrap_ci(v) if len(v) > 1 else (float(v[0]), float(v[0]))
    return {**key, "seeds": len(v), "iqm": float(plots.iqm(v)), "ci_low": lo, "ci_high": hi}


def tables(figure: str, done: list, results_root: Path) -> dict:
    """Aggregate the exported runs `done` [(spec, summary)] into results/FIGURE/{final,coverage,walltime}.csv, and
    the figure's claims (COMPARE) into compare.csv: IQM difference a - b over seeds with a 95% bootstrap interval,
    over the claim's experiments together (the experiments as strata) and one by one."""
    root = Path(results_root)
    groups: dict = {}
    for spec, summ in done:
        groups.setdefault((spec.task, spec.label), []).append((spec, summ))
    final_rows, cov_rows, wall_rows, per = [], [], [], {}
    for (task, label), members in groups.items():
        for fid in ("kinematic", "physics"):
            per_seed = []
            for spec, _ in members:
                rows = [r for r in read_csv(root / "runs" / spec.name / "final.csv")
                        if r["fidelity"] == fid and r["selected"] == "True"]
                if rows:
                    per_seed.append([float(rows[0][f"exp{e}"]) for e in evaluate.EXPERIMENTS])
            if not per_seed:
                continue
            per_seed = np.array(per_seed)  # (seeds, 6)
            per[(task, label, fid)] = per_seed
            for e in evaluate.EXPERIMENTS:
                final_rows.append(_ci_row(per_seed[:, e - 1], task=task, method=label, fidelity=fid, experiment=e))
        for k in ("coverage_union", "coverage_mean_model", "reach_p90", "reach_max"):
            cov_rows.append(_ci_row([s[k] for _, s in members], task=task, method=label, metric=k))
        if figure == "training_strategies":  # Q3: the curves' stability on the claim's experiments
            cov_rows.append(_ci_row([_run_drawdown(root, sp, STABILITY_EXPS) for sp, _ in members], task=task,
                                    method=label, metric="drawdown_exps" + "".join(map(str, STABILITY_EXPS))))
        for k in ("coverage_at", "reach_p90_at"):
            for t in sorted({t for _, s in members for t in s.get(k, {})}, key=int):
                vals = [s[k][t] for _, s in members if t in s.get(k, {})]
                cov_rows.append(_ci_row(vals, task=task, method=label, metric=f"{k}_{t}"))
        wall_rows.append({"task": task, "method": label, "seeds": len(members),
                          "train_minutes_mean": float(np.mean([s["train_wall_s"] for _, s in members])) / 60,
                          "env_steps_mean": float(np.mean([s["env_steps"] for _, s in members]))})
    cmp_rows = []
    for a, b, exps in COMPARE.get(figure, []):
        for (task, label, fid), xa in per.items():
            xb = per.get((task, b, fid))
            if label != a or xb is None:
                continue
            cols = [e - 1 for e in exps]
            for name, ca in [("success, exps " + ",".join(map(str, exps)), cols)] + [
                    (f"success, exp {e + 1}", [e]) for e in cols]:
                d, lo, hi = plots.diff_ci(xa[:, ca], xb[:, ca])
                cmp_rows.append({"task": task, "a": a, "b": b, "fidelity": fid, "measure": name,
                                 "seeds_a": len(xa), "seeds_b": len(xb), "iqm_diff": d, "ci_low": lo, "ci_high": hi})
        if figure not in ("initial_positions", "training_strategies"):
            continue
        for task in dict.fromkeys(t for t, _ in groups):  # Q1: how far and how fast the good starts spread
            ga, gb = groups.get((task, a)), groups.get((task, b))
            if not ga or not gb:
                continue
            if figure == "training_strategies":  # Q3: "common pools are less stable": a - b < 0 means a is steadier
                d, lo, hi = plots.diff_ci([_run_drawdown(root, sp, STABILITY_EXPS) for sp, _ in ga],
                                          [_run_drawdown(root, sp, STABILITY_EXPS) for sp, _ in gb])
                cmp_rows.append({"task": task, "a": a, "b": b, "fidelity": "-",
                                 "measure": "curve drawdown, exps " + ",".join(map(str, STABILITY_EXPS)),
                                 "seeds_a": len(ga), "seeds_b": len(gb), "iqm_diff": d, "ci_low": lo, "ci_high": hi})
            for key, short in (("coverage_at", "coverage"), ("reach_p90_at", "reach p90")):
                for t in sorted(set.intersection(*(set(s.get(key, {})) for _, s in ga + gb)), key=int):
                    d, lo, hi = plots.diff_ci([s[key][t] for _, s in ga], [s[key][t] for _, s in gb])
                    cmp_rows.append({"task": task, "a": a, "b": b, "fidelity": "-", "measure": f"{short} @ it {t}",
                                     "seeds_a": len(ga), "seeds_b": len(gb), "iqm_diff": d, "ci_low": lo,
                                     "ci_high": hi})
    out = root / figure
    for name, rows in (("final", final_rows), ("coverage", cov_rows), ("walltime", wall_rows),
                       ("compare", cmp_rows)):
        if rows:
            evaluate.write_rows(out / f"{name}.csv", rows)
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
                rows = [read_csv(root / "runs" / s.name / "curves.csv") for s, _ in members if s.label == lab]
                T = min(len(r) for r in rows)
                its = np.array([int(r["iteration"]) for r in rows[0][:T]])
                curves[lab] = {e: (its, np.array([[float(r[f"exp{e}_rep"]) for r in rr[:T]] for rr in rows]))
                               for e in evaluate.EXPERIMENTS}
            fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
            plots.plot_experiment_curves(axes, curves)
            fig.suptitle(f"{task}: success rate of the reported policy (IQM over seeds, 95% bootstrap band; "
                         "10 test episodes per point)")
            fig.tight_layout()
            p = out / f"curves_{task}.png"
            fig.savefig(p, dpi=90), plt.close(fig), paths.append(p)
        if figure in ("rcg_bias", "initial_positions", "training_strategies"):
            shown = [(s, summ) for s, summ in members if s.seed == 0] if figure != "rcg_bias" else members[:2]
            fig, axes = plt.subplots(1, len(shown), figsize=(max(6.5, 4.2 * len(shown)), 4), squeeze=False)
            target = runs.target_position(task)
            for ax, (s, _) in zip(axes[0], shown):
                # early starts drawn last, on top: the core the curriculum grew from stays visible
                pool = sorted(read_csv(root / "runs" / s.name / "pool.csv"), key=lambda r: -int(r["found"]))
                pos = np.array([[float(r["x"]), float(r["y"])] for r in pool])
                sc = plots.plot_initial_positions(ax, pos, np.array([int(r["found"]) for r in pool]),
                                                  f"{s.label} seed {s.seed}", target=target[:2])
                ax.set_aspect("equal", adjustable="datalim")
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
            fig.suptitle(f"{task}: how far the good starts spread (IQM over seeds, 95% bootstrap band)")
            fig.tight_layout()
            p = out / f"coverage_{task}.png"
            fig.savefig(p, dpi=90), plt.close(fig), paths.append(p)
    return paths


def markdown(figure: str, results_root="results", fidelity: str = "kinematic") -> str:
    """A markdown table of results/FIGURE/final.csv: per task and method, the success rate IQM [95% CI] on each
    experiment and the number of seeds; then coverage and reach, and the mean training wall time."""
    root = Path(results_root) / figure
    if not (root / "final.csv").exists():
        return f"(no results for {figure} yet: run `python -m prcg_minimal reproduce {figure}`)"
    rows = [r for r in read_csv(root / "final.csv") if r["fidelity"] == fidelity]
    cov = {(r["task"], r["method"], r["metric"]): r for r in read_csv(root / "coverage.csv")}
    wall = {(r["task"], r["method"]): r for r in read_csv(root / "walltime.csv")}
    cell = lambda r: f"{float(r['iqm']):.2f} [{float(r['ci_low']):.2f}, {float(r['ci_high']):.2f}]"  # noqa: E731
    head = ("| task | method | seeds | " + " | ".join(f"Exp {e}" for e in evaluate.EXPERIMENTS)
            + " | coverage | reach p90 (m) | train min |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for task, method in dict.fromkeys((r["task"], r["method"]) for r in rows):
        exps = {int(r["experiment"]): r for r in rows if (r["task"], r["method"]) == (task, method)}
        c, rp = cov.get((task, method, "coverage_union")), cov.get((task, method, "reach_p90"))
        w = wall.get((task, method))
        lines.append(f"| {task} | {method} | {exps[1]['seeds']} | " + " | ".join(cell(exps[e]) for e in sorted(exps))
                     + f" | {cell(c) if c else '-'} | {cell(rp) if rp else '-'} | "
                     + (f"{float(w['train_minutes_mean']):.1f}" if w else "-") + " |")
    return "\n".join(lines)


def markdown_compare(figure: str, results_root="results", measures=None) -> str:
    """A markdown table of results/FIGURE/compare.csv: the paper's claims as IQM differences with 95% intervals.
    measures: keep only these measure names (e.g. the headline "success, exps 2,3,5,6"); None keeps all."""
    path = Path(results_root) / figure / "compare.csv"
    if not path.exists():
        return f"(no comparisons for {figure} yet)"
    lines = ["| task | a - b | fidelity | measure | IQM difference [95% CI] | seeds a / b |",
             "|---|---|---|---|---|---|"]
    for r in read_csv(path):
        if measures is not None and r["measure"] not in measures:
            continue
        lines.append(f"| {r['task']} | {r['a']} - {r['b']} | {r['fidelity']} | {r['measure']} | "
                     f"{float(r['iqm_diff']):+.2f} [{float(r['ci_low']):+.2f}, {float(r['ci_high']):+.2f}] | "
                     f"{r['seeds_a']} / {r['seeds_b']} |")
    return "\n".join(lines)
