"""The notebooks' exercises: each check compares a reader's answer with what the project's own code computes and
prints "right" or "wrong" with the reason. It returns True or False, so a test can run every check against its
reference solution (tests/test_checks.py); an unanswered exercise (answer None) says so and returns False.

    01 clip_objective(answer, ratio, adv, clip)      ppo.clipped_surrogate for one sample
    02 start_length(answer, task)                    the length of a task's start vector
    03 kept_by_filter(answer, returns, band)         rcg.select_starts (Alg. 1, l. 11)
    04 kept_before_after_swap(answer, ...)           the same start judged by the own and the partner's critic
    05 reported_test_score(answer, sel, test)        the model chosen on selection episodes, scored on test ones
    06 swaps_per_learner(answer, iterations, K, m)   Alg. 1, l. 15-17 counted with swap.random_pairing
    07 pools_after_linking(answer, strategy, m)      swap.link_common_pool
    08 actor_input_width(answer, method)             DDPG-AI's first layer sees [N(s), z]
    09 start_state_api(answer)                       an env of one's own gives RCG the start-state API
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np


def _say(ok: bool, reason: str) -> bool:
    print(("right: " if ok else "wrong: ") + reason)
    return ok


def _unanswered(answer) -> bool:
    if answer is None:
        print("not answered yet: set `answer` above and run the cell again")
        return True
    return False


def clip_objective(answer, ratio: float = 1.5, adv: float = 1.0, clip: float = 0.2) -> bool:
    """min(r A, clip(r, 1 - eps, 1 + eps) A) for one sample with probability ratio r and advantage A."""
    import torch

    from prcg_minimal import ppo

    if _unanswered(answer):
        return False
    logp_new, logp_old = torch.tensor([float(np.log(ratio))]), torch.tensor([0.0])
    truth = -ppo.clipped_surrogate(logp_new, logp_old, torch.tensor([adv]), clip).item()
    ok = abs(float(answer) - truth) < 1e-4
    if not ok:  # the rule again, not the number
        return _say(False, f"with r = {ratio} and A = {adv:+}, work out both terms of the min, the unclipped r A and "
                           f"the one with r clipped to [1 - eps, 1 + eps] (eps = {clip:g}), and keep the smaller")
    why = (f"with r = {ratio} and A = {adv:+}, the objective is min({ratio * adv:.4g}, "
           f"{float(np.clip(ratio, 1 - clip, 1 + clip)) * adv:.4g}) = {truth:.4g}: ")
    why += ("the clip caps the gain of moving further" if abs(truth - ratio * adv) > 1e-5
            else "the clip does not bind here (the unclipped term is the smaller one)")
    return _say(True, why)


def start_length(answer, task: str = "grasp") -> bool:
    """The length of the task's start vector (what RCG's pool stores)."""
    from prcg_minimal.experiments import registry

    if _unanswered(answer):
        return False
    env = registry.env_fn_for(task)()
    base = env.unwrapped
    truth = base.start_dim
    env.close()
    return _say(int(answer) == truth, f"the {task} start is {truth} numbers: {base.start_layout}")


def kept_by_filter(answer, returns=(0.05, 0.1, 0.5, 0.9, 0.95, float("nan")), band=(0.1, 0.9)) -> bool:
    """The indices of the starts that Alg. 1, l. 11 keeps: R_min < R < R_max."""
    from prcg_minimal import rcg

    if _unanswered(answer):
        return False
    R = np.asarray(returns, dtype=float)
    truth = sorted(int(i) for i in rcg.select_starts(np.arange(len(R)), R, *band))
    if sorted(int(i) for i in answer) != truth:  # the rule again, not the indices
        return _say(False, f"not the starts Alg. 1, l. 11 keeps: recheck each R against the band ({band[0]}, "
                           f"{band[1]}): the band is strict, and a start with no estimate (NaN) is never kept")
    return _say(True, f"kept {truth}: the band is strict (R = {band[0]} and R = {band[1]} fail) and a start "
                      f"with no estimate (NaN) is dropped")


def kept_before_after_swap(answer, v_own: float = 0.95, v_partner: float = 0.5, band=(0.1, 0.9)) -> bool:
    """(kept with the own critic, kept with the partner's critic) for one start: the swap changes its side."""
    from prcg_minimal import rcg

    if _unanswered(answer):
        return False
    keep = lambda v: len(rcg.select_starts(np.zeros((1, 1)), np.array([v]), *band)) == 1  # noqa: E731
    truth = (keep(v_own), keep(v_partner))
    ok = tuple(bool(a) for a in answer) == truth
    return _say(ok, f"own critic R = {v_own} -> {'kept' if truth[0] else 'dropped'}, partner's R = {v_partner} -> "
                    f"{'kept' if truth[1] else 'dropped'}: after the swap the start is judged by the partner's "
                    f"estimate, so a start this learner already masters can count as good again")


def reported_test_score(answer, selection=(0.6, 0.9, 0.7), test=(0.8, 0.5, 0.9)) -> bool:
    """The test score reported for best-of-m: the model chosen on the selection episodes, scored on the test."""
    if _unanswered(answer):
        return False
    best = int(np.argmax(selection))
    truth = float(test[best])
    ok = abs(float(answer) - truth) < 1e-9
    why = f"model {best} has the best selection score ({selection[best]}), so its test score {truth} is reported"
    if not ok and abs(float(answer) - max(test)) < 1e-9:
        why += f"; {max(test)} would choose the model on the test episodes, which the protocol forbids"
    return _say(ok, why)


def swaps_per_learner(answer, iterations: int = 100, K: int = 20, m: int = 4) -> bool:
    """How many critic swaps one learner takes part in over a run: every K iterations, once per pairing."""
    from prcg_minimal import swap

    if _unanswered(answer):
        return False
    rng = np.random.default_rng(0)
    truth = sum(sum(0 in pair for pair in swap.random_pairing(m, rng)) for it in range(1, iterations + 1)
                if it % K == 0)
    if int(answer) != truth:  # how to count, not the count
        return _say(False, f"count the iterations of 1 .. {iterations} after which Alg. 1 swaps (l. 15), then how "
                           f"many of the {m // 2} pairs of one random perfect matching a given learner is in")
    return _say(True, f"Alg. 1 swaps at iterations K, 2K, ... ({iterations // K} of them in {iterations}), and each "
                      f"random perfect matching puts every learner in exactly one pair: {truth}")


def pools_after_linking(answer, strategy: str = "common-critics", m: int = 4) -> bool:
    """How many distinct start pools m learners hold after swap.link_common_pool."""
    from prcg_minimal import swap

    if _unanswered(answer):
        return False
    cfg = swap.PRCGConfig(m=m, K=5, iterations=10, strategy=strategy)
    learners = [SimpleNamespace(pool=object()) for _ in range(m)]
    swap.link_common_pool(cfg, learners)
    truth = len({id(ln.pool) for ln in learners})
    why = ("the common-pool strategies make every learner add to and replay from learner 0's pool"
           if truth == 1 else "each learner keeps its own pool")
    return _say(int(answer) == truth, f"{truth} pool(s) for {strategy!r}: {why}")


def actor_input_width(answer, method: str = "ddpg-ai", env_id: str = "InvertedPendulum-v5") -> bool:
    """The input width of the actor's first layer: the observation plus z (z_dim for DDPG-AI, none for DDPG)."""
    import gymnasium as gym
    import torch

    from prcg_minimal.ddpg_ai import Agent, DDPGConfig

    if _unanswered(answer):
        return False
    cfg = DDPGConfig.tiny(env_id=env_id, method=method)
    obs_dim = gym.make(env_id).observation_space.shape[0]
    truth = Agent(cfg, obs_dim, 1, torch.Generator().manual_seed(0)).actor["W1"].shape[1]
    return _say(int(answer) == truth, f"{method} on {env_id}: {obs_dim} observation values + z of width "
                                      f"{cfg.z_width} = {truth}")


def _success_share(env, base, goal, rng, tries: int = 200) -> tuple[int, int]:
    """(successes, feasible states tried): is_success at feasible starts drawn ever further from the goal (a
    Gaussian of std 0.05 to 2 in every coordinate, cycling) and after a few random steps from each."""
    hits = seen = 0
    for k in range(tries):
        c = goal[k % len(goal)] + rng.normal(0.0, 0.05 * (k % 40 + 1), goal.shape[1])
        if not base.is_feasible(c):
            continue
        _, info = env.reset(options={"start": c})
        hits, seen = hits + bool(info.get("is_success", False)), seen + 1
        for _ in range(5):
            _, _, term, trunc, info = env.step(env.action_space.sample())
            hits, seen = hits + bool(info.get("is_success", False)), seen + 1
            if term or trunc:
                break
    return hits, seen


def start_state_api(answer, seed: int = 0) -> bool:
    """The start-state API that rcg.py uses, on an env of the reader's own: goal_starts() feasible, a start near a
    goal start round-trips (reset(options={"start": s}) then get_start() gives s back), every goal state satisfies
    the success predicate, the predicate is not true everywhere, and a step reports info["is_success"] with the
    sparse reward equal to it. The predicate must fail at the env's far test start where it names one (eval_starts),
    else at some start that random steps reach from starts drawn ever further from the goal."""
    if _unanswered(answer):
        return False
    base = answer.unwrapped
    missing = [n for n in ("goal_starts", "get_start", "is_feasible") if not callable(getattr(base, n, None))]
    if missing:
        return _say(False, f"{type(base).__name__} has no {', '.join(missing)}: wrap it in StartStateEnv")
    goal = np.asarray(base.goal_starts(), dtype=np.float64)
    if not all(base.is_feasible(g) for g in goal):
        return _say(False, "a goal start is not feasible by the env's own is_feasible")
    rng = np.random.default_rng(seed)
    # a start near the goal, inside the joint ranges (a goal start may sit on a range's edge)
    s = next((c for c in (goal[0] + rng.normal(0.0, 1e-3, goal.shape[1]) for _ in range(50)) if base.is_feasible(c)),
             goal[0])
    answer.reset(seed=seed, options={"start": s})
    back = np.asarray(base.get_start(), dtype=np.float64)
    if back.shape != s.shape or not np.allclose(back, s, atol=1e-8):
        return _say(False, f"reset(options={{'start': s}}) then get_start() gave {np.round(back, 4).tolist()}, "
                           f"not s = {np.round(s, 4).tolist()}")
    for g in goal:  # a goal state must satisfy the task's own success predicate
        _, info = answer.reset(seed=seed, options={"start": g})
        if not info.get("is_success", False):
            return _say(False, "a goal state does not satisfy your is_success: RCG grows its curriculum from goal "
                               "states, so each must count as a success (check the predicate, or the goal states)")
    if getattr(base, "eval_starts", None):  # the env names its own far start: the predicate must fail there
        _, info = answer.reset(seed=seed, options={"start": base.eval_start("far", False, rng)})
        if info.get("is_success", False):
            return _say(False, "is_success holds at your far test start already: a predicate true that far from the "
                               "goal leaves RCG nothing to learn (check the predicate, or eval_starts['far'])")
    elif (share := _success_share(answer, base, goal, rng))[1] and share[0] >= 0.8 * share[1]:
        return _say(False, f"is_success held at {share[0]} of {share[1]} states tried around the goal, far ones too: "
                           "a predicate that is always true (or true almost everywhere) leaves RCG nothing to learn")
    answer.reset(seed=seed, options={"start": s})
    _, reward, _, _, info = answer.step(answer.action_space.sample() * 0)
    if "is_success" not in info or float(reward) != float(bool(info["is_success"])):
        return _say(False, "a step must report info['is_success'] and pay the sparse reward 1 exactly then")
    return _say(True, f"{type(base.sim).__name__ if hasattr(base, 'sim') else type(base).__name__}: "
                      f"{len(goal)} goal start(s) of {goal.shape[1]} numbers, a start round-trips, "
                      f"the reward is the success indicator")
