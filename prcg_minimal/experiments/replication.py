"""The replication on the one path (docs/design.md section 7): key RCG and PRCG(4,20), seeds 0-9, retrained on the
one path and compared seed by seed with the pinned commit's committed runs.

Project dependencies: prcg_minimal.experiments.confirm (import_run, waiting, command_line), .claims (run_scores), .stats
(holm).

    runs        key_rcg-m1_it200_s{0-9} and key_prcg-m4-K20_it200_s{0-9}, trained with `python -m prcg_minimal
                queue --results FRESH` from a worktree of main at one clean commit (path "lanes"), imported to
                results/replication/runs/NAME/, each provenance.json stamped with `started_at`. FRESH is another
                folder than the worktree's results/, whose runs/ holds the pinned exports of these names (the queue
                refuses names exported there from other run folders)
    references  the same names in results/runs/, the pinned commit's (path "lockstep+stacked")
    measures    rate (mean success of Experiments 5 and 6) and exp3 (Experiment 3 solved, 0/1), of the reported
                policy, kinematic (claims.run_scores)
    test        per arm and measure: the mean over seeds of the paired difference (one path - pinned), an exact
                sign-flip p, a percentile bootstrap interval over seeds at 98.75%; Holm over the four
    words       "no difference detected" with what the interval excludes, or "differs" (a bug to find)

Nothing is reported before all 20 runs are in.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from prcg_minimal.experiments import claims, confirm, stats

ARMS = {"RCG": "key_rcg-m1_it200", "PRCG(4,20)": "key_prcg-m4-K20_it200"}
SEEDS = tuple(range(10))
MEASURES = ("rate", "exp3")
ALPHA = 0.05
LEVEL = 1 - ALPHA / (len(ARMS) * len(MEASURES))  # 98.75%: the four comparisons' Bonferroni level
N_BOOT = 10_000
PATH = "lanes"  # the code path the runs must record (checkpoints.run_meta)
PLAN_HEADING = "**The replication on the one path (plan, committed before its runs).**"
ROOT = "results/replication"
REFERENCE_ROOT = "results"


def planned_names() -> list:
    return [f"{prefix}_s{s}" for s in SEEDS for prefix in ARMS.values()]


def import_run(export_dir: str | Path, run_dir: str | Path, root: str | Path = ROOT) -> Path:
    """Copy an export of a planned run to root/runs/NAME/, adding `started_at` (from run_dir). Refuses a run outside
    the plan, one not trained on the one path, or one trained at more than one commit or a dirty one."""
    return confirm.import_run(export_dir, run_dir, root, planned=planned_names(), plan="the replication (design.md "
                              "section 7)", check=confirm.trained_at_one_clean_commit(PATH))


def sign_flip_p(d) -> float:
    """Two-sided exact p of mean(d) = 0: the share of the 2^n sign patterns whose mean is at least as far from 0."""
    d = np.asarray(d, dtype=np.float64)
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=len(d))))
    means = np.abs(signs @ d) / len(d)
    return float(np.mean(means >= abs(d.mean()) - 1e-12))


def boot_ci(d, level: float = LEVEL, n_boot: int = N_BOOT, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of mean(d) over the seeds (resampled with replacement)."""
    d = np.asarray(d, dtype=np.float64)
    idx = np.random.default_rng(seed).integers(len(d), size=(n_boot, len(d)))
    means = d[idx].mean(1)
    return float(np.quantile(means, (1 - level) / 2)), float(np.quantile(means, 1 - (1 - level) / 2))


def words(p_holm: float, low: float, high: float) -> str:
    if p_holm < ALPHA:
        return "differs"
    return f"no difference detected (differences outside [{low:+.3f}, {high:+.3f}] are excluded)"


def analyse(root: str | Path = ROOT, reference_root: str | Path = REFERENCE_ROOT) -> dict:
    """The four comparisons once every planned run is in, else {"complete": False, "in": n, "of": 20}."""
    pairs = {arm: {s: (Path(root) / "runs" / f"{p}_s{s}", Path(reference_root) / "runs" / f"{p}_s{s}")
                   for s in SEEDS} for arm, p in ARMS.items()}
    have = sum((new / "final.csv").exists() for per in pairs.values() for new, _ in per.values())
    if have < len(planned_names()):
        return {"complete": False, "in": have, "of": len(planned_names())}
    rows = []
    for arm, per in pairs.items():
        sc = {s: (claims.run_scores(new), claims.run_scores(ref)) for s, (new, ref) in per.items()}
        for m in MEASURES:
            d = np.array([sc[s][0][m] - sc[s][1][m] for s in SEEDS])
            low, high = boot_ci(d)
            rows.append({"arm": arm, "measure": m, "one_path": float(np.mean([sc[s][0][m] for s in SEEDS])),
                         "pinned": float(np.mean([sc[s][1][m] for s in SEEDS])), "diff": float(d.mean()),
                         "ci_low": low, "ci_high": high, "p": sign_flip_p(d)})
    for r, p in zip(rows, stats.holm([r["p"] for r in rows])):
        r["p_holm"], r["words"] = p, words(p, r["ci_low"], r["ci_high"])
    return {"complete": True, "level": LEVEL, "rows": rows}


def markdown(root: str | Path = ROOT, reference_root: str | Path = REFERENCE_ROOT) -> str:
    res = analyse(root, reference_root)
    if not res["complete"]:
        return confirm.waiting(f"{res['in']}/{res['of']}")
    lines = [f"| arm | measure | one path | pinned | paired difference [{100 * res['level']:.2f}%] | p | p (Holm) | "
             "called |", "|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(f"| {r['arm']} | {r['measure']} | {r['one_path']:.3f} | {r['pinned']:.3f} | {r['diff']:+.3f} "
                     f"[{r['ci_low']:+.3f}, {r['ci_high']:+.3f}] | {r['p']:.4f} | {r['p_holm']:.4f} | {r['words']} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    confirm.command_line(argv, "python -m prcg_minimal.experiments.replication", __doc__.split("\n")[0],
                         planned_names(), ROOT, import_run, markdown, "the replication's table")


if __name__ == "__main__":
    main()
