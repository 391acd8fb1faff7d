"""Cross-check of the run-level statistics (prcg_minimal.experiments.stats) against rliable (Agarwal et al. 2021).

Dependencies: prcg_minimal.experiments.stats, .registry (COMPARE), .report (figure_runs), .csvio; rliable
(requirements-bench.txt).

    scores      per run: the reported policy's mean kinematic success over a claim's rated experiments (as
                report.tables scores it: an experiment that is one trial in every run, door and key 1-3, is
                left out, so door and key score Experiments 5 and 6 of the claim over 2, 3, 5, 6), from
                results/runs/*/final.csv where those are in the current export format (n1..n6 columns) of the main
                comparison (report.figure_runs; the K search's 100-iteration runs carry the same labels), else
                synthetic: per run a latent skill u ~ N(mu, 0.1^2), six columns clip(u + N(0, 0.02^2), 0, 1)
    ours        stats.bootstrap_ci(scores) per method, a percentile interval widened by sqrt(n / (n - 1)) about
                the IQM (n runs), so its width over rliable's plain one is that factor up to Monte-Carlo noise;
                stats.diff_ci(a, b) per claim, not widened (a width ratio of 1)
    rliable     metrics.aggregate_iqm and library.get_interval_estimates on a (runs, 1) matrix (one task column:
                the run is the unit), percentile bootstrap; the claims with StratifiedIndependentBootstrap
                (each method's runs resampled on their own), percentile
    per-column  rliable on the (runs, 4) matrix of the claim's experiment columns: the stratified scheme, which
                treats the columns as independent runs; its width over the run-level width shows how much too
                narrow that is when the columns come from the same policies

    python benchmarks/stats_crosscheck.py [--synthetic] [--reps 20000]
rliable draws its resamples from numpy's global generator (its update_indices calls np.random.choice); this
script leaves that generator unseeded, so rliable's bounds move by Monte-Carlo noise between calls.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from rliable import library, metrics

from prcg_minimal.experiments import csvio, registry, report, stats

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = (2, 3, 5, 6)  # the experiments of the paper's main claim (registry.COMPARE)


def committed_groups(results_root: Path) -> dict:
    """{(task, label): ((runs, 6) kinematic rates of the reported policy, (runs, 6) episodes per experiment)} from the
    main comparison's exports in the current format (report.figure_runs: a K-search run of 100 iterations has the
    same label)."""
    groups: dict = {}
    for _, sp, s in report.figure_runs(results_root, ("learning_curves",)):
        rows = [r for r in csvio.read_csv(sp.parent / "final.csv")
                if r["fidelity"] == "kinematic" and r["selected"] == "True"]
        if len(rows) != 1 or "n1" not in rows[0]:
            continue
        groups.setdefault((s["task"], s["label"]), []).append(
            [[float(rows[0][f"exp{e}"]) for e in range(1, 7)], [int(rows[0][f"n{e}"]) for e in range(1, 7)]])
    return {k: (np.array(v)[:, 0], np.array(v)[:, 1]) for k, v in groups.items()}


def rated(*episodes) -> list:
    """The columns of HEADLINE a claim's score averages over these groups' runs (report.trial_experiments leaves
    out the one-trial experiments)."""
    trials = report.trial_experiments(HEADLINE, *episodes)
    return [e - 1 for e in HEADLINE if e not in trials]


def synthetic_groups(rng: np.random.Generator, runs: int = 5) -> dict:
    """Three synthetic methods, 5 runs each, six correlated experiment columns per run."""
    out = {}
    for name, mu in (("A (mu 0.60)", 0.6), ("B (mu 0.50)", 0.5), ("C (mu 0.55)", 0.55)):
        u = rng.normal(mu, 0.1, runs)
        out[("synthetic", name)] = (np.clip(u[:, None] + rng.normal(0, 0.02, (runs, 6)), 0, 1),
                                    np.full((runs, 6), 100))
    return out


def rliable_ci(matrix: np.ndarray, reps: int) -> tuple[float, float, float]:
    """rliable's IQM of a (runs, tasks) matrix and its percentile interval (resampling runs within each column)."""
    point, interval = library.get_interval_estimates({"m": matrix}, lambda x: np.array([metrics.aggregate_iqm(x)]),
                                                     method="percentile", reps=reps)
    return float(point["m"][0]), float(interval["m"][0, 0]), float(interval["m"][1, 0])


