"""The fidelities' agreement on the reported policies' own test episodes: the same starts and cubes played in
kinematic and physics fidelity, outcome by outcome. Does a kinematic success stay one in physics?

Project dependencies: prcg_minimal.evaluate; prcg_minimal.experiments.report (a run's reported-policy rows, the
runs of a figure), .csvio.

    run_agreement(final.csv)           (4,) counts of one run: both succeed, kinematic only, physics only, both fail
    fidelity_agreement_onpolicy(root)  per task and method, summed over runs, with 95% intervals over runs:
                                       results/fidelity_agreement_onpolicy.csv
    markdown_fidelity(root)            that table for the notebooks and docs/results.md

The run is the unit here too: agreement and kept are ratios of sums over runs, and their intervals resample runs,
not episodes (the episodes of one policy are not independent draws of the method).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from prcg_minimal import evaluate
from prcg_minimal.experiments import csvio, report

AGREEMENT_KEYS = ("both_success", "kin_only", "phys_only", "both_fail")


def _outcomes(row: dict, e: int, path: Path) -> str:
    """A row's out{e} as a checked string of '0'/'1' (n{e} long where the row says n{e})."""
    out = row.get(f"out{e}") or ""
    if set(out) - {"0", "1"}:
        raise ValueError(f"{path}: out{e} must hold only '0' and '1'; got {out[:20]!r}")
    if len(out) != report.episodes_of(row, e):
        raise ValueError(f"{path}: out{e} holds {len(out)} outcomes but n{e} = {row[f'n{e}']}")
    return out


def run_agreement(final_csv) -> np.ndarray | None:
    """(4,) counts both_success, kin_only, phys_only, both_fail of one run's reported policy over its test
    episodes in both fidelities (physics episode i is kinematic episode i; physics runs the first n of them).
    None where the run has no physics rows (the point task, or an export with physics_episodes=0)."""
    path = Path(final_csv)
    kin, phys = report.reported_row(path, "kinematic"), report.reported_row(path, "physics")
    if kin is None or phys is None:
        return None
    if kin["policy"] != phys["policy"]:
        raise ValueError(f"{path}: the reported policy differs between fidelities ({kin['policy']!r} kinematic, "
                         f"{phys['policy']!r} physics)")
    counts = np.zeros(4, dtype=int)
    for e in evaluate.EXPERIMENTS:
        k, p = _outcomes(kin, e, path), _outcomes(phys, e, path)
        if len(k) < len(p):
            raise ValueError(f"{path}: exp{e} has {len(p)} physics outcomes but only {len(k)} kinematic ones")
        k = np.array([c == "1" for c in k[:len(p)]], dtype=bool)
        p = np.array([c == "1" for c in p], dtype=bool)
        counts += [(k & p).sum(), (k & ~p).sum(), (~k & p).sum(), (~k & ~p).sum()]
    return counts


def _ratio_ci(num, den, n_boot: int = 2000, rng: np.random.Generator | None = None) -> tuple[float, float]:
    """95% interval of sum(num) / sum(den) with the runs resampled (the run is the unit, not the episode)."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    rng = rng if rng is not None else np.random.default_rng(0)
    idx = rng.integers(0, len(num), size=(n_boot, len(num)))  # (n_boot, runs)
    d = den[idx].sum(1)
    r = np.divide(num[idx].sum(1), d, out=np.full(n_boot, np.nan), where=d > 0)
    if np.isnan(r).all():
        return float("nan"), float("nan")
    lo, hi = np.nanpercentile(r, [2.5, 97.5])
    return float(lo), float(hi)


def _agreement_row(task: str, method: str, counts: np.ndarray) -> dict:
    """One table row from (runs, 4) per-run counts: pooled counts, agreement and kept with run-level intervals."""
    bs, ko, po, bf = counts.sum(0)
    eps, kin_wins = int(counts.sum()), int(bs + ko)
    a_lo, a_hi = _ratio_ci(counts[:, 0] + counts[:, 3], counts.sum(1))
    k_lo, k_hi = _ratio_ci(counts[:, 0] + counts[:, 2], counts[:, 0] + counts[:, 1])
    return {"task": task, "method": method, "runs": len(counts), "episodes": eps,
            **dict(zip(AGREEMENT_KEYS, map(int, (bs, ko, po, bf)))),
            "agreement": (bs + bf) / eps if eps else float("nan"), "agreement_ci_low": a_lo, "agreement_ci_high": a_hi,
            "kept": (bs + po) / kin_wins if kin_wins else float("nan"), "kept_ci_low": k_lo, "kept_ci_high": k_hi}


def fidelity_agreement_onpolicy(results_root="results", figures=("learning_curves",)) -> list[dict]:
    """Agreement of the kinematic and physics outcomes of the reported policies' test episodes, episode by episode,
    for every exported run of the figures' methods (at the figures' iterations, tiny runs left out) that has
    physics rows with outcome strings. Summed over runs per (task, method), plus a row per task with method "all";
    kept = physics successes / kinematic successes over the same episodes. Writes
    results_root/fidelity_agreement_onpolicy.csv (when there is a row); returns the rows."""
    root, per = Path(results_root), {}  # (task, label) -> [(order, counts (4,))]
    for order, sp, s in report.figure_runs(root, figures):
        counts = run_agreement(sp.parent / "final.csv")
        if counts is not None:
            per.setdefault((s["task"], s["label"]), []).append((order, counts))
    rows = []
    for task in sorted({t for t, _ in per}):
        labels = sorted((lab for t, lab in per if t == task), key=lambda lab: per[(task, lab)][0][0])
        for lab in labels:
            rows.append(_agreement_row(task, lab, np.array([c for _, c in per[(task, lab)]])))
        rows.append(_agreement_row(task, "all", np.array([c for lab in labels for _, c in per[(task, lab)]])))
    if rows:
        csvio.write_rows(root / "fidelity_agreement_onpolicy.csv", rows)
    return rows


def markdown_fidelity(results_root="results") -> str:
    """A markdown table of results/fidelity_agreement_onpolicy.csv: per task and method, the reported policies' test
    episodes in both fidelities (the counts, agreement, and kept = physics / kinematic successes, each with a 95%
    interval over runs)."""
    path = Path(results_root) / "fidelity_agreement_onpolicy.csv"
    if not path.exists():
        return "(no on-policy fidelity agreement yet: it needs exported runs with physics outcomes)"
    iv = lambda r, k: (f"{float(r[k]):.2f} [{float(r[k + '_ci_low']):.2f}, {float(r[k + '_ci_high']):.2f}]"  # noqa: E731
                       if r[k] not in ("", "nan") else "-")
    lines = ["| task | method | runs | episodes | both succeed | kinematic only | physics only | both fail | "
             "agreement [95% CI] | kept [95% CI] |", "|" + "---|" * 10]
    for r in csvio.read_csv(path):
        lines.append(f"| {r['task']} | {r['method']} | {r['runs']} | {r['episodes']} | "
                     + " | ".join(r[k] for k in AGREEMENT_KEYS) + f" | {iv(r, 'agreement')} | {iv(r, 'kept')} |")
    return "\n".join(lines)
