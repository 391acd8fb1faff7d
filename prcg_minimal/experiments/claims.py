"""The plan of docs/design.md section 5c: the paper's training strategies (Q3) and swap interval K, decided on key.

Project dependencies: prcg_minimal.experiments.confirm (the import, the tests and the power formulas of 5b),
.report (a run's reported policy row, the drawdown), .csvio, .stats.

The plan is fixed before its runs; this module holds it as constants and computes it only when every planned run
is in (no interim look):

    new arms    PRCG(4,5), PRCG(4,10), PRCG(4,50) at seeds 60-81; PRCG(4,20)-i, PRCG(4,20)-ci, RCG(4)-ci at
                seeds 60-69; key, 200 iterations, trained at the pinned commit, exported to
                results/claims/runs/NAME/ with `started_at` stamped from the run folder
    references  PRCG(4,20) (K = 20) and RCG best-of-4 (no swap) at seeds 20-59, the runs of section 5b
    measures    rate (mean success over Experiments 5 and 6), Experiment 6, Experiment 3 solved, and the
                drawdown of the reported policy's Experiment 6 curve; kinematic
    family K    K1-K3 rate PRCG(4,k) - PRCG(4,20), K4-K6 rate PRCG(4,k) - RCG best-of-4 (k = 5, 10, 50),
                K7 drawdown PRCG(4,5) - PRCG(4,20); Holm over 7, intervals at 1 - 0.05 / 7
    family Q3   Q3a drawdown PRCG(4,20)-ci - PRCG(4,20), Q3b drawdown RCG(4)-ci - PRCG(4,20); Holm over 2
    tests       permutation test of the difference of means, percentile bootstrap interval (confirm's)
    exploratory every other comparison of the plan: 95% intervals, section 5's words, no test

    python -m prcg_minimal.experiments.claims import PINNED_RESULTS PINNED_RUNS   # copy and stamp exports
    python -m prcg_minimal.experiments.claims report                              # the tables, or "waiting"
"""
from __future__ import annotations

from pathlib import Path
from statistics import NormalDist

import numpy as np

from prcg_minimal.experiments import confirm, csvio, report, stats

PLAN_HEADING = "## 5c. The last two claims on key"  # design.md's section; its first commit dates the plan
ROOT = "results/claims"
REFERENCE_ROOT = confirm.ROOT  # the references' runs: results/confirm/runs/NAME/
FIDELITY, ALPHA = "kinematic", 0.05
K_SEEDS, Q3_SEEDS = tuple(range(60, 82)), tuple(range(60, 70))
# arm -> (run name prefix, seeds, root key): "new" arms live under ROOT, references under REFERENCE_ROOT
ARMS = {
    "PRCG(4,20)": ("key_prcg-m4-K20_it200", confirm.SEEDS, "reference"),
    "RCG best-of-4": ("key_rcg-best-m4_it200", confirm.SEEDS, "reference"),
    "PRCG(4,5)": ("key_prcg-m4-K5_it200", K_SEEDS, "new"),
    "PRCG(4,10)": ("key_prcg-m4-K10_it200", K_SEEDS, "new"),
    "PRCG(4,50)": ("key_prcg-m4-K50_it200", K_SEEDS, "new"),
    "PRCG(4,20)-i": ("key_prcg-i-m4-K20_it200", Q3_SEEDS, "new"),
    "PRCG(4,20)-ci": ("key_prcg-ci-m4-K20_it200", Q3_SEEDS, "new"),
    "RCG(4)-ci": ("key_rcg-ci-m4_it200", Q3_SEEDS, "new"),
}
K_ARMS, Q3_ARMS = ("PRCG(4,5)", "PRCG(4,10)", "PRCG(4,50)"), ("PRCG(4,20)-i", "PRCG(4,20)-ci", "RCG(4)-ci")
# (hypothesis, measure, a, b): the difference a - b
FAMILIES = {
    "K": [(f"K{i + 1}", "rate", k, "PRCG(4,20)") for i, k in enumerate(K_ARMS)]
         + [(f"K{i + 4}", "rate", k, "RCG best-of-4") for i, k in enumerate(K_ARMS)]
         + [("K7", "drawdown", "PRCG(4,5)", "PRCG(4,20)")],
    "Q3": [("Q3a", "drawdown", "PRCG(4,20)-ci", "PRCG(4,20)"), ("Q3b", "drawdown", "RCG(4)-ci", "PRCG(4,20)")],
}
EXPLORATORY = (
    [("exp3", k, ref) for k in K_ARMS for ref in ("PRCG(4,20)", "RCG best-of-4")]
    + [("drawdown", k, "PRCG(4,20)") for k in ("PRCG(4,10)", "PRCG(4,50)")]
    + [(measure, s, "PRCG(4,20)") for s in Q3_ARMS for measure in ("exp3", "exp6", "rate")]
    + [("drawdown", "PRCG(4,20)-i", "PRCG(4,20)")]
)
LEVEL = {"rate": 0.10, "drawdown": 0.03}  # "level": the family's interval within +/- the effect the plan powers
MEASURES = {"rate": "mean success, exps 5,6", "exp6": "success, exp 6", "exp3": "exp 3 seeds solved",
            "drawdown": "drawdown, exp 6 curve"}
