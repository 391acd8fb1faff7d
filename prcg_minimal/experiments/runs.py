"""One run: train it into a run folder, load it back, and judge its policies on the six experiments.

Project dependencies: prcg_minimal.swap, .workers, .baselines, .evaluate, .rcg, .ppo;
prcg_minimal.experiments.registry, .checkpoints, .provenance, .csvio, .policy_file (its fold, for the numpy policies
every evaluation uses, and its combine: the ensemble's mean, written once for live runs and policy files).

    train_run(task, method, out, seed, ...)      the CLI's `train`; reproduce.train for the figures' runs
    load_run(run) -> Loaded                      a run folder's run.json, checkpoint and agents
    policies(method, agents, exchange)           {name: numpy policy}: each model, and "ens" / "global"
    reported_policy(method, names, selection)    the one policy a method is judged by (registry.Method.reported)
    evaluate_run(run, n_episodes, fidelity)      every final policy on Experiments 1-6, outcome by outcome

train_run trains through swap.train, the one path; workers > 1 places the learners in worker processes.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from prcg_minimal import baselines, evaluate, ppo, swap, workers
from prcg_minimal.experiments import checkpoints, csvio, policy_file, provenance, registry


def folded_mean(actor: ppo.Actor):
    """ppo.numpy_policy with its layers folded as the policy file folds them (policy_file.fold, float32 products):
    a (tanh, identity) actor acts through two layers instead of three, the same function up to float rounding."""
    return ppo.numpy_policy(actor, policy_file.fold(*ppo.actor_layers(actor), np.float32))


def policies(method: str, agents: list, exchange=None) -> dict:
    """The policies a method is judged by, as numpy callables (folded_mean): each model "0".."m-1", plus the
    ensemble's combined "ens" or ARCG's global model "global" (registry.Method.reported)."""
    out = {str(n): folded_mean(a.actor) for n, a in enumerate(agents)}
    kind = registry.method(method).reported
    if kind == "ensemble":
        out[registry.REPORTED_NAME[kind]] = policy_file.combine(list(out.values()))
    elif kind == "global":
        out[registry.REPORTED_NAME[kind]] = folded_mean(exchange.global_agent(agents[0]).actor)
    return out


def needs_selection(method: str, names: list) -> bool:
    """Whether the method's reported policy is a best-of-m choice that only selection episodes can make."""
    return registry.method(method).reported == "best" and len(names) > 1


def reported_policy(method: str, names: list, selection: list | None) -> str:
    """The one policy a method is reported by: the ensemble's combined policy, ARCG's global model, the single
    model, or else the best of the m models on the selection episodes (PRCG Sec. 4.2; ties: the lowest index)."""
    kind = registry.method(method).reported
    if kind != "best":
        return registry.REPORTED_NAME[kind]
    if len(names) == 1:
        return names[0]
    if selection is None:
        raise ValueError(f"reported_policy: {method} reports the best of its {len(names)} models, which needs "
                         "their selection scores (evaluate.select_best)")
    return names[int(np.argmax(selection))]


def choose(method: str, pols: dict, env, n_episodes: int) -> tuple[str, list | None]:
    """The reported policy's name among pols {name: policy} and, where a best-of-m choice is made, every model's
    selection score (n_episodes per level on the selection episodes, never a test episode); else None. env is
    used only where that choice is made (None will do for a single model)."""
    names, sel = list(pols), None
    if needs_selection(method, names):
        _, sel = evaluate.select_best([pols[n] for n in names], env, n_episodes)
    return reported_policy(method, names, sel), sel


def make_evaluate_fn(method: str, env_fn, n_episodes: int, exchange=None):
    """An evaluation hook: success rate of every policy on Experiments 1-6 (test episodes) -> columns
    exp{e}_{policy}; where a best-of-m choice is needed, each model's success on the selection episodes (n_episodes
    per level; they share no episode with the test set) -> sel_{policy}; the reported policy's rates -> exp{e}_rep,
    its name -> chosen. The curves of the figures use exp{e}_rep: the max over models on the test set itself
    would favour large m (the max of m noisy rates) and would let the test episodes pick the model."""
    env = env_fn()

    def fn(learners) -> dict:
        row = {}
        pols = policies(method, [ln.agent for ln in learners], exchange)
        for name, pol in pols.items():
            for e, rate in evaluate.evaluate_policy(pol, env, n_episodes).items():
                row[f"exp{e}_{name}"] = rate
        chosen, sel = choose(method, pols, env, n_episodes)
        if sel is not None:
            row.update({f"sel_{n}": s for n, s in zip(pols, sel)})
        row["chosen"] = chosen
        row.update({f"exp{e}_rep": row[f"exp{e}_{chosen}"] for e in evaluate.EXPERIMENTS})
        return row
    return fn


