"""The confirmatory replication of docs/design.md section 5b: does swapping critics add to having four models?

Project dependencies: prcg_minimal.experiments.provenance, .report (a run's reported policy row).

The plan is fixed before its runs (design.md 5b); this module holds it as constants and computes it only when
every planned run is in (no interim look):

    runs      key PRCG(4,20) and RCG best-of-4, 200 iterations, seeds 20-59, trained at the pinned commit,
              exported to results/confirm/runs/NAME/ (apart from results/runs/, so the main tables do not
              pool them), each provenance.json stamped with `started_at` from its run folder
    H1        Experiment 3 solved (one deterministic trial per seed), kinematic: Fisher's exact test,
              two-sided; Newcombe's interval of the difference of the shares solved
    H2        mean success over Experiments 5 and 6, kinematic, one score per run: permutation test of the
              difference of means, two-sided; percentile bootstrap interval of the difference of means
    family    Holm over {H1, H2} at alpha 0.05 (stats.holm); intervals at the Bonferroni level 1 - alpha / 2
    power     beside each verdict, at the plan's effects (POWER_AT): H1 exact, by enumerating both binomials;
              H2 from the normal model of the plan (the per-run sds of seeds 0-19), in closed form
    blocks    seeds 0-19 (results/runs/) and 20-59 apart, with how well they agree: never pooled, since 0-19 is
              the block in which the difference under test was picked out

    python -m prcg_minimal.experiments.confirm import PINNED_RESULTS PINNED_RUNS   # copy and stamp exports
    python -m prcg_minimal.experiments.confirm report                              # the table, or "waiting"
"""
from __future__ import annotations

import argparse
import datetime
import json
import shutil
from math import comb
from pathlib import Path
from statistics import NormalDist

import numpy as np

from prcg_minimal.experiments import provenance, report, stats

TASK, ITERATIONS, FIDELITY = "key", 200, "kinematic"
ARMS = {"PRCG(4,20)": "key_prcg-m4-K20_it200", "RCG best-of-4": "key_rcg-best-m4_it200"}  # a - b in this order
SEEDS = tuple(range(20, 60))
PINNED_COMMIT = "8ba9314a70adfe87aa855a378c90c8b6c7a42ac8"
ALPHA = 0.05
FAMILY = ("H1", "H2")
PLAN_HEADING = "## 5b. The confirmatory replication"  # design.md's section; its first commit dates the plan
ROOT = "results/confirm"
EARLIER_ROOT = "results"  # where seeds 0-19 live (EARLIER_ROOT/runs/NAME/), the main tables' runs
N_PERM, N_BOOT = 100_000, 10_000
H1_EXP, H2_EXPS = 3, (5, 6)
LEVEL_BAND = stats.LEVEL_BAND
EARLIER_SEEDS = tuple(range(20))  # the seeds whose result the plan tests; shown beside SEEDS, never pooled
# The power analysis's inputs, fixed by the plan (design.md 5b) before its runs, like SEEDS and ALPHA; they come from
# seeds 0-19, and tests/test_confirm.py recomputes them from those runs.
POWER_AT = {"H1": ((0.70, 0.30), (0.60, 0.40)),  # (rate a, rate b): seeds 0-19's, and the smaller effect named
            "H2": (0.05, 0.026)}  # differences: seeds 0-19's IQM difference (2 decimals) and mean difference
H2_SDS = (0.09, 0.08)  # per-run sds of the H2 score on seeds 0-19 (PRCG(4,20), RCG best-of-4), 2 decimals


def planned_names() -> list:
    return [f"{prefix}_s{s}" for s in SEEDS for prefix in ARMS.values()]


# --- the runs: copy a pinned export and stamp its start ------------------------------------------------------

def started_at(run_dir: str | Path) -> str:
    """The run's start, UTC ISO 8601: the modification time of its run folder's run.json, which train_run writes
    before iteration 0 (a resume rewrites it, so the stamp is never earlier than the start)."""
    path = Path(run_dir) / "run.json"
    if not path.exists():
        raise FileNotFoundError(f"{run_dir}: no run.json, so no start time; is this a run folder?")
    t = path.stat().st_mtime
    return datetime.datetime.fromtimestamp(t, datetime.UTC).isoformat(timespec="seconds")