# The power analysis's inputs, fixed by the plan before its runs; tests/test_claims.py recomputes the sds and counts
# from seeds 20-59. Per-run sds (PRCG(4,20), RCG best-of-4) at 3 decimals; a new arm is assumed to spread as the wider.
FRESH_SDS = {"rate": (0.091, 0.107), "exp6": (0.131, 0.146), "drawdown": (0.029, 0.028)}
FRESH_SOLVED = ("13/40", "16/40")
POWER_AT = {"rate": 0.10, "exp6": 0.10, "drawdown": (0.03, 0.05), "exp3": ((0.325, 0.025), (0.325, 0.125))}
CONFIRMATORY_POWER = 0.8  # a measure is confirmatory where its planned count gives at least this at the effect named


def planned_names() -> list:
    """The new runs of the plan, seed-major."""
    return [f"{ARMS[a][0]}_s{s}" for s in K_SEEDS for a in K_ARMS + Q3_ARMS if s in ARMS[a][1]]


def import_run(export_dir: str | Path, run_dir: str | Path, root: str | Path = ROOT) -> Path:
    """Copy a pinned worktree's export of a planned run to root/runs/NAME/, stamped with its start (confirm's)."""
    return confirm.import_run(export_dir, run_dir, root, planned=planned_names(), plan="design.md 5c")


# --- the scores ------------------------------------------------------------------------------------------------

def run_scores(run: Path) -> dict:
    """{measure: value} of one exported run: rate, exp6, exp3 (0/1) and the Experiment 6 curve's drawdown."""
    row = report.reported_row(run / "final.csv", FIDELITY)
    curve = [float(r["exp6_rep"]) for r in csvio.read_csv(run / "curves.csv")]
    return {"rate": float(np.mean([float(row["exp5"]), float(row["exp6"])])), "exp6": float(row["exp6"]),
            "exp3": float(float(row["exp3"]) >= 0.5), "drawdown": report.drawdown(curve)}


def scores(root: str | Path = ROOT, reference_root: str | Path = REFERENCE_ROOT) -> dict:
    """{arm: {seed: run_scores}} of every exported run of the plan's arms."""
    roots = {"new": Path(root), "reference": Path(reference_root)}
    out: dict = {}
    for arm, (prefix, seeds, where) in ARMS.items():
        runs = {s: roots[where] / "runs" / f"{prefix}_s{s}" for s in seeds}
        out[arm] = {s: run_scores(p) for s, p in runs.items() if (p / "final.csv").exists()}
    return out


# --- the power of the plan ---------------------------------------------------------------------------------------

