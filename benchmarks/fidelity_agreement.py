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
    attempts:   on-policy: the states from which trained policies (exported runs' policies.npz, the reported
                policy) attempt on their own test episodes, each attempt judged by the kinematic predicate and
                run in physics from the same state; writes every attempt state with both outcomes, the data a
                calibration held out by seed needs (fit on some runs' attempts, check on other seeds')

    python benchmarks/fidelity_agreement.py [--quick] [--calibrate TASK] [--n 500]
    python benchmarks/fidelity_agreement.py --attempts results/runs/NAME [...] [--episodes 40]
Writes results/fidelity_agreement.csv (--quick writes to results/tmp/); --attempts writes
results/fidelity_attempts_onpolicy.csv.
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


def calibrate(cls, n: int, seed: int = 1) -> dict:
    starts = sample_starts(cls, n, seed)
    phys = outcomes(cls, starts)["phys"]
    env = cls()
    base = dict(cls.TOL)
    _, R7, tool = env._geom(starts[:, :7])

    def acc(tol):
        env.TOL = tol  # instance attribute: the class default stays as it is
        return float(np.mean(env.success_predicate(R7, tool, starts[:, 7:]) == phys))

    best, best_acc = dict(base), acc(base)
    for _ in range(3):  # coordinate descent over multiplicative factors of each tolerance
        for key in base:
            for f in (0.5, 0.7, 0.85, 1.0, 1.15, 1.3, 1.6, 2.0):
                cand = dict(best, **{key: base[key] * f})
                a = acc(cand)
                if a > best_acc + 1e-9:
                    best, best_acc = cand, a
        base = dict(best)
    print(f"calibrate {cls.__name__}: physics success {phys.mean():.2f}; accuracy {acc(dict(cls.TOL)):.3f} "
          f"with the current TOL, {best_acc:.3f} with {({k: round(v, 4) for k, v in best.items()})}")
    return best


def onpolicy_attempts(run_dirs: list, episodes: int) -> list:
    """One row per attempt of a run's reported policy on its first `episodes` test episodes per experiment:
    run, experiment, episode, kin (the predicate), phys (the physics attempt from the same state), state."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the tasks)
    from prcg_minimal import evaluate, policy_file, runs

    rows = []
    for run in map(Path, run_dirs):
        meta = policy_file.load_meta(run / "policies.npz")
        pol = policy_file.load(run / "policies.npz")[meta.get("reported", meta.get("reported_policy"))]
        kin = gym.make(runs.TASKS[meta["task"]])
        phys = TASKS[meta["task"]](fidelity="physics")
        for e in evaluate.EXPERIMENTS:
            for i, s in enumerate(evaluate.experiment_starts(kin, e, episodes)):
                obs, _ = kin.reset(seed=evaluate.TEST_SEED + 1000 * e + i, options={"start": s, "keep_object": True})
                done = term = False
                while not done:
                    obs, _, term, trunc, info = kin.step(np.clip(pol(obs), -1, 1))
                    done = term or trunc
                if not term:
                    continue  # no attempt: both fidelities fail this episode's end the same way
                st = kin.unwrapped.get_start()
                phys.reset(options={"start": st, "keep_object": True})
                rows.append({"run": run.name, "task": meta["task"], "experiment": e, "episode": i,
                             "kin": bool(info["is_success"]), "phys": bool(phys.attempt()),
                             "state": " ".join(f"{v:.6f}" for v in st)})
        kin.close()
        phys.close()
        k, ph = np.array([r["kin"] for r in rows if r["run"] == run.name]), \
            np.array([r["phys"] for r in rows if r["run"] == run.name])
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
    ap.add_argument("--episodes", type=int, default=40, help="--attempts: test episodes per experiment and run")
    args = ap.parse_args()
    if args.attempts:
        rows = onpolicy_attempts(args.attempts, args.episodes)
        path = ROOT / "results" / "fidelity_attempts_onpolicy.csv"
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {path}")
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
