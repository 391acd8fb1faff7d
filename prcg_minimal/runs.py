"""Named tasks and methods, and the two entry points the CLI calls: train_run and evaluate_run.

Project dependencies: prcg_minimal.swap, .baselines, .evaluate, .rcg, .ppo, .provenance; envs (registration).

    task     env id                fidelity
    point    prcg/Point-v0         -
    grasp    prcg/KukaGrasp-v0     kinematic (training default) | physics
    door     prcg/KukaDoor-v0      kinematic | physics
    key      prcg/KukaKey-v0       kinematic | physics

    method     models            exchange every K iterations           label (the paper's name)
    rcg        1                 none (RCG, Florensa et al. 2017)       RCG
    prcg       m (even)          swap critics                           PRCG(m,K)
    prcg-i     m (even)          swap start pools                       PRCG(m,K)-i
    prcg-ci    m (even)          swap critics, one pool                 PRCG(m,K)-ci
    rcg-ci     m                 none, one pool                         RCG(m)-ci
    rcg-best   m (default 4)     none; reported: the best of the m on   RCG best-of-m
                                 the selection episodes (a control: PRCG's best-of-m without any swap)
    ensemble   2                 none; policy = mean of the two         Ensemble(2)
                                 actors' mean actions
    arcg       m (default 2)     A3C-style sync through a global        ARCG(m,K)
                                 model, K default 10
METHODS is the one registry of these names: the CLI's choices, swap.py's strategy, the defaults and the labels
that tables and figures print all come from it.

train_run is the plain path unless fast is given: the CLI's train and reproduce pass prcg_minimal.fast.FastPath()
(lockstep walks and rollouts, the batched update; --workers) so that the figure runs are quick.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import envs  # noqa: F401  (registers the prcg/ tasks)
from prcg_minimal import baselines, evaluate, ppo, provenance, rcg, swap

TASKS = {"point": "prcg/Point-v0", "grasp": "prcg/KukaGrasp-v0", "door": "prcg/KukaDoor-v0",
         "key": "prcg/KukaKey-v0"}


@dataclass(frozen=True)
class Method:
    """One entry of the registry: how a method name maps onto swap.PRCGConfig, and its printed label."""

    strategy: str
    """swap.STRATEGIES entry."""
    m: int | None
    """The fixed or default number of models (None: 4)."""
    K: int | None
    """The default exchange period (None: 20; unused by methods that never exchange)."""
    label: str
    """Format of the paper's name, with {m} and {K}."""
    fixed_m: bool = False
    """True where m cannot be changed (RCG: 1; the ensemble: 2)."""


METHODS = {"rcg": Method("none", 1, None, "RCG", fixed_m=True),
           "prcg": Method("critics", 4, 20, "PRCG({m},{K})"),
           "prcg-i": Method("pools", 4, 20, "PRCG({m},{K})-i"),
           "prcg-ci": Method("common-critics", 4, 20, "PRCG({m},{K})-ci"),
           "rcg-ci": Method("common-none", 4, None, "RCG({m})-ci"),
           "rcg-best": Method("none", 4, None, "RCG best-of-{m}"),
           "ensemble": Method("none", 2, None, "Ensemble(2)", fixed_m=True),
           "arcg": Method("none", 2, 10, "ARCG({m},{K})")}
PAPER_ITERATIONS = {"point": 100, "grasp": 500, "door": 200, "key": 200}


def label(method: str, m: int | None = None, K: int | None = None) -> str:
    """The paper's name of a method with m models and exchange period K: RCG, PRCG(4,20), RCG(4)-ci, ..."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}; got {method!r}")
    spec = METHODS[method]
    return spec.label.format(m=m if m is not None else spec.m, K=K if K is not None else (spec.K or 20))


def env_fn_for(task: str, fidelity: str = "kinematic"):
    if task not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}; got {task!r}")
    if fidelity not in ("kinematic", "physics"):
        raise ValueError(f"fidelity must be 'kinematic' or 'physics'; got {fidelity!r}")
    kw = {} if task == "point" else {"fidelity": fidelity}
    return lambda: gym.make(TASKS[task], **kw)


def method_config(method: str, m: int | None, K: int | None, iterations: int, **kw) -> swap.PRCGConfig:
    """The PRCGConfig a method name stands for; m and K None take the method's defaults."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}; got {method!r}")
    spec = METHODS[method]
    if spec.fixed_m and m not in (None, spec.m):
        raise ValueError(f"--m must be {spec.m} for method {method!r} (got {m}); "
                         "for RCG with several models and one pool use rcg-ci")
    m = spec.m if spec.fixed_m or m is None else m
    K = K if K is not None else (spec.K or 20)
    return swap.PRCGConfig(m=m, K=K, strategy=spec.strategy, iterations=iterations, **kw)


