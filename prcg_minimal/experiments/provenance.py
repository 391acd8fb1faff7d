"""Where a run came from: the code commit, the package versions and the task's settings, recorded at training
and copied into every export, so that a table never pools runs trained under different settings.

Project dependencies: none (git is asked through subprocess; a task is read through the env object it is given).

    record at training    run.json["code"]: [{commit, dirty, iteration}] one entry per start or resume at another
                          commit; run.json["versions"]: python, torch, numpy, gymnasium, pybullet;
                          run.json["env"]: the task's env id, class, KukaConfig and success-predicate tolerances
    copy at export        results/runs/NAME/provenance.json: source "recorded", the three configs of the
                          checkpoint (PRCGConfig, RCGConfig, PPOConfig), the seed and the code path, the env
                          record, the training commits and versions, the export commit. A run exported before
                          this was recorded carries source "export-commit": the settings its export commit's code
                          defines, training commit unknown; configs None where even those are unknown (never
                          pooled)
    check at aggregation  pool_key(prov): everything that must agree between two runs of one method (all of the
                          above but the seed, the commits, the versions and the code path); check_poolable refuses
                          a group whose keys differ, with one line naming the runs

The code path is left out of the key on purpose: runs trained by earlier commits recorded the fast path they
took ("lockstep+stacked"; the pinned commit reproduces them), new runs record "lanes", and the two draw the same
distributions (docs/design.md, "One path"). Commits are left out too: a code change that alters what a run computes
changes its numbers, which a commit hash cannot tell from a change that does not; the queues of one table train from
one pinned commit instead (docs/design.md, "Provenance").
"""
from __future__ import annotations

import dataclasses
import json
import platform
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = ("torch", "numpy", "gymnasium", "pybullet")
FILE = "provenance.json"


def code_version(root: str | Path | None = None) -> dict:
    """{"commit": HEAD's hash or None outside a git checkout, "dirty": whether tracked code files differ from it}."""
    root = Path(root) if root is not None else Path(__file__).resolve().parent.parent

    def git(*args) -> str | None:
        try:
            res = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return res.stdout.strip() if res.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no", "--", "prcg_minimal", "envs") if commit else None
    return {"commit": commit, "dirty": bool(status)}


def package_versions() -> dict:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def plain(value):
    """JSON's types (tuples -> lists, numpy scalars and arrays -> numbers and lists)."""
    return json.loads(json.dumps(value, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v)))


def env_record(env) -> dict:
    """The settings of a task that decide what a run learns: env id, class, its config dataclass (fidelity,
    substeps, perturbation, ...) and its success-predicate tolerances (KUKA tasks: the class's TOL)."""
    base = env.unwrapped
    cfg = getattr(base, "cfg", None)
    spec = getattr(env, "spec", None)
    return plain({"id": spec.id if spec is not None else None,
                   "max_episode_steps": spec.max_episode_steps if spec is not None else None,
                   "class": type(base).__name__,
                   "config": dataclasses.asdict(cfg) if dataclasses.is_dataclass(cfg) else None,
                   "tolerances": dict(getattr(type(base), "TOL", {}) or {})})


def training_record(previous: dict | None, iteration: int, root=None) -> dict:
    """run.json's "code" and "versions" after a start (previous None) or a resume from `iteration`: a resume at
    another commit, or with uncommitted code, appends an entry, so a run trained across code versions says so."""
    now = {**code_version(root), "iteration": int(iteration)}
    code = list(previous.get("code", [])) if previous else []
    if not code or (code[-1]["commit"], code[-1]["dirty"]) != (now["commit"], now["dirty"]):
        code.append(now)
    return {"code": code, "versions": package_versions()}


def export_record(meta: dict, run_info: dict, root=None) -> dict:
    """provenance.json of an export: the checkpoint's meta (configs, seed, path) and the run folder's run.json."""
    return plain({"source": "recorded", "configs": {k: meta[k] for k in ("prcg", "rcg", "ppo")}, "seed": meta["seed"],
                   "path": meta.get("path"), "task": run_info.get("task"), "method": run_info.get("method"),
                   "fidelity": run_info.get("fidelity"), "tiny": run_info.get("tiny"),
                   "eval_episodes": run_info.get("eval_episodes"), "env": run_info.get("env"),
                   "trained_at": run_info.get("code"), "versions": run_info.get("versions"),
                   "exported_at": code_version(root)})


def pool_key(prov: dict) -> str:
    """What two runs of one method must share to be pooled: configs, task settings and fidelity, and where the
    settings come from (recorded at training, or only known from the export commit: a run of the second kind
    need not reproduce at the commit that defines them, so the two kinds are not mixed); not the seed."""
    configs = json.loads(json.dumps(prov["configs"]))
    return json.dumps({"source": prov.get("source"), "configs": configs, "task": prov.get("task"),
                       "method": prov.get("method"),
                       "fidelity": prov.get("fidelity"), "tiny": prov.get("tiny"),
                       "eval_episodes": prov.get("eval_episodes"), "env": prov.get("env")}, sort_keys=True)


def read(run_export: str | Path) -> dict | None:
    path = Path(run_export) / FILE
    return json.loads(path.read_text()) if path.exists() else None


def check_poolable(group: str, exports: list) -> None:
    """Raise ValueError (one line, naming the runs) if the exported runs of one method and task (`exports`: their
    results/runs/NAME folders) were trained under settings that differ in anything but the seed, or if any of them
    has no provenance.json."""
    exports = [Path(p) for p in exports]
    missing = [p.name for p in exports if read(p) is None]
    if missing:
        raise ValueError(f"{group}: no {FILE} in {', '.join(missing)}: a run's settings must be recorded to be "
                         "pooled")
    unknown = [p.name for p in exports if read(p).get("configs") is None]
    if unknown:
        raise ValueError(f"{group}: the training settings of {', '.join(unknown)} are unknown: retrain them to "
                         "pool them")
    keys: dict = {}
    for p in exports:
        keys.setdefault(pool_key(read(p)), []).append(p.name)
    if len(keys) > 1:
        parts = "; ".join(", ".join(names) for names in keys.values())
        raise ValueError(f"{group}: runs trained with different settings cannot be pooled: {parts}")