def import_run(export_dir: str | Path, run_dir: str | Path, root: str | Path = ROOT, planned=None,
               plan: str = "the confirmatory plan (design.md 5b)", check=None, extra: tuple = ()) -> Path:
    """Copy results/runs/NAME/ of a worktree to root/runs/NAME/, adding `started_at` (from run_dir) to its
    provenance.json. Refuses a run outside the plan (`planned`: its run names; this module's by default) or one whose
    training record `check(name, provenance)` refuses (default: trained_at_pinned). extra: files of run_dir copied
    beside the export (e.g. progress.csv)."""
    export_dir, run_dir = Path(export_dir), Path(run_dir)
    if export_dir.name not in (planned_names() if planned is None else planned):
        raise ValueError(f"{export_dir.name} is not a run of {plan}")
    prov = provenance.read(export_dir)
    if prov is None or prov.get("source") != "recorded":
        raise ValueError(f"{export_dir}: no recorded provenance.json")
    (check or trained_at_pinned)(export_dir.name, prov)
    dest = Path(root) / "runs" / export_dir.name
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(export_dir, dest)
    for name in extra:
        shutil.copy(run_dir / name, dest / name)
    prov["started_at"] = started_at(run_dir)
    (dest / provenance.FILE).write_text(json.dumps(prov, indent=1))
    return dest


def trained_at_pinned(name: str, prov: dict) -> None:
    """Refuses a run not trained at the clean pinned commit (the plans of 5b and 5c)."""
    bad = [c for c in prov["trained_at"] if c["commit"] != PINNED_COMMIT or c["dirty"]]
    if bad:
        raise ValueError(f"{name}: trained at {bad}, not at the clean pinned commit {PINNED_COMMIT[:7]}")


def trained_at_one_clean_commit(path: str):
    """The check of a plan trained at a commit of main: on the code path `path` (checkpoints.run_meta), at one
    commit, not dirty."""
    def check(name: str, prov: dict) -> None:
        if prov.get("path") != path:
            raise ValueError(f"{name}: trained on the path {prov.get('path')!r}, not the one path {path!r}")
        commits = {(c["commit"], c["dirty"]) for c in prov["trained_at"]}
        if len(commits) != 1 or next(iter(commits))[1]:
            raise ValueError(f"{name}: trained at {sorted(commits)}, not at one clean commit")
    return check


# --- the tests -----------------------------------------------------------------------------------------------

def fisher_exact(ka: int, na: int, kb: int, nb: int) -> float:
    """Two-sided p-value of Fisher's exact test on the 2x2 table [[ka, na - ka], [kb, nb - kb]]: the total
    probability, under the hypergeometric law with the margins fixed, of every table no more likely than this one."""
    k, n = ka + kb, na + nb
    probs = {x: comb(na, x) * comb(nb, k - x) / comb(n, k) for x in range(max(0, k - nb), min(k, na) + 1)}
    return float(min(1.0, sum(p for p in probs.values() if p <= probs[ka] * (1 + 1e-7))))