def _policies(method: str, agents: list, exchange) -> dict:
    """The policies a method is judged by: each model, plus the ensemble or the ARCG global model."""
    out = {str(n): a.actor.numpy_mean() for n, a in enumerate(agents)}
    if method == "ensemble":
        out["ens"] = baselines.ensemble_policy(agents)
    if method == "arcg":
        out["global"] = exchange.global_agent(agents[0]).actor.numpy_mean()
    return out


def reported_policy(method: str, names: list, selection: list | None) -> str:
    """The one policy a method is reported by: the ensemble's combined policy, ARCG's global model, the
    single RCG model, or else the best of the m models on the selection set (PRCG Sec. 4.2)."""
    if method == "ensemble":
        return "ens"
    if method == "arcg":
        return "global"
    if len(names) == 1 or selection is None:
        return names[0]
    return names[int(np.argmax(selection))]  # ties: the lowest index


def make_evaluate_fn(method: str, env_fn, n_episodes: int, exchange=None):
    """A swap.train hook: success rate of every policy on Experiments 1-6 (test episodes) -> columns
    exp{e}_{policy}; where a best-of-m choice is needed, each model's success on the selection episodes (n_episodes
    per level; they share no episode with the test set) -> sel_{policy}; the reported policy's rates -> exp{e}_rep,
    its name -> chosen. The curves of the figures use exp{e}_rep: the max over models on the test set itself
    would favour large m (the max of m noisy rates) and would let the test episodes pick the model."""
    env = env_fn()

    def fn(learners) -> dict:
        row = {}
        pols = _policies(method, [ln.agent for ln in learners], exchange)
        for name, pol in pols.items():
            for e, rate in evaluate.evaluate_policy(pol, env, n_episodes).items():
                row[f"exp{e}_{name}"] = rate
        names, sel = list(pols), None
        if method not in ("ensemble", "arcg") and len(names) > 1:
            _, sel = evaluate.select_best([pols[n] for n in names], env, n_episodes)
            row.update({f"sel_{n}": s for n, s in zip(names, sel)})
        chosen = reported_policy(method, names, sel)
        row["chosen"] = chosen
        row.update({f"exp{e}_rep": row[f"exp{e}_{chosen}"] for e in evaluate.EXPERIMENTS})
        return row
    return fn


def train_run(task: str, method: str, out: str | Path, seed: int = 0, m: int | None = None, K: int | None = None,
              iterations: int | None = None, fidelity: str = "kinematic", resume: bool = False,
              eval_every: int = 10, eval_episodes: int = 10, checkpoint_every: int = 25, tiny: bool = False,
              stop_after: int | None = None, verbose: bool = True, bootstrap_truncation: bool = False,
              fast=None):
    """Train `method` on `task` into the run folder `out`. Returns (history, learners, exchange).

    bootstrap_truncation=False (default) makes T_max the task's horizon, as PRCG defines R (Sec. 5.1) and as
    Baselines ppo1 treated time limits. With True the critic bootstraps V(s_T) at the time limit; on the
    kinematic grasp its lambda-returns then overestimated R (0.85-0.89 against 0.00-0.03 actual success
    after 20 PRCG(4,20) iterations), so the filter kept failing starts.
    fast: None (the plain path: ppo.py, rcg.py, swap.py as they read) or a prcg_minimal.fast.FastPath (the CLI's
    train and reproduce use one: lockstep, the batched update, and FastPath(workers=W) for W processes).
    """
    iterations = iterations or PAPER_ITERATIONS.get(task, 100)
    cfg = method_config(method, m, K, iterations, eval_every=eval_every, checkpoint_every=checkpoint_every)
    rcg_cfg, ppo_cfg = (rcg.RCGConfig.tiny(), ppo.PPOConfig.tiny()) if tiny else (rcg.RCGConfig(), ppo.PPOConfig())
    ppo_cfg = dataclasses.replace(ppo_cfg, bootstrap_truncation=bootstrap_truncation)
    env_fn = env_fn_for(task, fidelity)
    exchange = baselines.AsyncExchange(cfg.K) if method == "arcg" else None
    hook = make_evaluate_fn(method, env_fn, eval_episodes, exchange)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # provenance (provenance.py): the task's settings, and the commit and versions of every start or resume
    previous = json.loads((out / "run.json").read_text()) if resume and (out / "run.json").exists() else None
    probe = env_fn()
    env_rec = provenance.env_record(probe)
    probe.close()
    resumed = resume and (out / "checkpoint.pt").exists()
    first = swap.load_checkpoint(out / "checkpoint.pt")["iteration"] if resumed else 0
    (out / "run.json").write_text(json.dumps({"task": task, "method": method, "fidelity": fidelity, "tiny": tiny,
                                              "eval_episodes": eval_episodes, "env": env_rec,
                                              **provenance.training_record(previous, first)}, indent=1))
    hist, learners = swap.train(cfg, env_fn, seed, rcg_cfg, ppo_cfg, out_dir=out, resume=resume,
                                evaluate_fn=hook if eval_every else None, stop_after=stop_after,
                                verbose=verbose, return_learners=True, exchange=exchange, fast=fast)
    return hist, learners, exchange


