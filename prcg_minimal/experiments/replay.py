"""Replaying a run's final policies: the six test experiments, or one rendered episode as a GIF.

Project dependencies: prcg_minimal.experiments.policy_file; prcg_minimal.evaluate and prcg_minimal.experiments.runs,
.registry and .csvio, imported inside the functions (they bring torch, gymnasium and the envs); Pillow (installed
with matplotlib) for the GIF.

A run folder's policies come from its checkpoint.pt while the machine that trained it still has one, else from
its policies.npz (policy_file.save; numpy only, small enough to commit):

    evaluate_run_folder(run, n_episodes, fidelity, model, out)              CLI `evaluate`
        checkpoint.pt  -> runs.evaluate_run: unchanged (selection set, evaluation_<fidelity>.csv in the run)
        policies.npz   -> evaluate_policies: every policy of the file (or just `model`) on Experiments 1-6
                          with evaluate.evaluate_policy; one printed line per policy; a CSV only to `out`
    render_episode(run, model, experiment, fidelity, out)                   CLI `render`
        the first test episode of Experiment E: the start and reset seed of evaluate.run_experiment's
        episode 0, so its outcome is that episode's; frames from env.render() (render_mode="rgb_array");
        model None: the reported policy (from a checkpoint: chosen on the selection episodes, as the export does)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from prcg_minimal import evaluate
from prcg_minimal.experiments import policy_file

POLICY_FILE = "policies.npz"


def _reported(meta: dict):
    """The reported policy's name in a policy file's or a checkpoint's meta."""
    return meta.get("reported")


def _pick(policies: dict, model: str | None) -> dict:
    if model is None:
        return policies
    if model not in policies:
        raise ValueError(f"model must be one of {list(policies)}; got {model!r}")
    return {model: policies[model]}


SELECT_EPISODES = evaluate.SELECT_EPISODES  # per level, for a best-of-m choice: the one rule (evaluate.py)


def _policies_of(run: Path, command: str, fidelity: str | None, n_select: int = SELECT_EPISODES) -> tuple[dict, dict]:
    """({name: policy}, meta) of a run folder: from checkpoint.pt if present, else from policies.npz. From a
    checkpoint, meta["reported"] is the policy the method is reported by; where that is a best-of-m choice it is
    made here on n_select selection episodes per level (as the export makes it), and meta["selection"] holds the
    scores."""
    from prcg_minimal.experiments import runs

    if (run / "checkpoint.pt").exists():
        # runs' own loader, so that a checkpoint's policies are exactly the ones evaluate_run judges
        ld = runs.load_run(run, fidelity)
        ld.env.close()
        pols = runs.policies(ld.info["method"], ld.agents, ld.exchange)
        sel = runs.selection_scores(ld.info["method"], ld.info["task"], ld.info["fidelity"], pols, n_select)
        meta = {"task": ld.info["task"], "method": ld.info["method"], "fidelity": ld.info["fidelity"],
                "seed": ld.checkpoint["meta"]["seed"], "iteration": ld.checkpoint["iteration"], "selection": sel,
                "reported": runs.reported_policy(ld.info["method"], list(pols),
                                                 [sel[n] for n in pols] if sel else None)}
        return pols, meta
    if (run / POLICY_FILE).exists():
        return policy_file.load(run / POLICY_FILE), policy_file.load_meta(run / POLICY_FILE)
    raise FileNotFoundError(f"{command}: neither checkpoint.pt nor {POLICY_FILE} in {run}")


def _task_of(meta: dict, path) -> str:
    from prcg_minimal.experiments import registry

    task = meta.get("task")
    if task not in registry.TASKS:
        raise ValueError(f"{path}: meta['task'] must be one of {sorted(registry.TASKS)}; got {task!r}")
    return task


# ---------------------------------------------------------------------------------------------------
# Evaluate
# ---------------------------------------------------------------------------------------------------
def evaluate_policies(path: str | Path, n_episodes: int = 100, fidelity: str | None = None,
                      model: str | None = None, out: str | Path | None = None, verbose: bool = True) -> list:
    """Success rates on Experiments 1-6 of every policy in a policy file (or just `model`); returns one row
    per policy. fidelity None: the file's meta['fidelity'] (else kinematic). Writes a CSV only to `out`."""
    from prcg_minimal import evaluate
    from prcg_minimal.experiments import csvio, registry

    path = Path(path)
    pols, meta = policy_file.load(path), policy_file.load_meta(path)
    pols = _pick(pols, model)
    fidelity = fidelity or meta.get("fidelity", "kinematic")
    env = registry.env_fn_for(_task_of(meta, path), fidelity)()
    rows = []
    try:
        for name, pol in pols.items():
            rates = evaluate.evaluate_policy(pol, env, n_episodes)
            rows.append({"task": meta["task"], "method": meta.get("method", ""), "seed": meta.get("seed", ""),
                         "iteration": meta.get("iteration", ""), "fidelity": fidelity, "policy": name,
                         "reported": name == _reported(meta), "episodes": n_episodes,
                         **{f"exp{e}": r for e, r in rates.items()}})
            if verbose:
                mark = "  <- reported" if name == _reported(meta) else ""
                print(f"policy {name:6s} " + " ".join(f"exp{e} {r:.2f}" for e, r in rates.items()) + mark,
                      flush=True)
    finally:
        env.close()
    if out is not None:
        csvio.write_rows(out, rows)
        if verbose:
            print(f"wrote {out}")
    return rows