def power_row(n_new: int, family_size: int, n_ref: int = len(confirm.SEEDS)) -> dict:
    """The plan's power table row: each measure at its effect, n_new runs of a new arm against n_ref references,
    at Holm's first step (alpha / family_size). A new arm spreads as the wider reference arm."""
    a, sd = ALPHA / family_size, {m: max(v) for m, v in FRESH_SDS.items()}
    (r_k20, r_none), (e6_k20, _) = FRESH_SDS["rate"], FRESH_SDS["exp6"]
    return {"rate vs K = 20": confirm.mean_power(POWER_AT["rate"], r_k20, n_ref, sd["rate"], n_new, a),
            "rate vs no swap": confirm.mean_power(POWER_AT["rate"], r_none, n_ref, sd["rate"], n_new, a),
            "exp6": confirm.mean_power(POWER_AT["exp6"], e6_k20, n_ref, sd["exp6"], n_new, a),
            "drawdown": tuple(confirm.mean_power(d, FRESH_SDS["drawdown"][0], n_ref, sd["drawdown"], n_new, a)
                              for d in POWER_AT["drawdown"]),
            "exp3": tuple(confirm.fisher_power(ra, n_ref, rb, n_new, a) for ra, rb in POWER_AT["exp3"])}


# --- the analysis ------------------------------------------------------------------------------------------------

def _diff(sc: dict, measure: str, a: str, b: str, level: float) -> dict:
    """One row: a - b on measure, its interval at `level` (Newcombe for exp3, else the bootstrap of the mean)."""
    xa, xb = (np.array([v[measure] for v in sc[arm].values()]) for arm in (a, b))
    row = {"measure": MEASURES[measure], "a": a, "b": b, "n": (len(xa), len(xb))}
    if measure == "exp3":
        ka, kb = int(xa.sum()), int(xb.sum())
        z = NormalDist().inv_cdf(1 - (1 - level) / 2)
        d, lo, hi = stats.solved_diff_ci(ka, len(xa), kb, len(xb), z=z)
        row.update(a_value=f"{ka}/{len(xa)}", b_value=f"{kb}/{len(xb)}", diff=d, ci_low=lo, ci_high=hi,
                   p=confirm.fisher_exact(ka, len(xa), kb, len(xb)))
    else:
        lo, hi = confirm.boot_mean_diff(xa, xb, level)
        row.update(a_value=f"{xa.mean():.3f}", b_value=f"{xb.mean():.3f}", diff=float(xa.mean() - xb.mean()),
                   ci_low=lo, ci_high=hi, p=confirm.permutation_p(xa, xb))
    return row


def called(measure: str, p_adj: float, low: float, high: float) -> str:
    """The plan's words for one hypothesis of a family: a detected difference by its sign, else 'level' where the
    family's interval lies within +/- LEVEL[measure], else 'not decided at this power'."""
    if p_adj < ALPHA:
        if measure == "drawdown":
            return "less steady" if low + high > 0 else "steadier"
        return "ahead" if low + high > 0 else "behind"
    band = LEVEL[measure] + stats.EDGE_EPS
    return "level" if -band <= low and high <= band else "not decided at this power"


def analyse(root: str | Path = ROOT, reference_root: str | Path = REFERENCE_ROOT) -> dict:
    """Both families and the exploratory rows once every planned run is in, else {"complete": False, "in": ...}."""
    sc = scores(root, reference_root)
    have = {arm: len(sc[arm]) for arm in ARMS}
    if any(have[arm] < len(ARMS[arm][1]) for arm in ARMS):
        return {"complete": False, "in": have, "of": {arm: len(ARMS[arm][1]) for arm in ARMS}}
    families = {}
    for fam, hyps in FAMILIES.items():
        level = 1 - ALPHA / len(hyps)
        rows = [dict(_diff(sc, measure, a, b, level), hypothesis=h) for h, measure, a, b in hyps]
        for r, p_adj, (_, measure, _, _) in zip(rows, stats.holm([r["p"] for r in rows]), hyps):
            r.update(p_holm=p_adj, called=called(measure, p_adj, r["ci_low"], r["ci_high"]), band=LEVEL[measure])
        families[fam] = {"level": level, "rows": rows}
    explore = []
    for measure, a, b in EXPLORATORY:
        r = _diff(sc, measure, a, b, 0.95)
        r["called"] = stats.verdict(r["ci_low"], r["ci_high"], *r["n"])
        explore.append(r)
    return {"complete": True, "families": families, "exploratory": explore,
            "power": {"K": power_row(len(K_SEEDS), len(FAMILIES["K"])),
                      "Q3": power_row(len(Q3_SEEDS), len(FAMILIES["Q3"]))}}


