"""Physics vs kinematic agreement on success of the KUKA tasks (target: >= 90% per task;
docs/design.md, "Tasks and the two fidelities").

Dependencies: numpy, envs.kuka_envs; --attempts also prcg_minimal.evaluate, .policy_file, .runs.

    agreement:  N starts per task sampled around the goal by random joint motion (as SampleNearby does:
                Gaussian joint steps from the goal starts, a move that would collide is rejected), the same
                attempt run in both fidelities from each start; prints the confusion matrix and agreement
    episodes:   the same action sequences (back towards the goal) run as whole episodes in both fidelities
                from the same starts: do the rewards agree? (a policy trained kinematic, evaluated in physics)
    calibrate:  fits the kinematic success predicate's tolerances (env.TOL) to physics outcomes on a
                separate sample (seed 1; agreement uses seed 2), by coordinate descent over scale factors
                (the starts walk from the goal at random: not where trained policies attempt; see below)
    attempts:   on-policy: the states from which trained policies (exported runs' policies.npz: the reported
                policy, or --all-policies) attempt, on their test episodes (--source test) or on calibration
                starts of their own seed (--source calibration: variable near/mid/far starts, so that no test
                episode shapes the predicate); each attempt judged by the kinematic predicate and run in physics
                from the same state
    calibrate from attempts: fit the tolerances on the attempts of some seeds' runs and check them on the
                other seeds' (the predicates in envs/kuka_envs.py were fitted so, on results/calibration/)

    python benchmarks/fidelity_agreement.py [--quick] [--calibrate TASK] [--n 500]
    python benchmarks/fidelity_agreement.py --attempts results/runs/NAME [...] [--episodes 40]
        [--source calibration --all-policies --out results/calibration/TASK_attempts.csv]
    python benchmarks/fidelity_agreement.py --calibrate TASK --from-attempts CSV --fit-seeds 0[,1]
Writes results/fidelity_agreement.csv (--quick writes to results/tmp/); --attempts writes
results/fidelity_attempts_onpolicy.csv (or --out); --from-attempts only prints.
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from envs.kuka_envs import ACTION_SCALE, Q_HIGH, Q_LOW, KukaDoorEnv, KukaGraspEnv, KukaKeyEnv

TASKS = {"grasp": KukaGraspEnv, "door": KukaDoorEnv, "key": KukaKeyEnv}
ROOT = Path(__file__).resolve().parents[1]


def sample_starts(cls, n: int, seed: int, max_walk: int = 8) -> np.ndarray:
    """n starts: a goal start, then 0..max_walk joint steps of 0.2 * N(0, sigma^2), sigma ~ U(0.05, 0.4)."""
    env = cls()
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    goals = env.goal_starts()
    out = []
    while len(out) < n:
        s = goals[rng.integers(len(goals))].copy()
        sigma = rng.uniform(0.05, 0.4)
        for _ in range(rng.integers(0, max_walk + 1)):
            c = s.copy()
            c[:7] = np.clip(s[:7] + ACTION_SCALE * np.clip(rng.normal(0, sigma, 7), -1, 1), Q_LOW, Q_HIGH)
            if env.is_feasible(c):  # the kinematic step's rejection rule
                s = c
        out.append(s)
    return np.array(out)


def outcomes(cls, starts: np.ndarray) -> dict:
    """Per start: the physics attempt, the kinematic predicate, and whether the attempt condition holds."""
    kin, phys = cls(fidelity="kinematic"), cls(fidelity="physics")
    kin.reset(seed=0)
    phys.reset(seed=0)
    res = {"phys": [], "kin": []}
    _, R7, tool = kin._geom(starts[:, :7])
    res["trig"] = kin.attempt_condition(R7, tool, starts[:, 7:])
    for s in starts:
        kin.reset(options={"start": s, "keep_object": True})
        res["kin"].append(kin.attempt())
        phys.reset(options={"start": s, "keep_object": True})
        res["phys"].append(phys.attempt())
    kin.close()
    phys.close()
    return {k: np.array(v) for k, v in res.items()}


def episode_agreement(cls, n: int, seed: int = 4) -> dict:
    """Whole episodes: the same action sequence run in both fidelities from the same start; the rewards agree?

    Start: a goal start plus 1-3 random steps (N(0, 0.5^2) actions); actions: a noisy straight line back to
    the goal joints (unit steps towards GOAL_Q plus N(0, 0.1^2)), up to T_max = 10 steps."""
    kin, phys = cls(), cls(fidelity="physics")
    kin.reset(seed=seed)
    phys.reset(seed=seed)
    rng = np.random.default_rng(seed)
    goals, out = kin.goal_starts(), {"kin": [], "phys": []}
    for _ in range(n):
        kin.reset(options={"start": goals[rng.integers(len(goals))], "keep_object": True})
        for _ in range(rng.integers(1, 4)):
            kin.step(rng.normal(0, 0.5, 7))
        s0, q, acts = kin.get_start(), kin.q.copy(), []
        for _ in range(10):
            acts.append(np.clip((kin.GOAL_Q - q) / ACTION_SCALE, -1, 1) + rng.normal(0, 0.1, 7))
            q = q + ACTION_SCALE * np.clip(acts[-1], -1, 1)
        for name, env in (("kin", kin), ("phys", phys)):
            env.reset(options={"start": s0, "keep_object": True})
            r = 0.0
            for a in acts:
                _, r, term, _, _ = env.step(a)
                if term:
                    break
            out[name].append(r == 1.0)
    kin.close()
    phys.close()
    k, ph = np.array(out["kin"]), np.array(out["phys"])
    return {"episodes": n, "episode_kin_success": round(float(k.mean()), 3),
            "episode_phys_success": round(float(ph.mean()), 3),
            "episode_agreement": round(float(np.mean(k == ph)), 3)}


def confusion(phys: np.ndarray, kin: np.ndarray) -> dict:
    return {"both_success": int(np.sum(phys & kin)), "phys_only": int(np.sum(phys & ~kin)),
            "kin_only": int(np.sum(~phys & kin)), "both_fail": int(np.sum(~phys & ~kin)),
            "agreement": float(np.mean(phys == kin)) if len(phys) else float("nan")}


def fit_tolerances(cls, starts: np.ndarray, phys: np.ndarray, rounds: int = 4) -> dict:
    """The predicate tolerances (cls.TOL's keys) that best reproduce the physics outcomes `phys` (N,) of `starts`
    (N, d), by coordinate descent over multiplicative factors of each tolerance (few parameters, hundreds of
    states: judge the fit on states it did not see)."""
    env = cls()
    base = dict(cls.TOL)
    _, R7, tool = env._geom(starts[:, :7])

    def acc(tol):
        env.TOL = tol  # instance attribute: the class default stays as it is
        return float(np.mean(env.success_predicate(R7, tool, starts[:, 7:]) == phys))

    best, best_acc = dict(base), acc(base)
    for _ in range(rounds):
        for key in base:
            for f in (0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2, 1.3, 1.45, 1.6, 2.0):
                cand = dict(best, **{key: base[key] * f})
                a = acc(cand)
                if a > best_acc + 1e-9:
                    best, best_acc = cand, a
        base = dict(best)
    env.close()
    return best


def predicate_agreement(cls, starts: np.ndarray, phys: np.ndarray, tol: dict) -> dict:
    """Confusion of the predicate with tolerances `tol` against the physics outcomes of `starts`."""
    env = cls()
    env.TOL = tol
    _, R7, tool = env._geom(starts[:, :7])
    kin = env.success_predicate(R7, tool, starts[:, 7:])
    env.close()
    return confusion(phys, kin)


def calibrate(cls, n: int, seed: int = 1) -> dict:
    """Fit on n starts sampled around the goal (seed); the agreement benchmark itself uses seed 2."""
    starts = sample_starts(cls, n, seed)
    phys = outcomes(cls, starts)["phys"]
    best = fit_tolerances(cls, starts, phys)
    print(f"calibrate {cls.__name__}: physics success {phys.mean():.2f}; accuracy "
          f"{predicate_agreement(cls, starts, phys, dict(cls.TOL))['agreement']:.3f} with the current TOL, "
          f"{predicate_agreement(cls, starts, phys, best)['agreement']:.3f} with "
          f"{({k: round(v, 4) for k, v in best.items()})}")
    return best


def calibrate_onpolicy(task: str, csv_path: Path, fit_seeds: set) -> dict:
    """Fit the predicate on the attempt states of the runs whose seed is in fit_seeds (rows of
    onpolicy_attempts), and check it on the other seeds' attempts: held out by seed, as the policies that will
    meet the predicate are new ones. Prints both agreements with the current and the fitted tolerances."""
    cls = TASKS[task]
    with open(csv_path) as f:
        rows = [r for r in csv.DictReader(f) if r["task"] == task]
    if not rows:
        raise ValueError(f"{csv_path} holds no attempts of task {task!r}")
    states = np.array([[float(v) for v in r["state"].split()] for r in rows])
    phys = np.array([r["phys"] == "True" for r in rows])
    if "seed" not in rows[0]:
        raise ValueError(f"{csv_path} has no seed column (write it with --attempts)")
    fit = np.array([int(r["seed"]) in fit_seeds for r in rows])
    if fit.all() or not fit.any():
        raise ValueError(f"fit_seeds {sorted(fit_seeds)} must leave attempts on both sides; the seeds are "
                         f"{sorted({int(r['seed']) for r in rows})}")
    best = fit_tolerances(cls, states[fit], phys[fit])
    out = {"task": task, "fit_attempts": int(fit.sum()), "held_out_attempts": int((~fit).sum()),
           "fitted": {k: round(v, 4) for k, v in best.items()}}
    for name, tol in (("current", dict(cls.TOL)), ("fitted", best)):
        for side, sel in (("fit", fit), ("held_out", ~fit)):
            c = predicate_agreement(cls, states[sel], phys[sel], tol)
            kin_succ = c["both_success"] + c["kin_only"]
            out[f"{name}_{side}"] = {**c, "kept": round((c["both_success"] + c["phys_only"]) / max(kin_succ, 1), 3)}
            print(f"{task} {name:7s} TOL on {side:8s} attempts ({int(sel.sum())}): agreement {c['agreement']:.3f} "
                  f"(both {c['both_success']}, kinematic only {c['kin_only']}, physics only {c['phys_only']}, "
                  f"neither {c['both_fail']})")
    print(f"{task} fitted on seeds {sorted(fit_seeds)}: {out['fitted']}")
    return out


CALIBRATION_SEED = 4 * 10**6  # calibration starts: apart from training, test (1e6), selection (2e6), reference (3e6)


def _episodes(kin, source: str, episodes: int):
    """(where, episode index, reset seed, start) of the episodes an attempt table is built from: the test
    episodes (source "test": the on-policy agreement of the reported numbers) or variable near/mid/far starts of
    their own seed (source "calibration": what a predicate is fitted on, so that no test episode shapes the task)."""
    from prcg_minimal import evaluate

    if source == "test":
        for e in evaluate.EXPERIMENTS:
            for i, s in enumerate(evaluate.experiment_starts(kin, e, episodes)):
                yield f"exp{e}", i, evaluate.TEST_SEED + 1000 * e + i, s
    else:
        for i, s in enumerate(evaluate.selection_starts(kin, episodes, seed=CALIBRATION_SEED)):
            yield evaluate.LEVELS[i // episodes], i, CALIBRATION_SEED + i, s


def onpolicy_attempts(run_dirs: list, episodes: int, all_policies: bool = False, source: str = "test") -> list:
    """One row per attempt of a run's reported policy (all_policies: of every policy in the file) on its
    episodes (_episodes: `episodes` per experiment, or per level): run, seed (the run's training seed, from the
    policy file: the held-out split of calibrate_onpolicy), policy, where, episode, kin (the predicate), phys
    (the physics attempt from the same state), state (the start vector at the attempt)."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the tasks)
    from prcg_minimal.experiments import policy_file, registry

    rows = []
    for run in map(Path, run_dirs):
        meta = policy_file.load_meta(run / "policies.npz")
        pols = policy_file.load(run / "policies.npz")
        reported = meta.get("reported", meta.get("reported_policy"))
        kin = gym.make(registry.TASKS[meta["task"]])
        phys = TASKS[meta["task"]](fidelity="physics")
        n0 = len(rows)
        for name, pol in (pols.items() if all_policies else [(reported, pols[reported])]):
            for where, i, seed, s in _episodes(kin.unwrapped, source, episodes):
                obs, _ = kin.reset(seed=seed, options={"start": s, "keep_object": True})
                done = term = False
                while not done:
                    obs, _, term, trunc, info = kin.step(np.clip(pol(obs), -1, 1))
                    done = term or trunc
                if not term:
                    continue  # no attempt: both fidelities fail this episode's end the same way
                st = kin.unwrapped.get_start()
                phys.reset(options={"start": st, "keep_object": True})
                rows.append({"run": run.name, "seed": meta["seed"], "policy": name, "task": meta["task"],
                             "where": where, "episode": i,
                             "kin": bool(info["is_success"]), "phys": bool(phys.attempt()),
                             "state": " ".join(f"{v:.6f}" for v in st)})
        kin.close()
        phys.close()
        k, ph = np.array([r["kin"] for r in rows[n0:]]), np.array([r["phys"] for r in rows[n0:]])
        c = confusion(ph, k)
        print(f"{run.name}: {len(k)} attempts, agreement {c['agreement']:.3f} (both {c['both_success']}, "
              f"kinematic only {c['kin_only']}, physics only {c['phys_only']}, neither {c['both_fail']})", flush=True)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small numbers; writes to results/tmp/")
    ap.add_argument("--calibrate", choices=sorted(TASKS), help="fit one task's predicate tolerances and stop")
    ap.add_argument("--n", type=int, default=500, help="sampled starts per task for the agreement")
    ap.add_argument("--attempts", nargs="+", help="exported run folders: their policies' attempt states, both outcomes")
    ap.add_argument("--episodes", type=int, default=40,
                    help="--attempts: episodes per experiment (test) or per level (calibration) and policy")
    ap.add_argument("--source", choices=("test", "calibration"), default="test",
                    help="--attempts: the test episodes, or calibration starts of their own seed")
    ap.add_argument("--all-policies", action="store_true", help="--attempts: every policy of a run, not the reported")
    ap.add_argument("--out", help="--attempts: CSV to write (default results/fidelity_attempts_onpolicy.csv)")
    ap.add_argument("--from-attempts", help="--calibrate: fit on this attempt table (--attempts) instead of sampled "
                    "starts, on the runs of --fit-seeds, and check on the other seeds")
    ap.add_argument("--fit-seeds", default="0", help="--from-attempts: comma-separated seeds to fit on")
    args = ap.parse_args()
    if args.attempts:
        rows = onpolicy_attempts(args.attempts, args.episodes, args.all_policies, args.source)
        path = Path(args.out) if args.out else ROOT / "results" / "fidelity_attempts_onpolicy.csv"
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {path}")
        return
    if args.calibrate and args.from_attempts:
        calibrate_onpolicy(args.calibrate, Path(args.from_attempts), {int(x) for x in args.fit_seeds.split(",")})
        return
    if args.calibrate:
        calibrate(TASKS[args.calibrate], 60 if args.quick else 400)
        return
    out = ROOT / "results" / ("tmp" if args.quick else "")
    out.mkdir(parents=True, exist_ok=True)
    n_agree = 20 if args.quick else args.n

    agree = []
    for name, cls in TASKS.items():
        t0 = time.perf_counter()
        res = outcomes(cls, sample_starts(cls, n_agree, seed=2))
        trig = res["trig"]
        all_c, trig_c = confusion(res["phys"], res["kin"]), confusion(res["phys"][trig], res["kin"][trig])
        ep = episode_agreement(cls, 10 if args.quick else 200)
        agree.append({"task": name, "starts": n_agree, "phys_success": round(float(res["phys"].mean()), 3),
                      **all_c, "triggered": int(trig.sum()),
                      "agreement_triggered": round(trig_c["agreement"], 3), **ep,
                      "seconds": round(time.perf_counter() - t0, 1)})
        print(f"{name:6s} agreement {all_c['agreement']:.3f} on {n_agree} starts (physics success "
              f"{res['phys'].mean():.2f}); confusion phys+kin+ {all_c['both_success']}, phys+kin- "
              f"{all_c['phys_only']}, phys-kin+ {all_c['kin_only']}, phys-kin- {all_c['both_fail']}; "
              f"{trig.sum()} starts meet the attempt condition, agreement there {trig_c['agreement']:.3f}; "
              f"whole episodes (same actions, {ep['episodes']}): agreement {ep['episode_agreement']:.3f}, "
              f"success kinematic {ep['episode_kin_success']:.2f} physics {ep['episode_phys_success']:.2f}")
    with open(out / "fidelity_agreement.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(agree[0]))
        w.writeheader()
        w.writerows(agree)


if __name__ == "__main__":
    main()