def rliable_diff(a: np.ndarray, b: np.ndarray, reps: int) -> tuple[float, float, float]:
    """IQM(a) - IQM(b) of (runs, 1) matrices and rliable's percentile interval, each resampled on its own."""
    def f(x, y):
        return metrics.aggregate_iqm(x) - metrics.aggregate_iqm(y)
    lo, hi = library.StratifiedIndependentBootstrap(a, b).conf_int(f, reps=reps, method="percentile")[:, 0]
    return float(f(a, b)), float(lo), float(hi)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--synthetic", action="store_true", help="synthetic scores even where committed ones exist")
    ap.add_argument("--reps", type=int, default=20000, help="bootstrap resamples (both implementations)")
    args = ap.parse_args()
    groups = {} if args.synthetic else committed_groups(ROOT / "results")
    source = "committed results (results/runs/)"
    if not groups:
        groups, source = synthetic_groups(np.random.default_rng(0)), "synthetic (no exports in the current format)"
    print(f"scores: {source}; a run's score = its mean over the rated ones of Experiments "
          f"{','.join(map(str, HEADLINE))} (door, key: 5,6); {args.reps} resamples; 95% percentile intervals\n")
    print(f"{'task':10s} {'method':16s} runs  {'ours IQM [CI]':22s} {'rliable IQM [CI]':22s} "
          "width ours/rliable  per-column/run-level (rliable)")
    t0 = time.time()
    for (task, label), (x, n) in groups.items():
        cols = rated(n)
        per_run = x[:, cols].mean(1)
        m, lo, hi = stats.bootstrap_ci(per_run, n_boot=args.reps)
        rm, rlo, rhi = rliable_ci(per_run[:, None], args.reps)
        _, clo, chi = rliable_ci(x[:, cols], args.reps)
        ratio = (hi - lo) / (rhi - rlo) if rhi > rlo else float("nan")
        col = (chi - clo) / (rhi - rlo) if rhi > rlo else float("nan")
        print(f"{task:10s} {label:16s} {len(x):4d}  {m:.3f} [{lo:.3f}, {hi:.3f}]   {rm:.3f} [{rlo:.3f}, {rhi:.3f}]"
              f"   {ratio:18.3f}  {col:.3f}")
    print(f"\n{'task':10s} {'a - b':32s} {'ours diff [CI]':26s} {'rliable diff [CI]':26s} width ours/rliable")
    pairs = [(t, a, b) for t in dict.fromkeys(t for t, _ in groups) for a, b, exps in
             registry.COMPARE["learning_curves"] if exps == HEADLINE and (t, a) in groups and (t, b) in groups]
    if not pairs:  # synthetic: every pair of methods
        labs = [lab for _, lab in groups]
        pairs = [("synthetic", a, b) for i, a in enumerate(labs) for b in labs[i + 1:]]
    for task, a, b in pairs:
        (ra, na), (rb, nb) = groups[(task, a)], groups[(task, b)]
        cols = rated(na, nb)
        xa, xb = ra[:, cols].mean(1), rb[:, cols].mean(1)
        d, lo, hi = stats.diff_ci(xa, xb, n_boot=args.reps)
        rd, rlo, rhi = rliable_diff(xa[:, None], xb[:, None], args.reps)
        ratio = (hi - lo) / (rhi - rlo) if rhi > rlo else float("nan")
        print(f"{task:10s} {a + ' - ' + b:32s} {d:+.3f} [{lo:+.3f}, {hi:+.3f}]     "
              f"{rd:+.3f} [{rlo:+.3f}, {rhi:+.3f}]     {ratio:.3f}")
    print(f"\n({time.time() - t0:.1f} s)")


if __name__ == "__main__":
    main()