def permutation_p(a, b, n_perm: int = N_PERM, seed: int = 0) -> float:
    """Two-sided permutation p-value of mean(a) - mean(b): the share of random relabellings of the pooled runs
    whose |difference| is at least the observed one, counting the observed labelling ((hits + 1) / (n + 1))."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    x, rng = np.concatenate([a, b]), np.random.default_rng(seed)
    obs = abs(a.mean() - b.mean())
    hits = 0
    for start in range(0, n_perm, 10_000):  # (chunk, runs) relabellings at a time
        idx = rng.permuted(np.tile(np.arange(len(x)), (min(10_000, n_perm - start), 1)), axis=1)
        d = x[idx[:, :len(a)]].mean(1) - x[idx[:, len(a):]].mean(1)
        hits += int((np.abs(d) >= obs - 1e-12).sum())
    return (hits + 1) / (n_perm + 1)


def boot_mean_diff(a, b, level: float, n_boot: int = N_BOOT, seed: int = 0) -> tuple:
    """(low, high): the percentile bootstrap interval at `level` of mean(a) - mean(b), each arm's runs resampled
    on their own."""
    a, b, rng = np.asarray(a, float), np.asarray(b, float), np.random.default_rng(seed)
    d = (a[rng.integers(0, len(a), (n_boot, len(a)))].mean(1) - b[rng.integers(0, len(b), (n_boot, len(b)))].mean(1))
    lo, hi = np.percentile(d, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return float(lo), float(hi)


def called(p_adj: float, low: float, high: float, level_band: float | None = None) -> str:
    """The plan's words for one hypothesis: 'confirmed: ahead' / 'reversed' where the adjusted p is below alpha
    (the sign from the interval's middle); else 'level' where the interval lies within +/- level_band (H2 only),
    else 'not confirmed at this power'."""
    if p_adj < ALPHA:
        return "confirmed: ahead" if low + high > 0 else "reversed"
    if level_band is not None and -level_band <= low and high <= level_band:
        return "level"
    return "not confirmed at this power"


def fisher_power(rate_a: float, na: int, rate_b: float, nb: int, alpha: float) -> float:
    """Exact power of fisher_exact at `alpha` with na and nb runs: the probability, over both binomials, of a
    table whose p-value is below alpha."""
    pa = [comb(na, k) * rate_a ** k * (1 - rate_a) ** (na - k) for k in range(na + 1)]
    pb = [comb(nb, k) * rate_b ** k * (1 - rate_b) ** (nb - k) for k in range(nb + 1)]
    return float(sum(pa[i] * pb[j] for i in range(na + 1) for j in range(nb + 1)
                     if fisher_exact(i, na, j, nb) < alpha))


def mean_power(diff: float, sd_a: float, na: int, sd_b: float, nb: int, alpha: float) -> float:
    """Power of a two-sided test of a difference of means at `alpha`, normal scores with these sds:
    P(|Z| > z_(1 - alpha/2)) for Z ~ N(diff / se, 1), se = sqrt(sd_a^2 / na + sd_b^2 / nb)."""
    nd, se = NormalDist(), (sd_a ** 2 / na + sd_b ** 2 / nb) ** 0.5
    z = nd.inv_cdf(1 - alpha / 2)
    return float(nd.cdf(diff / se - z) + nd.cdf(-diff / se - z))


def h1_power(rate_a: float, rate_b: float, n: int, alpha: float) -> float:
    """fisher_power with n seeds a side (H1's plan)."""
    return fisher_power(rate_a, n, rate_b, n, alpha)


def h2_power(diff: float, sd_a: float, sd_b: float, n: int, alpha: float) -> float:
    """mean_power with n runs a side (H2's plan)."""
    return mean_power(diff, sd_a, n, sd_b, n, alpha)


def powers(n: int = len(SEEDS), alpha: float = ALPHA / len(FAMILY)) -> dict:
    """{hypothesis: [(effect as printed, power)]} at POWER_AT, at Holm's first step (alpha / 2)."""
    return {"H1": [(f"{ra:.2f} vs {rb:.2f}", h1_power(ra, rb, n, alpha)) for ra, rb in POWER_AT["H1"]],
            "H2": [(f"{d:+.3f}", h2_power(d, *H2_SDS, n, alpha)) for d in POWER_AT["H2"]]}


# --- the analysis --------------------------------------------------------------------------------------------

def scores(root: str | Path = ROOT, seeds=SEEDS, runs_dir: str = "runs") -> dict:
    """{arm: {seed: (Experiment 3 solved 0/1, mean success over Experiments 5 and 6)}} of the exported runs."""
    out: dict = {}
    for arm, prefix in ARMS.items():
        out[arm] = {}
        for s in seeds:
            path = Path(root) / runs_dir / f"{prefix}_s{s}" / "final.csv"
            if path.exists():
                row = report.reported_row(path, FIDELITY)
                out[arm][s] = (float(float(row[f"exp{H1_EXP}"]) >= 0.5),
                               float(np.mean([float(row[f"exp{e}"]) for e in H2_EXPS])))
    return out


def analyse(root: str | Path = ROOT, earlier_root: str | Path = EARLIER_ROOT) -> dict:
    """The plan's table once all of SEEDS are in for both arms, else {"complete": False, "in": {arm: n}}; with it
    the power at the plan's effects and the two blocks of seeds apart (seeds 0-19 from earlier_root/runs/)."""
    sc = scores(root)
    have = {arm: len(v) for arm, v in sc.items()}
    if any(n < len(SEEDS) for n in have.values()):
        return {"complete": False, "in": have, "of": len(SEEDS)}
    (na, a), (nb, b) = [(arm, np.array([sc[arm][s] for s in SEEDS])) for arm in ARMS]
    ka, kb, n = int(a[:, 0].sum()), int(b[:, 0].sum()), len(SEEDS)
    level = 1 - ALPHA / len(FAMILY)
    z = NormalDist().inv_cdf(1 - (1 - level) / 2)  # 2.24 at the 97.5% level
    d1, lo1, hi1 = stats.solved_diff_ci(ka, n, kb, n, z=z)
    p = [fisher_exact(ka, n, kb, n), permutation_p(a[:, 1], b[:, 1])]
    lo2, hi2 = boot_mean_diff(a[:, 1], b[:, 1], level)
    adj = stats.holm(p)
    sds = tuple(round(float(np.std(x[:, 1], ddof=1)), 3) for x in (a, b))  # the fresh seeds' spread, as observed
    rows = [{"hypothesis": "H1", "measure": f"exp {H1_EXP} seeds solved", "a": na, "b": nb,
             "a_value": f"{ka}/{n}", "b_value": f"{kb}/{n}", "diff": d1, "ci_low": lo1, "ci_high": hi1,
             "p": p[0], "p_holm": adj[0], "called": called(adj[0], lo1, hi1)},
            {"hypothesis": "H2", "measure": "mean success, exps 5,6", "a": na, "b": nb,
             "a_value": f"{a[:, 1].mean():.3f}", "b_value": f"{b[:, 1].mean():.3f}",
             "diff": float(a[:, 1].mean() - b[:, 1].mean()), "ci_low": lo2, "ci_high": hi2,
             "p": p[1], "p_holm": adj[1], "called": called(adj[1], lo2, hi2, LEVEL_BAND)}]
    fresh = {"sds": sds, "H2": [(f"{d:+.3f}", h2_power(d, *sds, n, ALPHA / len(FAMILY))) for d in POWER_AT["H2"]]}
    return {"complete": True, "level": level, "rows": rows, "power": powers(n), "power_fresh": fresh,
            "blocks": blocks(sc, earlier_root)}


def blocks(fresh: dict, earlier_root: str | Path = EARLIER_ROOT) -> dict | None:
    """The two blocks of seeds apart, never pooled: seeds 0-19 (from earlier_root/runs/), the block in which the
    difference under test was picked out among many intervals, so that its estimates lean its way, against the
    fresh seeds 20-59, whose are the unbiased ones. Per arm: Experiment 3 solved and the mean rate in each block,
    and how well the blocks agree (Fisher's exact p; the permutation p of the rates). None where seeds 0-19 are
    not all there."""
    old = scores(earlier_root, EARLIER_SEEDS)
    if any(len(v) < len(EARLIER_SEEDS) for v in old.values()):
        return None
    out = {"n": (len(EARLIER_SEEDS), len(SEEDS))}
    for arm in ARMS:
        e, f = (np.array([v[arm][s] for s in sorted(v[arm])]) for v in (old, fresh))
        (ke, ne), (kf, nf) = (int(e[:, 0].sum()), len(e)), (int(f[:, 0].sum()), len(f))
        out[arm] = {"H1": (f"{ke}/{ne}", f"{kf}/{nf}", fisher_exact(ke, ne, kf, nf)),
                    "H2": (f"{e[:, 1].mean():.3f}", f"{f[:, 1].mean():.3f}", permutation_p(e[:, 1], f[:, 1]))}
    return out


def waiting(ins: str, verb: str = "tested") -> str:
    """What a plan's report says before every planned run is in (`ins`: how many are, e.g. "3/20")."""
    return f"Waiting for the planned runs ({ins} exported); nothing is {verb} before all are in."


def markdown(root: str | Path = ROOT, earlier_root: str | Path = EARLIER_ROOT) -> str:
    res = analyse(root, earlier_root)
    if not res["complete"]:
        ins = ", ".join(f"{arm} {n}/{res['of']}" for arm, n in res["in"].items())
        return waiting(ins)
    lines = [f"| hypothesis | measure | PRCG(4,20) | RCG best-of-4 | difference [{100 * res['level']:.1f}%] | p | "
             "p (Holm) | called |", "|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(f"| {r['hypothesis']} | {r['measure']} | {r['a_value']} | {r['b_value']} | {r['diff']:+.3f} "
                     f"[{r['ci_low']:+.3f}, {r['ci_high']:+.3f}] | {r['p']:.4f} | {r['p_holm']:.4f} | {r['called']} |")
    for h, at in res["power"].items():
        lines.append(f"\nPower of {h} at alpha {ALPHA / len(FAMILY)} (Holm's first step), {len(SEEDS)} seeds a side: "
                     + "; ".join(f"{p:.2f} at {e}" for e, p in at) + ".")
    fresh = res["power_fresh"]
    lines.append(f"\nPower of H2 at the fresh seeds' own spread (per-run sds {fresh['sds'][0]:.3f} and "
                 f"{fresh['sds'][1]:.3f}, not the plan's {H2_SDS[0]} and {H2_SDS[1]}): "
                 + "; ".join(f"{p:.2f} at {e}" for e, p in fresh["H2"]) + ".")
    bl = res["blocks"]
    if bl is not None:
        (ne, nf), (lo_e, hi_e), (lo_f, hi_f) = bl["n"], EARLIER_SEEDS[::len(EARLIER_SEEDS) - 1], SEEDS[::len(SEEDS) - 1]
        lines.append(f"\nThe blocks of seeds apart, never pooled: seeds {lo_e}-{hi_e} ({ne} a side) are the block in "
                     "which this difference was picked out among many intervals, so their estimates lean its way; "
                     f"seeds {lo_f}-{hi_f} ({nf} a side, the table above) give the unbiased estimates.")
        for arm in ARMS:
            (e1, f1, p1), (e2, f2, p2) = bl[arm]["H1"], bl[arm]["H2"]
            lines.append(f"- {arm}: exp {H1_EXP} seeds solved {e1} (seeds {lo_e}-{hi_e}) against {f1} (seeds "
                         f"{lo_f}-{hi_f}), Fisher p {p1:.3f}; mean success, exps 5,6 {e2} against {f2}, "
                         f"permutation p {p2:.3f}")
    return "\n".join(lines)


def command_line(argv, prog: str, description: str, names, root, import_fn, report_fn, what: str) -> None:
    """A plan's command line: `import PINNED_RESULTS PINNED_RUNS` (copy and stamp the plan's exports not yet
    imported) or `report` (its tables, or how many runs are in). Shared by this plan and experiments/claims.py."""
    ap = argparse.ArgumentParser(prog=prog, description=description)
    sub = ap.add_subparsers(dest="command", required=True)
    i = sub.add_parser("import", help="copy a pinned worktree's exports of the plan's runs and stamp their start")
    i.add_argument("pinned_results", help="the worktree's results/ (its runs/NAME/ exports)")
    i.add_argument("pinned_runs", help="the worktree's run folders (runs/full)")
    sub.add_parser("report", help=f"{what}, or how many runs are in")
    args = ap.parse_args(argv)
    if args.command == "import":
        for name in names:
            src = Path(args.pinned_results) / "runs" / name
            if (src / "summary.json").exists() and not (Path(root) / "runs" / name).exists():
                print(f"imported {import_fn(src, Path(args.pinned_runs) / name)}")
        return
    print(report_fn())


def plan_commit_date(repo: str | Path, heading: str) -> datetime.datetime:
    """When the commit that first added `heading` to docs/design.md was made: the time a plan was fixed."""
    import subprocess

    out = subprocess.run(["git", "-C", str(repo), "log", "--reverse", "--format=%cI", "-S", heading, "--",
                          "docs/design.md"], capture_output=True, text=True, check=True).stdout.split()
    if not out:
        raise ValueError(f"no commit adds {heading!r} to docs/design.md")
    return datetime.datetime.fromisoformat(out[0])


def main(argv=None) -> None:
    command_line(argv, "python -m prcg_minimal.experiments.confirm", __doc__.split("\n")[0], planned_names(), ROOT,
                 import_run, markdown, "the confirmatory table")


if __name__ == "__main__":
    main()
