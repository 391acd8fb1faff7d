"""What carries R (docs/design.md section 5c, exploratory): key PRCG(4,20) and RCG best-of-4 with the start estimate
R(pi, s0) at lambda 0 (r_0 + gamma V(s_1), the critic's largest share), at the paper's band (0.93, 0.96) and at the
band (0.1, 0.9).

Project dependencies: prcg_minimal.experiments.claims (run_scores), .confirm (import_run, waiting, command_line),
.csvio, .registry (VARIANTS), .stats (diff_ci).

    runs      key_prcg-m4-K20_it200_s{60-64}_V and key_rcg-best-m4_it200_s{60-64}_V for V in lam0 (the paper's band)
              and lam0wide (0.1, 0.9): 20 runs, trained with `python -m prcg_minimal queue` from a worktree of main at
              one clean commit, imported to results/r_check/runs/NAME/ with their progress.csv and `started_at`
    reported  per band and arm: how many learners' pools grew past the goal states (counts); the share of the
              evaluated candidate starts (those an episode began at) whose R lies in the band under lambda 0 and
              under PPO's lambda, from the same batches (progress.csv's good_frac_N and good_frac_ppo_lam_N, mean
              over the iterations, learners and runs);
              where every pool of both arms grew, the Experiments 5-6 rate PRCG(4,20) - RCG best-of-4 (IQMs) with
              its 95% bootstrap interval over the runs. Exploratory: no test, no decision.

Nothing is reported before all 20 runs are in.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from prcg_minimal.experiments import claims, confirm, csvio, registry, stats

ARMS = {"PRCG(4,20)": "key_prcg-m4-K20_it200", "RCG best-of-4": "key_rcg-best-m4_it200"}
BANDS = {"lam0": "(0.93, 0.96), the paper's", "lam0wide": "(0.1, 0.9), the defaults'"}
SEEDS = tuple(range(60, 65))
PATH = "lanes"  # the code path the runs must record (checkpoints.run_meta)
PLAN_HEADING = "**What carries R (exploratory).**"  # its bullet in design.md 5c; its first commit dates the plan
ROOT = "results/r_check"


def planned_names() -> list:
    return [f"{prefix}_s{s}_{band}" for band in BANDS for s in SEEDS for prefix in ARMS.values()]


def import_run(export_dir: str | Path, run_dir: str | Path, root: str | Path = ROOT) -> Path:
    """Copy an export of a planned run and its progress.csv to root/runs/NAME/, adding `started_at`. Refuses a run
    outside the plan, one whose RCG fields are not its variant's, or one not trained on the one path at one clean
    commit."""
    one_commit = confirm.trained_at_one_clean_commit(PATH)

    def check(name: str, prov: dict) -> None:
        one_commit(name, prov)
        variant = registry.VARIANTS[name.rsplit("_", 1)[1]]
        got = {k: prov["configs"]["rcg"][k] for k in variant}
        if got != variant:
            raise ValueError(f"{name}: trained with {got}, not its variant's {variant}")

    return confirm.import_run(export_dir, run_dir, root, planned=planned_names(),
                              plan="the R check (design.md section 5c)", check=check, extra=("progress.csv",))


def run_facts(run: Path) -> dict:
    """One imported run: its learners' pools (grown past the goal states or not), the shares of candidates in the
    band under lambda 0 and under PPO's lambda (means over iterations and learners), its Experiments 5-6 rate."""
    summary = json.loads((run / "summary.json").read_text())
    pool = csvio.read_csv(run / "pool.csv")
    goals = sum(1 for r in pool if r["model"] == "0" and int(r["found"]) == 0)
    rows = csvio.read_csv(run / "progress.csv")
    m = len(summary["pool_sizes"])
    share = {key: float(np.mean([float(r[f"{key}_{n}"]) for r in rows for n in range(m)]))
             for key in ("good_frac", "good_frac_ppo_lam")}
    return {"grew": sum(int(size > goals) for size in summary["pool_sizes"]), "learners": m,
            "share_lam0": share["good_frac"], "share_ppo_lam": share["good_frac_ppo_lam"],
            "rate": claims.run_scores(run)["rate"]}


def analyse(root: str | Path = ROOT) -> dict:
    """Per band and arm the counts and shares; per band the rate difference where every pool grew. Else
    {"complete": False, "in": n, "of": 20}."""
    runs = {n: Path(root) / "runs" / n for n in planned_names()}
    have = sum((p / "final.csv").exists() for p in runs.values())
    if have < len(runs):
        return {"complete": False, "in": have, "of": len(runs)}
    rows, diffs = [], {}
    for band in BANDS:
        facts = {arm: [run_facts(runs[f"{p}_s{s}_{band}"]) for s in SEEDS] for arm, p in ARMS.items()}
        for arm, fs in facts.items():
            rows.append({"band": band, "arm": arm, "grew": sum(f["grew"] for f in fs),
                         "learners": sum(f["learners"] for f in fs),
                         "share_lam0": float(np.mean([f["share_lam0"] for f in fs])),
                         "share_ppo_lam": float(np.mean([f["share_ppo_lam"] for f in fs]))})
        if all(f["grew"] == f["learners"] for fs in facts.values() for f in fs):
            a, b = (np.array([f["rate"] for f in facts[arm]]) for arm in ARMS)
            d, low, high = stats.diff_ci(a, b)
            diffs[band] = {"diff": d, "ci_low": low, "ci_high": high}
    return {"complete": True, "rows": rows, "diffs": diffs}


def markdown(root: str | Path = ROOT) -> str:
    res = analyse(root)
    if not res["complete"]:
        return confirm.waiting(f"{res['in']}/{res['of']}", "computed")
    lines = ["| band | arm | learners whose pool grew | evaluated candidates in the band, lambda 0 | the same, PPO's "
             "lambda |",
             "|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(f"| {BANDS[r['band']]} | {r['arm']} | {r['grew']} of {r['learners']} | {r['share_lam0']:.3f} | "
                     f"{r['share_ppo_lam']:.3f} |")
    for band, d in res["diffs"].items():
        lines.append(f"\nBand {BANDS[band]}: every pool grew; rate PRCG(4,20) - RCG best-of-4 (IQMs) {d['diff']:+.3f} "
                     f"[{d['ci_low']:+.3f}, {d['ci_high']:+.3f}] (95% bootstrap over 5 runs each; exploratory).")
    for band in BANDS:
        if band not in res["diffs"]:
            lines.append(f"\nBand {BANDS[band]}: not every pool grew, so no rate difference is computed.")
    return "\n".join(lines)


def main(argv=None) -> None:
    confirm.command_line(argv, "python -m prcg_minimal.experiments.r_check", __doc__.split("\n")[0],
                         planned_names(), ROOT, import_run, markdown, "the R check's table")


if __name__ == "__main__":
    main()