def train_run(task: str, method: str, out: str | Path, seed: int = 0, m: int | None = None, K: int | None = None,
              iterations: int | None = None, fidelity: str = "kinematic", resume: bool = False,
              eval_every: int = 10, eval_episodes: int = 10, checkpoint_every: int = 25, tiny: bool = False,
              stop_after: int | None = None, verbose: bool = True, bootstrap_truncation: bool = False,
              n_workers: int = 1, rcg_overrides: dict | None = None):
    """Train `method` on `task` into the run folder `out`. Returns (history, learners, exchange).

    bootstrap_truncation=False (default) makes T_max the task's horizon, as PRCG defines R (Sec. 5.1) and as
    Baselines ppo1 treated time limits; with True the critic bootstraps V(s_T) at the time limit, and on the
    kinematic grasp its lambda-returns then stood far above the actual success (docs/design.md, section 3).
    n_workers: processes holding the m learners (workers.team; a divisor of m, 1 for -ci and ARCG).
    rcg_overrides: RCGConfig fields set over the task's (e.g. {"start_lam": 0.0, "r_min": 0.1, "r_max": 0.9});
    config.json and the checkpoint record the result.
    The folder gets run.json (task, method, fidelity and provenance.py's record), config.json, progress.csv and
    checkpoint.pt (checkpoints.RunFolder).
    """
    iterations = iterations or registry.PAPER_ITERATIONS.get(task, 100)
    cfg = registry.method_config(method, m, K, iterations)
    rcg_cfg = replace(registry.rcg_config(task, tiny), **(rcg_overrides or {}))
    ppo_cfg = registry.ppo_config(task, tiny, bootstrap_truncation)
    env_fn = registry.env_fn_for(task, fidelity)
    exchange = baselines.AsyncExchange(cfg.K) if registry.method(method).reported == "global" else None
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    probe = env_fn()
    info = {"task": task, "method": method, "fidelity": fidelity, "tiny": tiny, "eval_episodes": eval_episodes,
            "env": provenance.env_record(probe)}
    probe.close()
    hooks = checkpoints.RunFolder(out, cfg, checkpoints.run_meta(cfg, rcg_cfg, ppo_cfg, seed, n_workers), resume=resume,
                                  evaluate_fn=make_evaluate_fn(method, env_fn, eval_episodes, exchange),
                                  eval_every=eval_every, checkpoint_every=checkpoint_every, stop_after=stop_after,
                                  verbose=verbose, run_info=info)
    hist, learners = swap.train(cfg, env_fn, seed, rcg_cfg, ppo_cfg, hooks=hooks, exchange=exchange,
                                  make_team=workers.team(n_workers))
    return hist, learners, exchange


@dataclass
class Loaded:
    """A run folder read back: run.json, the checkpoint, an env of the asked fidelity, the final agents and (ARCG)
    the exchange holding the global model."""

    info: dict
    checkpoint: dict
    env: object
    agents: list
    exchange: object = None


def load_run(run: str | Path, fidelity: str | None = None) -> Loaded:
    """Load a run folder's final agents from its checkpoint.pt (fidelity None: the run's)."""
    run = Path(run)
    if not (run / "checkpoint.pt").exists():
        raise FileNotFoundError(f"evaluate: no checkpoint.pt in {run}")
    info = json.loads((run / "run.json").read_text())
    ck = checkpoints.load_checkpoint(run / "checkpoint.pt")
    meta = ck["meta"]
    ppo_cfg = ppo.PPOConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in meta["ppo"].items()})
    env = registry.env_fn_for(info["task"], fidelity or info["fidelity"])()
    agents = []
    for sd in ck["learners"]:
        a = ppo.make_agent(env.observation_space.shape[0], env.action_space.shape[0], ppo_cfg,
                           torch.Generator().manual_seed(0))
        a.load_state_dict(sd["agent"])
        agents.append(a)
    exchange = None
    if registry.method(info["method"]).reported == "global":
        exchange = baselines.AsyncExchange(meta["prcg"]["K"])
        exchange.load_state_dict(ck["exchange"])
    return Loaded(info, ck, env, agents, exchange)


def selection_scores(method: str, task: str, fidelity: str, pols: dict, n_episodes: int) -> dict:
    """{model: success on the selection episodes} where the method reports a best-of-m choice, else {}."""
    if not needs_selection(method, list(pols)):
        return {}
    env = registry.env_fn_for(task, fidelity)()
    try:
        _, sel = evaluate.select_best(list(pols.values()), env, n_episodes)
    finally:
        env.close()
    return dict(zip(pols, sel))