def _load(run: Path, fidelity: str | None):
    info = json.loads((run / "run.json").read_text())
    ck = swap.load_checkpoint(run / "checkpoint.pt")
    meta = ck["meta"]
    ppo_cfg = ppo.PPOConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in meta["ppo"].items()})
    env_fn = env_fn_for(info["task"], fidelity or info["fidelity"])
    env = env_fn()
    agents = []
    for sd in ck["learners"]:
        a = ppo.make_agent(env.observation_space.shape[0], env.action_space.shape[0], ppo_cfg,
                           torch.Generator().manual_seed(0))
        a.load_state_dict(sd["agent"])
        agents.append(a)
    exchange = None
    if info["method"] == "arcg":
        exchange = baselines.AsyncExchange(meta["prcg"]["K"])
        exchange.load_state_dict(ck["exchange"])
    return info, ck, env, agents, exchange


def load_policies(run: str | Path) -> tuple[dict, dict, dict]:
    """(run.json info, checkpoint, {name: policy}) of a run folder's final models (numpy mean-action callables;
    plus the ensemble's combined policy or ARCG's global model)."""
    run = Path(run)
    if not (run / "checkpoint.pt").exists():
        raise FileNotFoundError(f"evaluate: no checkpoint.pt in {run}")
    info, ck, env, agents, exchange = _load(run, None)
    env.close()
    return info, ck, _policies(info["method"], agents, exchange)


