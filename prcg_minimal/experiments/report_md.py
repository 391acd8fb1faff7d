"""The tables of results/FIGURE/ as markdown, for docs/results.md, docs/design.md and the notebooks (report.py
writes the CSVs).

Project dependencies: prcg_minimal.evaluate; prcg_minimal.experiments.csvio, .report (ONE_EXPERIMENT).

    markdown(FIGURE)              final.csv: per task and method, each experiment's IQM [95% CI] or seeds solved
    markdown_compare(FIGURE)      compare.csv: the claims as differences with their verdicts
    markdown_halfwidths(FIGURE)   the half-widths the comparisons of many seeds reached
    markdown_walltime(FIGURE)     walltime.csv: median minutes per run and job hours
"""
from __future__ import annotations

from pathlib import Path

from prcg_minimal import evaluate
from prcg_minimal.experiments import csvio
from prcg_minimal.experiments.report import ONE_EXPERIMENT


def bounds(lo: float, hi: float, sign: str = "") -> str:
    """'[0.66, 0.80]' with two decimals, or four where two would print unequal bounds as equal ([0.9975, 1.0000])."""
    digits = 4 if round(lo, 2) == round(hi, 2) and lo != hi else 2
    return f"[{lo:{sign}.{digits}f}, {hi:{sign}.{digits}f}]"


def _rate_cell(r: dict) -> str:
    """'0.77 [0.66, 0.80]': IQM [95% CI] over runs; below stats.MIN_INTERVAL_RUNS runs '0.26 (runs 0.14-0.36)',
    the IQM and the range of the runs, since no interval is claimed there."""
    if r.get("ci_low") in (None, ""):
        return f"{float(r['iqm']):.2f} (runs {float(r['run_min']):.2f}-{float(r['run_max']):.2f})"
    return f"{float(r['iqm']):.2f} {bounds(float(r['ci_low']), float(r['ci_high']))}"