def evaluate_run(run: str | Path, n_episodes: int = 100, fidelity: str | None = None, verbose: bool = True,
                 only: str | None = None, reported: str | None = None, selection: dict | None = None,
                 write: bool = True, select_episodes: int = evaluate.SELECT_EPISODES) -> list:
    """Evaluate every final policy of a run folder on Experiments 1-6 (test episodes) in one fidelity. Returns one
    row per policy: success rate exp{e}, episodes n{e} and outcomes out{e} ('0'/'1' per test episode, in order:
    episode i is the same start and object pose in both fidelities), its selection score, and whether it is the
    reported policy (`reported_policy`: best of m on the selection episodes, which share none with the test set,
    scored in the run's training fidelity; or the ensemble / ARCG global policy). reported and selection given
    (e.g. from the kinematic evaluation) skip the selection; select_episodes: selection episodes per level
    (evaluate.SELECT_EPISODES, whatever n_episodes is: the export, `evaluate` and `render` choose alike).
    only: evaluate just this policy.
    Writes evaluation_{fidelity}.csv in the run folder when write is True."""
    run = Path(run)
    ld = load_run(run)
    ld.env.close()
    pols = policies(ld.info["method"], ld.agents, ld.exchange)
    fidelity = fidelity or ld.info["fidelity"]
    if only is not None and only not in pols:
        raise ValueError(f"evaluate: policy must be one of {list(pols)}; got {only!r}")
    if selection is None:
        selection = {} if only is not None else selection_scores(ld.info["method"], ld.info["task"],
                                                                 ld.info["fidelity"], pols,
                                                                 select_episodes)
    if reported is None:
        reported = only or reported_policy(ld.info["method"], list(pols),
                                           [selection[n] for n in pols] if selection else None)
    if only is not None:
        pols = {only: pols[only]}
    env = registry.env_fn_for(ld.info["task"], fidelity)()
    rows = []
    for name, pol in pols.items():
        outs = {e: evaluate.experiment_outcomes(pol, env, e, n_episodes) for e in evaluate.EXPERIMENTS}
        rows.append({"task": ld.info["task"], "method": ld.info["method"], "seed": ld.checkpoint["meta"]["seed"],
                     "iteration": ld.checkpoint["iteration"], "fidelity": fidelity, "policy": name,
                     "selected": name == reported, "selection_score": selection.get(name, float("nan")),
                     "episodes": n_episodes, **{f"exp{e}": float(o.mean()) for e, o in outs.items()},
                     **{f"n{e}": len(o) for e, o in outs.items()},
                     **{f"out{e}": "".join("1" if x else "0" for x in o) for e, o in outs.items()}})
        if verbose:
            mark = "  <- reported" if name == reported else ""
            print(f"{fidelity:9s} policy {name:6s} selection {selection.get(name, float('nan')):.2f} "
                  + " ".join(f"exp{e} {rows[-1][f'exp{e}']:.2f}" for e in evaluate.EXPERIMENTS) + mark, flush=True)
    if write:
        csvio.write_rows(run / f"evaluation_{fidelity}.csv", rows)
    env.close()
    return rows


def success_columns(history: list, policy: str = "rep") -> dict:
    """{experiment: (iterations, success rates)} of one policy from a history's exp{e}_{policy} columns: 'rep'
    (the reported policy, chosen on the selection set at each evaluation), or one model ('0', 'ens', ...)."""
    out = {}
    for e in evaluate.EXPERIMENTS:
        rows = [r for r in history if r.get(f"exp{e}_{policy}") not in ("", None)]
        out[e] = (np.array([int(r["iteration"]) for r in rows]), np.array([float(r[f"exp{e}_{policy}"]) for r in rows]))
    return out


def start_positions(task: str, starts) -> np.ndarray:
    """Where each start puts the gripper (KUKA: the tool point by forward kinematics, (N, 3)) or the point
    (point task and maze: (N, 2)): the coordinates of the paper's "learned initial positions" figures."""
    s = np.asarray(starts, dtype=np.float64)
    if task in registry.PLANAR:
        return s[:, :2]
    from envs.kuka_envs import KukaEnv

    return np.array([KukaEnv._geom(q[:7])[2] for q in s]).reshape(-1, 3)


def target_position(task: str) -> np.ndarray:
    """The target the figures mark: the goal centre (point) or the goal pose's tool point (KUKA)."""
    env = registry.env_fn_for(task)()
    try:
        return start_positions(task, env.unwrapped.goal_starts()[:1])[0]
    finally:
        env.close()