def evaluate_run(run: str | Path, n_episodes: int = 100, fidelity: str | None = None, verbose: bool = True,
                 only: str | None = None, reported: str | None = None, selection_scores: dict | None = None,
                 write: bool = True) -> list:
    """Evaluate every final policy of a run folder on Experiments 1-6 (test episodes) in one fidelity. Returns one
    row per policy: success rate exp{e}, episodes n{e} and outcomes out{e} ('0'/'1' per test episode, in order:
    episode i is the same start and object pose in both fidelities), its selection score, and whether it is the
    reported policy (`reported_policy`: best of m on the selection episodes, which share none with the test set,
    scored in the run's training fidelity; or the ensemble / ARCG global policy). reported and selection_scores
    given (e.g. from the kinematic evaluation) skip the selection. only: evaluate just this policy.
    Writes evaluation_{fidelity}.csv in the run folder when write is True."""
    run = Path(run)
    info, ck, pols = load_policies(run)
    fidelity = fidelity or info["fidelity"]
    if only is not None:
        if only not in pols:
            raise ValueError(f"evaluate: policy must be one of {list(pols)}; got {only!r}")
        pols = {only: pols[only]}
    names = list(pols)
    if selection_scores is None:
        selection_scores = {}
        # the ensemble and ARCG are reported by their combined / global policy, a single model is its own report:
        # only a best-of-m choice needs selection episodes
        if only is None and info["method"] not in ("ensemble", "arcg") and len(names) > 1:
            sel_env = env_fn_for(info["task"], info["fidelity"])()
            _, sel = evaluate.select_best([pols[n] for n in names], sel_env, n_episodes)
            sel_env.close()
            selection_scores = dict(zip(names, sel))
    if reported is None:
        reported = only or reported_policy(info["method"], names, [selection_scores[n] for n in names]
                                                                  if selection_scores else None)
    env = env_fn_for(info["task"], fidelity)()
    rows = []
    for name in names:
        outs = {e: evaluate.experiment_outcomes(pols[name], env, e, n_episodes) for e in evaluate.EXPERIMENTS}
        rows.append({"task": info["task"], "method": info["method"], "seed": ck["meta"]["seed"],
                     "iteration": ck["iteration"], "fidelity": fidelity, "policy": name,
                     "selected": name == reported, "selection_score": selection_scores.get(name, float("nan")),
                     "episodes": n_episodes, **{f"exp{e}": float(o.mean()) for e, o in outs.items()},
                     **{f"n{e}": len(o) for e, o in outs.items()},
                     **{f"out{e}": "".join("1" if x else "0" for x in o) for e, o in outs.items()}})
        if verbose:
            mark = "  <- reported" if name == reported else ""
            print(f"{fidelity:9s} policy {name:6s} selection {selection_scores.get(name, float('nan')):.2f} "
                  + " ".join(f"exp{e} {rows[-1][f'exp{e}']:.2f}" for e in evaluate.EXPERIMENTS) + mark, flush=True)
    if write:
        evaluate.write_rows(run / f"evaluation_{fidelity}.csv", rows)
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
    (point task: (N, 2)): the coordinates of the paper's "learned initial positions" figures."""
    s = np.asarray(starts, dtype=np.float64)
    if task == "point":
        return s[:, :2]
    from envs.kuka_envs import KukaEnv

    return np.array([KukaEnv._geom(q[:7])[2] for q in s]).reshape(-1, 3)


def target_position(task: str) -> np.ndarray:
    """The target the figures mark: the goal centre (point) or the goal pose's tool point (KUKA)."""
    env = env_fn_for(task)()
    try:
        return start_positions(task, env.unwrapped.goal_starts()[:1])[0]
    finally:
        env.close()


def demo(out: str | Path = "runs/demo", iterations: int = 40, seed: int = 0, task: str = "door", fast=None) -> dict:
    """The project's main job in a few minutes: PRCG(4, 20) on the kinematic door task (it learns within tens of
    iterations), evaluated on Experiments 1-6 every 5 iterations (5 test episodes; the fixed door experiments are
    one deterministic trial); writes the learned initial positions and the learning curves as PNGs into `out`
    (besides the run folder's config.json, progress.csv and checkpoint.pt). Returns the reported policy's final
    success per experiment (the model chosen on the selection episodes, never on the test ones)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from prcg_minimal import plots

    out = Path(out)
    hist, learners, _ = train_run(task, "prcg", out, seed=seed, m=4, K=20, iterations=iterations, eval_every=5,
                                  eval_episodes=5, checkpoint_every=0, fast=fast)
    starts = np.concatenate([ln.pool.starts for ln in learners])
    found = np.concatenate([ln.pool.found for ln in learners])
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d" if task != "point" else None)
    sc = plots.plot_initial_positions(ax, start_positions(task, starts), found, f"PRCG(4,20), {task}: good starts",
                                      target=target_position(task))
    fig.colorbar(sc, ax=ax, label="iteration found", shrink=0.7)
    fig.savefig(out / "initial_positions.png", dpi=100)
    plt.close(fig)
    curves = {"reported policy": {e: (its, vals[None]) for e, (its, vals) in success_columns(hist, "rep").items()}}
    curves.update({f"model {n}": {e: (its, vals[None]) for e, (its, vals) in success_columns(hist, str(n)).items()}
                   for n in range(len(learners))})
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    plots.plot_experiment_curves(axes, curves)
    fig.suptitle(f"PRCG(4,20) on {task}: success rate on the test episodes (5 per experiment)")
    fig.tight_layout()
    fig.savefig(out / "learning_curves.png", dpi=100)
    plt.close(fig)
    final = {e: float(hist[-1][f"exp{e}_rep"]) for e in evaluate.EXPERIMENTS}
    print(f"reported policy (model {hist[-1]['chosen']}, chosen on the selection episodes): final success per "
          f"experiment {final}; good starts found: {len(starts)}")
    print(f"wrote {out}/config.json, progress.csv, checkpoint.pt, initial_positions.png, learning_curves.png")
    return final
