"""The headline family: the nine comparisons whose verdicts docs/results.md states in bold, Holm-controlled.

Project dependencies: prcg_minimal.experiments.csvio, .stats.

    family     on each of grasp, door and key, at the task's headline fidelity and on the claim's rated experiments
               (grasp: 2, 3, 5, 6 in physics; door and key: 5 and 6 in kinematic): PRCG(4,20) - RCG, RCG best-of-4
               - RCG, PRCG(4,20) - RCG best-of-4
    p-value    compare.csv's p_boot: from the same bootstrap resamples as the row's interval (stats.diff_p)
    Holm       stats.holm over the nine; "ahead" / "behind" only where the adjusted p is below 0.05; where it is
               not, the rule's other words ("level", "no difference detected") read from the unadjusted interval

A row whose arms did not record their training commit (provenance "unrecorded: ...") keeps its word but is not
stated in bold. Every other interval docs/results.md quotes (the baselines, PRCG(2,20), one experiment alone, seeds
solved, Q1, Q3, the K search, the mazes) is reported as it is, unadjusted, and is not stated in bold.
"""
from __future__ import annotations

from pathlib import Path

from prcg_minimal.experiments import csvio, stats

FIGURE = "learning_curves"
FIDELITY = {"grasp": "physics", "door": "kinematic", "key": "kinematic"}  # design.md section 5
MEASURE = {"grasp": "success, exps 2,3,5,6", "door": "success, exps 5,6", "key": "success, exps 5,6"}
PAIRS = (("PRCG(4,20)", "RCG"), ("RCG best-of-4", "RCG"), ("PRCG(4,20)", "RCG best-of-4"))
ALPHA = 0.05


def family() -> list:
    """The nine (task, a, b) of the family, in the order of the table."""
    return [(task, a, b) for a, b in PAIRS for task in ("key", "grasp", "door")]


def holm_word(p_adj: float, low: float, high: float, runs_a: int, runs_b: int) -> str:
    """The headline's word: 'ahead' / 'behind' where Holm rejects (adjusted p < ALPHA; the side from the interval),
    else the rule's word for the unadjusted interval with any 'ahead' / 'behind' read as 'no difference detected'."""
    word = stats.verdict(low, high, runs_a, runs_b)
    if word == "exploratory":
        return word
    if p_adj < ALPHA:
        return "ahead" if low + high > 0 else "behind"
    return "no difference detected" if word in ("ahead", "behind") else word


def rows(results_root="results") -> list:
    """The family's compare.csv rows with p_holm and the Holm-controlled word added."""
    path = Path(results_root) / FIGURE / "compare.csv"
    by = {(r["task"], r["a"], r["b"], r["fidelity"], r["measure"]): r for r in csvio.read_csv(path)}
    out = []
    for task, a, b in family():
        key = (task, a, b, FIDELITY[task], MEASURE[task])
        if key not in by:
            raise ValueError(f"headline: {path} has no row {key}; re-run `reproduce learning_curves --no-train`")
        if by[key].get("p_boot") in (None, ""):
            raise ValueError(f"headline: {path} has no p_boot column; re-run `reproduce learning_curves --no-train`")
        out.append(dict(by[key]))
    for r, p in zip(out, stats.holm([float(r["p_boot"]) for r in out])):
        r["p_holm"] = p
        r["holm_verdict"] = holm_word(p, float(r["ci_low"]), float(r["ci_high"]), int(r["seeds_a"]),
                                      int(r["seeds_b"]))
    return out


def markdown(results_root="results") -> str:
    lines = ["| task | a - b | fidelity | measure | seeds a / b | IQM difference [95%] | p | p (Holm, 9) | verdict | "
             "provenance |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows(results_root):
        iv = f"{float(r['iqm_diff']):+.2f} [{float(r['ci_low']):+.2f}, {float(r['ci_high']):+.2f}]"
        lines.append(f"| {r['task']} | {r['a']} - {r['b']} | {r['fidelity']} | {r['measure']} | {r['seeds_a']} / "
                     f"{r['seeds_b']} | {iv} | {float(r['p_boot']):.4f} | {r['p_holm']:.4f} | {r['holm_verdict']} | "
                     f"{r.get('provenance') or '-'} |")
    return "\n".join(lines)