def markdown(figure: str, results_root="results", fidelity: str = "kinematic") -> str:
    """A markdown table of results/FIGURE/final.csv: per task and method, the success rate IQM [95% CI] over seeds
    (under 5 seeds the runs' range instead) on each experiment ("k/S" seeds solved where the experiment is one
    deterministic trial per seed) and the number of seeds; then coverage and reach, and the mean training wall
    time."""
    root = Path(results_root) / figure
    if not (root / "final.csv").exists():
        return f"(no results for {figure} yet: run `python -m prcg_minimal reproduce {figure}`)"
    rows = [r for r in csvio.read_csv(root / "final.csv") if r["fidelity"] == fidelity]
    cov = {(r["task"], r["method"], r["metric"]): r for r in csvio.read_csv(root / "coverage.csv")}
    wall = {(r["task"], r["method"]): r for r in csvio.read_csv(root / "walltime.csv")}
    cell = _rate_cell
    exp_cell = lambda r: r.get("solved") or cell(r)  # noqa: E731
    head = ("| task | method | seeds | " + " | ".join(f"Exp {e}" for e in evaluate.EXPERIMENTS)
            + " | coverage | reach p90 (m) | train min |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for task, method in dict.fromkeys((r["task"], r["method"]) for r in rows):
        exps = {int(r["experiment"]): r for r in rows if (r["task"], r["method"]) == (task, method)}
        c, rp = cov.get((task, method, "coverage_union")), cov.get((task, method, "reach_p90"))
        w = wall.get((task, method))
        lines.append(f"| {task} | {method} | {exps[1]['seeds']} | "
                     + " | ".join(exp_cell(exps[e]) for e in sorted(exps))
                     + f" | {cell(c) if c else '-'} | {cell(rp) if rp else '-'} | "
                     + (f"{float(w['train_minutes_mean']):.1f}" if w else "-") + " |")
    return "\n".join(lines)


def _interval(r: dict, key: str = "iqm_diff", lo: str = "ci_low", hi: str = "ci_high") -> str:
    """'+0.12 [+0.03, +0.20]'; where no interval was written, the runs themselves or 'every resample equal'."""
    d = f"{float(r[key]):+.2f}"
    if r.get(lo) not in (None, ""):
        return f"{d} {bounds(float(r[lo]), float(r[hi]), '+')}"
    if r.get("verdict") == "no spread":
        return f"{d} (every resample equal: no interval)"
    if r.get("solved_a"):  # seeds solved: the measure's "(k/S vs k/S)" are the runs
        return f"{d} (exploratory)"
    return f"{d} (exploratory; runs a: {r.get('scores_a', '')}; b: {r.get('scores_b', '')})"


def markdown_compare(figure: str, results_root="results", measures=None, claims_only: bool = False) -> str:
    """A markdown table of results/FIGURE/compare.csv: the paper's claims as IQM differences with 95% intervals over
    runs (a run's score: its mean over the measure's experiments), the verdict word (stats.verdict), the paired
    per-seed difference beside it, and for one-trial experiments the seeds solved with Newcombe's interval.
    measures: keep only these measure names (e.g. the headline "success, exps 5,6"); None keeps all.
    claims_only: drop the rows of one rated experiment ("success, exp 5"), keeping each claim's own score, its
    seeds solved and the per-run measures (coverage, drawdown): the rows a verdict is read from."""
    path = Path(results_root) / figure / "compare.csv"
    if not path.exists():
        return f"(no comparisons for {figure} yet)"
    lines = ["| task | a - b | fidelity | measure | IQM difference [95% CI] | verdict | paired mean [95% CI] | "
             "seeds a / b |", "|---|---|---|---|---|---|---|---|"]
    for r in csvio.read_csv(path):
        if measures is not None and r["measure"] not in measures:
            continue
        if claims_only and r["measure"].startswith(ONE_EXPERIMENT):
            continue
        solved = f" ({r['solved_a']} vs {r['solved_b']})" if r.get("solved_a") else ""
        paired = (_interval(r, "paired_diff", "paired_low", "paired_high") + f" ({r['paired_seeds']} seeds)"
                  if r.get("paired_diff") not in (None, "") else "-")
        prov = "" if r.get("provenance", "recorded") == "recorded" else f" ({r['provenance']})"
        lines.append(f"| {r['task']} | {r['a']} - {r['b']} | {r['fidelity']} | {r['measure']}{solved} | "
                     f"{_interval(r)} | {r.get('verdict', '')}{prov} | {paired} | {r['seeds_a']} / {r['seeds_b']} |")
    return "\n".join(lines)


def markdown_halfwidths(figure: str, results_root="results", min_seeds: int = 10) -> str:
    """The 95% half-widths reached by the comparisons of results/FIGURE/compare.csv with at least `min_seeds` runs a
    side (the ones that were given more seeds), unpaired and paired, one row per claim score and fidelity: the
    numbers to set beside the half-widths planned before training (docs/design.md, section 5a)."""
    path = Path(results_root) / figure / "compare.csv"
    rows = [r for r in (csvio.read_csv(path) if path.exists() else [])
            if r.get("ci_low") not in (None, "") and not r.get("solved_a")
            and not r["measure"].startswith(ONE_EXPERIMENT)  # a claim's score, not one experiment of it
            and min(int(r["seeds_a"]), int(r["seeds_b"])) >= min_seeds]
    if not rows:
        return f"(no comparison of {figure} with {min_seeds} runs a side or more yet)"
    lines = ["| task | a - b | fidelity | measure | seeds a / b | half-width unpaired | paired (seeds) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        paired = (f"{(float(r['paired_high']) - float(r['paired_low'])) / 2:.2f} ({r['paired_seeds']})"
                  if r.get("paired_low") not in (None, "") else "-")
        lines.append(f"| {r['task']} | {r['a']} - {r['b']} | {r['fidelity']} | {r['measure']} | {r['seeds_a']} / "
                     f"{r['seeds_b']} | {(float(r['ci_high']) - float(r['ci_low'])) / 2:.2f} | {paired} |")
    return "\n".join(lines)


def markdown_walltime(figure: str, results_root="results") -> str:
    """results/FIGURE/walltime.csv per task and method: runs, median training wall minutes of one, and training wall
    hours of all summed (a wait inside a run, e.g. a paused queue, counts; evaluation does not); per task the sum."""
    path = Path(results_root) / figure / "walltime.csv"
    if not path.exists():
        return f"(no run times for {figure} yet)"
    rows = csvio.read_csv(path)
    lines = ["| task | method | runs | train minutes per run (median) | train hours, runs summed | env steps per run |",
             "|---|---|---|---|---|---|"]
    for task in dict.fromkeys(r["task"] for r in rows):
        mine = [r for r in rows if r["task"] == task]
        lines += [f"| {task} | {r['method']} | {r['seeds']} | {float(r['train_minutes_median']):.1f} | "
                  f"{float(r['train_hours_total']):.2f} | {float(r['env_steps_mean']):,.0f} |" for r in mine]
        lines.append(f"| {task} | **all** | {sum(int(r['seeds']) for r in mine)} |  | "
                     f"**{sum(float(r['train_hours_total']) for r in mine):.2f}** |  |")
    return "\n".join(lines)