def evaluate_run_folder(run: str | Path, n_episodes: int = 100, fidelity: str | None = None,
                        model: str | None = None, out: str | Path | None = None, verbose: bool = True,
                        select_episodes: int = SELECT_EPISODES) -> list:
    """The CLI's `evaluate`: runs.evaluate_run where the folder has a checkpoint (model -> its `only`; the best of m
    chosen on select_episodes selection episodes per level, as `render` chooses it), else evaluate_policies on its
    policies.npz (whose reported policy the export chose)."""
    from prcg_minimal.experiments import runs

    run = Path(run)
    if not run.is_dir():
        raise FileNotFoundError(f"evaluate: no checkpoint.pt in {run} (no such folder)")
    if (run / "checkpoint.pt").exists():
        if out is not None:
            raise ValueError("--out applies to a run folder with only policies.npz; a checkpoint's evaluation "
                             "goes to evaluation_<fidelity>.csv in the run folder")
        return runs.evaluate_run(run, n_episodes=n_episodes, fidelity=fidelity, verbose=verbose, only=model,
                                 select_episodes=select_episodes)
    if not (run / POLICY_FILE).exists():
        raise FileNotFoundError(f"evaluate: no checkpoint.pt in {run} and no {POLICY_FILE} either")
    return evaluate_policies(run / POLICY_FILE, n_episodes, fidelity, model, out, verbose)


# ---------------------------------------------------------------------------------------------------
# Render
# ---------------------------------------------------------------------------------------------------
def _gif(frames: list, path: Path, fps: float, success: bool) -> None:
    from PIL import Image

    h, w = frames[0].shape[:2]
    s = max(1, 256 // min(h, w))  # the point task's 64 x 64 view is enlarged (nearest neighbour) to 256
    bar = max(2, h // 40)
    imgs = []
    for i, f in enumerate(frames):
        f = f.copy()
        # A time bar along the bottom edge (green at the end of a success, red at the end of a failure). It
        # also keeps frames distinct: Pillow merges identical consecutive frames, and a near-still policy
        # would leave a one-frame GIF.
        end = i == len(frames) - 1
        f[h - bar:, :round(w * (i + 1) / len(frames))] = ((40, 180, 60) if success else (220, 30, 30)) if end \
            else (0, 0, 0)
        imgs.append(Image.fromarray(f).resize((w * s, h * s), Image.NEAREST))
    ms = round(1000 / fps)
    imgs[0].save(path, format="GIF", save_all=True, append_images=imgs[1:], loop=0,
                 duration=[ms] * (len(imgs) - 1) + [max(ms, 1000)])  # hold the last frame a second


def render_episode(run: str | Path, model: str | None = None, experiment: int = 1, fidelity: str | None = None,
                   out: str | Path | None = None, verbose: bool = True, select_episodes: int = SELECT_EPISODES) -> dict:
    """Render the first test episode of `experiment` (1..6) by `model` (default: the run's reported policy, chosen
    from a checkpoint on select_episodes selection episodes per level, as `evaluate` chooses it) into a GIF at
    `out` (default: RUNNAME_MODEL_expE.gif in the current folder). Returns
    {path, policy, experiment, fidelity, steps, frames, success}."""
    import gymnasium as gym

    from prcg_minimal import evaluate
    from prcg_minimal.experiments import registry

    if experiment not in evaluate.EXPERIMENTS:
        raise ValueError(f"experiment must be in 1..6; got {experiment!r}")
    run = Path(run)
    if not run.is_dir():
        raise FileNotFoundError(f"render: no such run folder {run}")
    pols, meta = _policies_of(run, "render", fidelity, select_episodes)
    task = _task_of(meta, run)
    if model is None:
        model = _reported(meta) if _reported(meta) in pols else (next(iter(pols)) if len(pols) == 1 else None)
        if model is None:
            raise ValueError(f"render: {run} does not name its reported policy; pass --model (one of {list(pols)})")
    pol = _pick(pols, model)[model]
    fidelity = fidelity or meta.get("fidelity", "kinematic")
    out = Path(out) if out is not None else Path(f"{run.resolve().name}_{model}_exp{experiment}.gif")
    if out.suffix != ".gif":
        raise ValueError(f"out must end with .gif; got {str(out)!r}")
    registry.env_fn_for(task, fidelity)  # validates task and fidelity with the registry's messages
    # gym.make's render_mode is the only way in; env_fn_for does not pass it, so its kwargs are rebuilt here
    env = gym.make(registry.TASKS[task], render_mode="rgb_array",
                   **({} if task == "point" else {"fidelity": fidelity}))
    try:
        # Trap: the start and the reset seed must be evaluate.run_experiment's for episode 0, or the GIF shows
        # an episode that the reported success rates never contained.
        level, variable = evaluate.EXPERIMENTS[experiment]
        seed = evaluate.TEST_SEED + 1000 * experiment
        start = env.unwrapped.eval_start(level, variable, np.random.default_rng(seed))
        obs, info = env.reset(seed=seed, options={"start": start, "keep_object": True})
        low, high = env.action_space.low, env.action_space.high
        frames, done, steps = [env.render()], False, 0
        while not done:
            obs, _, term, trunc, info = env.step(np.clip(pol(np.asarray(obs, np.float32)), low, high))
            frames.append(env.render())
            done, steps = term or trunc, steps + 1
        success = bool(info.get("is_success", False))
        fps = env.metadata.get("render_fps", 10)
    finally:
        env.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    _gif(frames, out, fps, success)
    res = {"path": str(out), "policy": model, "reported": model == _reported(meta), "experiment": experiment,
           "fidelity": fidelity, "steps": steps, "frames": len(frames), "success": success}
    if verbose:
        which = "the reported policy" + (" (best on the selection episodes)" if meta.get("selection") else "")
        print(f"wrote {out}: policy {model}{' = ' + which if res['reported'] else ''}, Experiment {experiment}, "
              f"{task} ({fidelity}), {steps} steps, "
              f"{'success' if success else 'failure'}")
    return res