def paper_claims(res: dict) -> dict:
    """The paper's three claims read off the families' rows by the plan's rule (design.md 5c), res complete:
    {claim: (holds for, the rows' words)}: "K = 20 best" holds for each k whose K1-K3 row finds PRCG(4,k) behind;
    "K = 5 unstable" where K7 finds PRCG(4,5) less steady; "a common pool is less stable" for each common-pool
    strategy whose Q3a / Q3b row finds it less steady. `holds for` lists the arms; the words, every row's call."""
    rows = {r["hypothesis"]: r for f in res["families"].values() for r in f["rows"]}
    read = {"K = 20 best": (("K1", "K2", "K3"), "behind"), "K = 5 unstable": (("K7",), "less steady"),
            "a common pool is less stable": (("Q3a", "Q3b"), "less steady")}
    return {claim: ([rows[h]["a"] for h in hyps if rows[h]["called"] == word],
                    "; ".join(f"{h} {rows[h]['a']} - {rows[h]['b']}: {rows[h]['called']}" for h in hyps))
            for claim, (hyps, word) in read.items()}


def markdown(root: str | Path = ROOT, reference_root: str | Path = REFERENCE_ROOT, families: tuple = ("K", "Q3"),
             arms: tuple = K_ARMS + Q3_ARMS) -> str:
    """The families named and the exploratory rows whose arm a is in `arms`; or how many runs are in."""
    res = analyse(root, reference_root)
    if not res["complete"]:
        ins = ", ".join(f"{arm} {res['in'][arm]}/{res['of'][arm]}" for arm in ARMS if ARMS[arm][2] == "new")
        return confirm.waiting(ins)
    lines = []
    for fam, f in ((fam, res["families"][fam]) for fam in families):
        lines += [f"Family {fam} (Holm over {len(f['rows'])}; intervals at {100 * f['level']:.2f}%):", "",
                  "| hypothesis | measure | a - b | a | b | difference [interval] | p | p (Holm) | called |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in f["rows"]:
            lines.append(f"| {r['hypothesis']} | {r['measure']} | {r['a']} - {r['b']} | {r['a_value']} | "
                         f"{r['b_value']} | {r['diff']:+.3f} [{r['ci_low']:+.3f}, {r['ci_high']:+.3f}] | "
                         f"{r['p']:.4f} | {r['p_holm']:.4f} | {r['called']} |")
        lines.append("")
    which = {"K": ("K = 20 best", "K = 5 unstable"), "Q3": ("a common pool is less stable",)}
    how = {"K = 20 best": "holds against ", "K = 5 unstable": "holds", "a common pool is less stable": "holds for "}
    for claim, (holds, words) in paper_claims(res).items():
        if any(claim in which[f] for f in families):
            said = (how[claim] + (", ".join(holds) if how[claim].endswith(" ") else "")) if holds else "not shown"
            lines.append(f"The paper's claim \"{claim}\": {said} ({words}).")
    lines += ["", "Exploratory (95% intervals, no test):", "", "| measure | a - b | a | b | difference [95%] | words |",
              "|---|---|---|---|---|---|"]
    for r in (r for r in res["exploratory"] if r["a"] in arms):
        lines.append(f"| {r['measure']} | {r['a']} - {r['b']} | {r['a_value']} | {r['b_value']} | "
                     f"{r['diff']:+.3f} [{r['ci_low']:+.3f}, {r['ci_high']:+.3f}] | exploratory: {r['called']} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    confirm.command_line(argv, "python -m prcg_minimal.experiments.claims", __doc__.split("\n")[0], planned_names(),
                         ROOT, import_run, markdown, "the plan's tables")


if __name__ == "__main__":
    main()
