"""The notebooks' exercise checks (notebooks/checks.py): each passes its reference solution and fails a wrong
answer with the reason; an unanswered exercise fails without an error."""
import sys

import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "notebooks"))
import checks  # noqa: E402

# (check, keyword arguments, the reference answer, a wrong answer, a phrase of the reason printed for the wrong one)
CASES = [
    (checks.clip_objective, {}, 1.2, 1.5, "keep the smaller"),
    (checks.clip_objective, {"ratio": 0.7, "adv": 1.0}, 0.7, 0.8, "keep the smaller"),
    (checks.start_length, {"task": "grasp"}, 10, 7, "the grasp start is 10 numbers"),
    (checks.start_length, {"task": "door"}, 7, 10, "the door start is 7 numbers"),
    (checks.kept_by_filter, {}, [2], [1, 2, 3], "the band is strict"),
    (checks.kept_before_after_swap, {}, (False, True), (True, True), "judged by the partner's estimate"),
    (checks.reported_test_score, {}, 0.5, 0.9, "which the protocol forbids"),
    (checks.swaps_per_learner, {}, 5, 10, "how many of the 2 pairs"),
    (checks.swaps_per_learner, {"iterations": 100, "K": 5}, 20, 10, "after which Alg. 1 swaps"),
    (checks.pools_after_linking, {}, 1, 4, "1 pool(s) for 'common-critics'"),
    (checks.pools_after_linking, {"strategy": "critics"}, 4, 1, "each learner keeps its own pool"),
    (checks.actor_input_width, {}, 8, 4, "4 observation values + z of width 4 = 8"),
    (checks.actor_input_width, {"method": "ddpg"}, 4, 8, "z of width 0 = 4"),
]


IDS = [f"{c[0].__name__}-{i}" for i, c in enumerate(CASES)]


@pytest.mark.parametrize("check,kw,right,wrong,reason", CASES, ids=IDS)
def test_check_passes_the_solution_and_fails_a_wrong_answer_with_its_reason(check, kw, right, wrong, reason, capsys):
    assert check(right, **kw) is True
    assert capsys.readouterr().out.startswith("right: ")
    assert check(wrong, **kw) is False
    out = capsys.readouterr().out
    assert out.startswith("wrong: ") and reason in out, out


@pytest.mark.parametrize("check,kw,right,wrongs", [
    (checks.clip_objective, {}, 1.2, [1.5, 0.0, -1.2, 1.0]),
    (checks.kept_by_filter, {}, [2], [[1, 2, 3], [], [2, 5], [0, 2, 4]]),
    (checks.swaps_per_learner, {}, 5, [10, 20, 4, 0]),
    (checks.swaps_per_learner, {"iterations": 100, "K": 5}, 20, [10, 40, 19])])
def test_a_wrong_warm_up_answer_is_not_told_the_right_one(check, kw, right, wrongs, capsys):
    check(right, **kw)
    said_right = capsys.readouterr().out
    truth = "[2]" if check is checks.kept_by_filter else f"{right:g}" if isinstance(right, float) else f": {right}"
    assert truth in said_right  # a right answer gets the worked answer back
    for wrong in wrongs:
        assert check(wrong, **kw) is False
        out = capsys.readouterr().out
        assert out.startswith("wrong: ") and truth not in out, (wrong, out)


def test_an_unanswered_exercise_says_so(capsys):
    assert checks.kept_by_filter(None) is False
    assert "not answered yet" in capsys.readouterr().out


def test_the_start_state_check_passes_a_wrapped_env_and_fails_a_bare_one(capsys):
    import gymnasium as gym
    import numpy as np

    from envs.start_state import StartStateEnv
    base = gym.make("Hopper-v5").unwrapped
    wrapped = StartStateEnv(base, goal_states=[np.concatenate([base.init_qpos, base.init_qvel])],
                            is_success=lambda env: env.state()[1] > 1.2)  # the torso up (rootz 1.25 at rest)
    assert checks.start_state_api(wrapped) is True
    assert capsys.readouterr().out.startswith("right: ")
    assert checks.start_state_api(gym.make("Hopper-v5")) is False
    out = capsys.readouterr().out
    assert out.startswith("wrong: HopperEnv has no goal_starts") and "wrap it in StartStateEnv" in out, out


# --- the exercises where the student writes the mechanism (notebooks/mechanisms.py) ---------------------------
import mechanisms  # noqa: E402
import numpy as np  # noqa: E402


def gae_solution(r, v, nv, term, end, gamma, lam):
    delta = r + gamma * nv * (1 - term) - v
    adv, last = np.zeros(len(r)), 0.0
    for t in reversed(range(len(r))):
        last = delta[t] + gamma * lam * (1 - end[t]) * last
        adv[t] = last
    return adv


def gae_other_way(r, v, nv, term, end, gamma, lam):  # right, written differently: episode by episode, in closed form
    adv = np.zeros(len(r))
    starts = [0] + [i + 1 for i in np.flatnonzero(end)[:-1]]
    for s, e in zip(starts, np.flatnonzero(end)):
        delta = r[s:e + 1] + gamma * nv[s:e + 1] * ~term[s:e + 1] - v[s:e + 1]
        w = (gamma * lam) ** np.arange(e + 1 - s)
        adv[s:e + 1] = [np.sum(delta[t:] * w[:e + 1 - s - t]) for t in range(e + 1 - s)]
    return adv


def gae_uncut(r, v, nv, term, end, gamma, lam):
    delta = r + gamma * nv * (1 - term) - v
    adv, last = np.zeros(len(r)), 0.0
    for t in reversed(range(len(r))):
        last = delta[t] + gamma * lam * last
        adv[t] = last
    return adv


def gae_boot_terminal(r, v, nv, term, end, gamma, lam):
    return gae_solution(r, v, nv, np.zeros_like(term), end, gamma, lam)


def gae_lambda_only(r, v, nv, term, end, gamma, lam):
    return gae_solution(r, v, nv, term, end, 1.0, lam) * 0 + gae_solution(r, v, nv, term, end, gamma, lam / gamma)


def filter_solution(starts, R, r_min, r_max):
    return starts[(R > r_min) & (R < r_max)]


def filter_other_way(starts, R, r_min, r_max):  # right: a list comprehension; NaN fails both comparisons
    return np.array([s for s, x in zip(starts, R) if r_min < x < r_max]).reshape(-1, starts.shape[1])


def filter_plain_comprehension(starts, R, r_min, r_max):  # right: shape (0,) when nothing is kept
    return np.array([s for s, x in zip(starts, R) if r_min < x < r_max])


def filter_list(starts, R, r_min, r_max):  # right: a list of rows
    return [s for s, x in zip(starts, R) if x > r_min and x < r_max]


def matching_solution(m, rng):
    p = rng.permutation(m)
    return [(int(p[k]), int(p[k + 1])) for k in range(0, m, 2)]


def matching_other_way(m, rng):  # right: pick a partner for the lowest unmatched learner, uniformly
    left, pairs = list(range(m)), []
    while left:
        i = left.pop(0)
        j = left.pop(int(rng.integers(len(left))))
        pairs.append((j, i))
    return pairs


def swap_solution(a, b):
    a.critic, b.critic = b.critic, a.critic
    a.critic_opt, b.critic_opt = b.critic_opt, a.critic_opt


def swap_other_way(a, b):  # right: through a temporary pair
    tmp = (a.critic, a.critic_opt)
    a.critic, a.critic_opt = b.critic, b.critic_opt
    b.critic, b.critic_opt = tmp


def swap_by_value(a, b):  # right: every value exchanged, the objects stay
    import copy
    ca, cb = copy.deepcopy(a.critic.state_dict()), copy.deepcopy(b.critic.state_dict())
    oa, ob = copy.deepcopy(a.critic_opt.state_dict()), copy.deepcopy(b.critic_opt.state_dict())
    a.critic.load_state_dict(cb), b.critic.load_state_dict(ca)
    a.critic_opt.load_state_dict(ob), b.critic_opt.load_state_dict(oa)


def swap_weights_only_by_value(a, b):  # the normalizer stays behind
    import copy
    pa = {k: v for k, v in copy.deepcopy(a.critic.state_dict()).items() if k.startswith("v.")}
    pb = {k: v for k, v in copy.deepcopy(b.critic.state_dict()).items() if k.startswith("v.")}
    a.critic.load_state_dict(pb, strict=False), b.critic.load_state_dict(pa, strict=False)
    oa, ob = copy.deepcopy(a.critic_opt.state_dict()), copy.deepcopy(b.critic_opt.state_dict())
    a.critic_opt.load_state_dict(ob), b.critic_opt.load_state_dict(oa)


def swap_critics_copy_adam(a, b):  # the critics move, the optimizers stay and take the values: they step the wrong
    import copy  # parameters
    oa, ob = copy.deepcopy(a.critic_opt.state_dict()), copy.deepcopy(b.critic_opt.state_dict())
    a.critic, b.critic = b.critic, a.critic
    a.critic_opt.load_state_dict(ob), b.critic_opt.load_state_dict(oa)


def swap_without_adam(a, b):
    a.critic, b.critic = b.critic, a.critic


def swap_agents(a, b):
    a.actor, b.actor = b.actor, a.actor
    swap_solution(a, b)


def swap_copy(a, b):
    a.critic = b.critic
    a.critic_opt = b.critic_opt


def schedule_solution(iterations, K):
    return [it for it in range(1, iterations + 1) if it % K == 0]


def schedule_other_way(iterations, K):  # right: a stride
    return list(range(K, iterations + 1, K))


RIGHT_MORE = {mechanisms.band_filter: [filter_plain_comprehension, filter_list],
              mechanisms.critic_swap: [swap_by_value]}

WRITE_CASES = [
    (mechanisms.gae, gae_solution, gae_other_way,
     [(gae_uncut, "the recursion must stop where an episode ends"),
      (gae_boot_terminal, "a terminated step has no future"),
      (gae_lambda_only, "not lambda alone"),
      (lambda *a: gae_solution(*a)[:-1], "return one advantage per step"),
      (lambda r, *a: np.zeros(len(r)), "none of the usual mistakes")]),
    (mechanisms.band_filter, filter_solution, filter_other_way,
     [(lambda s, R, lo, hi: s[(R >= lo) & (R <= hi)], "the band is strict"),
      (lambda s, R, lo, hi: s[~((R <= lo) | (R >= hi))], "must be dropped; NaN compares False"),
      (lambda s, R, lo, hi: (R > lo) & (R < hi), "return the kept starts themselves"),
      (lambda s, R, lo, hi: s[::-1][(R[::-1] > lo) & (R[::-1] < hi)],
       "keep exactly the starts with R_min < R < R_max, in their order")]),
    (mechanisms.matching, matching_solution, matching_other_way,
     [(lambda m, rng: [(k, k + 1) for k in range(0, m, 2)], "the matching must be random"),
      (lambda m, rng: [(int(rng.integers(m)), int(rng.integers(m))) for _ in range(m // 2)], "exactly one pair"),
      (lambda m, rng: [(int(p[k]), int(p[k + 1])) for p in [np.random.permutation(m)] for k in range(0, m, 2)],
       "not from np.random's global state"),
      (lambda m, rng: [(0, int(rng.integers(1, m)))], "m/2 = 3 pairs")]),
    (mechanisms.critic_swap, swap_solution, swap_other_way,
     [(swap_without_adam, "Adam state (critic_opt) must travel with it"),
      (swap_agents, "the actors (and their optimizers) stay"),
      (swap_copy, "one and the same critic"),
      (lambda a, b: None, "the critics did not move"),
      (swap_weights_only_by_value, "the observation normalizer"),
      (swap_critics_copy_adam, "must step the parameters of the critic beside it")]),
    (mechanisms.swap_schedule, schedule_solution, schedule_other_way,
     [(lambda n, K: list(range(0, n + 1, K)), "iterations count from 1"),
      (lambda n, K: list(range(K, n, K)), "the last iteration I counts too"),
      (lambda n, K: [it + 1 for it in range(K, n + 1, K)], "an off-by-one"),
      (lambda n, K: list(range(1, n + 1, K)), "a swap follows every iteration that is a multiple of K")]),
]
WRITE_IDS = [c[0].__name__ for c in WRITE_CASES]


@pytest.mark.parametrize("check,solution,other,wrongs", WRITE_CASES, ids=WRITE_IDS)
def test_a_written_mechanism_check_passes_solutions_and_names_each_mistake(check, solution, other, wrongs, capsys):
    for right in (solution, other, *RIGHT_MORE.get(check, [])):
        assert check(right) is True, capsys.readouterr().out
        assert capsys.readouterr().out.startswith("right: ")
    for wrong, hint in wrongs:
        assert check(wrong) is False
        out = capsys.readouterr().out
        assert out.startswith("wrong: ") and hint in out, (wrong, out)


@pytest.mark.parametrize("check", [c[0] for c in WRITE_CASES], ids=WRITE_IDS)
def test_an_unwritten_mechanism_says_so(check, capsys):
    def stub(*args):
        raise NotImplementedError
    assert check(stub) is False
    assert "not written yet" in capsys.readouterr().out


def test_a_failing_check_never_prints_the_expected_output(capsys):
    # the band filter's failure names the case (its inputs) and a hint, not the starts it should have kept
    mechanisms.band_filter(lambda s, R, lo, hi: s[(R >= lo) & (R <= hi)])
    out = capsys.readouterr().out
    assert "kept" not in out.split(":", 1)[1].replace("is not kept", "").replace("never kept", "")


def test_the_start_state_check_fails_a_constant_predicate(capsys):
    import gymnasium as gym

    from envs.start_state import StartStateEnv
    base = gym.make("Hopper-v5").unwrapped
    env = StartStateEnv(base, goal_states=[np.concatenate([base.init_qpos, base.init_qvel])],
                        is_success=lambda env: True)
    assert checks.start_state_api(env) is False
    out = capsys.readouterr().out
    assert out.startswith("wrong: ") and "a predicate that is always true" in out, out


def test_the_start_state_check_fails_a_near_trivial_predicate(capsys):
    """A torso above 0.3 m holds at nearly every state around the goal (a fallen hopper's is lower): refused; the
    torso up (above 1.2 m, 1.25 at rest) passes (test above)."""
    import gymnasium as gym

    from envs.start_state import StartStateEnv
    base = gym.make("Hopper-v5").unwrapped
    env = StartStateEnv(base, goal_states=[np.concatenate([base.init_qpos, base.init_qvel])],
                        is_success=lambda env: env.state()[1] > 0.3)
    assert checks.start_state_api(env) is False
    out = capsys.readouterr().out
    assert out.startswith("wrong: is_success held at ") and "true almost everywhere" in out, out


@pytest.mark.parametrize("predicate", [lambda env: False, lambda env: env.state()[1] > 5.0])  # goal height 1.25
def test_goal_states_that_fail_the_predicate_are_refused_by_the_wrapper_itself(predicate):
    import re

    import gymnasium as gym

    from envs.start_state import StartStateEnv
    base = gym.make("Hopper-v5").unwrapped
    with pytest.raises(ValueError, match=re.escape("goal_states[0] does not satisfy is_success")):
        StartStateEnv(base, goal_states=[np.concatenate([base.init_qpos, base.init_qvel])], is_success=predicate)


def round_trip_solution(env, s):
    env.reset(options={"start": s})
    return env.unwrapped.get_start()


def round_trip_other_way(env, s):  # right: the unwrapped env directly, with a seed
    base = env.unwrapped
    base.reset(seed=3, options={"start": np.asarray(s)})
    return np.array(base.get_start())


def best_solution(policies, env, n_per_level):
    from prcg_minimal import evaluate
    return evaluate.select_best(policies, env, n_per_level)[0]


def best_other_way(policies, env, n_per_level):  # right: the selection episodes by hand, a strict max
    from prcg_minimal import evaluate
    starts = evaluate.selection_starts(env, n_per_level)
    scores = [evaluate.run_episodes(p, env, starts, evaluate.SELECT_SEED).mean() for p in policies]
    best = 0
    for i, sc in enumerate(scores):
        if sc > scores[best]:
            best = i
    return best


def best_on_test(policies, env, n_per_level):
    from prcg_minimal import evaluate
    return int(np.argmax([evaluate.run_experiment(p, env, 6, n_per_level) for p in policies]))


def best_lowest(policies, env, n_per_level):
    from prcg_minimal import evaluate
    return int(np.argmin(evaluate.select_best(policies, env, n_per_level)[1]))


def best_last_of_ties(policies, env, n_per_level):
    from prcg_minimal import evaluate
    scores = evaluate.select_best(policies, env, n_per_level)[1]
    return len(scores) - 1 - int(np.argmax(scores[::-1]))


def pools_solution(a, b):
    a.pool, b.pool = b.pool, a.pool
    a.starts, b.starts = b.starts, a.starts


def pools_other_way(a, b):  # right: attribute by attribute through getattr/setattr
    for k in ("pool", "starts"):
        x, y = getattr(a, k), getattr(b, k)
        setattr(a, k, y)
        setattr(b, k, x)


def target_solution(b, nets, gamma):
    s2 = b["next_obs"]
    return b["rew"] + gamma * (1 - b["term"]) * nets.q_target(s2, nets.mu_target(s2))


def target_other_way(b, nets, gamma):  # right: a loop, terminated as a branch
    out = np.empty(len(b["rew"]))
    for i in range(len(out)):
        s2 = b["next_obs"][i:i + 1]
        out[i] = b["rew"][i] + (0.0 if b["term"][i] else gamma * nets.q_target(s2, nets.mu_target(s2))[0])
    return out


MORE_CASES = [
    (mechanisms.round_trip, round_trip_solution, round_trip_other_way,
     [(lambda env, s: (env.reset(), env.unwrapped.get_start())[1], "a plain reset draws the env's own start"),
      (lambda env, s: s, "you returned s, but the env is not there"),
      (lambda env, s: np.array(s, dtype=np.float64).copy(), "you returned s, but the env is not there"),
      (lambda env, s: env.reset(options={"start": s})[0], "return the start vector"),
      (lambda env, s: env.reset(options={"start": s})[1], "return the start vector"),
      (lambda env, s: s[:-1], "return the start vector")]),
    (mechanisms.best_of_m, best_solution, best_other_way,
     [(best_on_test, "your choice ran test episodes"),
      (lambda p, env, n: 0, "your choice ran no episode at all"),
      (best_lowest, "not the lowest, not the first"),
      (best_last_of_ties, "when the policies tie on the selection episodes, report the lowest index")]),
    (mechanisms.pool_swap, pools_solution, pools_other_way,
     [(lambda a, b: setattr(a, "pool", b.pool), "the pools (starts_old) must change places"),
      (lambda a, b: [setattr(a, "pool", b.pool), setattr(b, "pool", a.starts)], "the pools (starts_old) must"),
      (lambda a, b: (lambda p: (setattr(a, "pool", b.pool), setattr(b, "pool", p)))(a.pool), "the current starts "
       "travel with the pool"),
      (lambda a, b: (lambda x: (setattr(a, "agent", b.agent), setattr(b, "agent", x)))(a.agent), "the networks stay")]),
    (mechanisms.ddpg_target, target_solution, target_other_way,
     [(lambda b, n, g: b["rew"] + g * (1 - b["term"]) * n.q(b["next_obs"], n.mu_target(b["next_obs"])),
       "the target critic Q'"),
      (lambda b, n, g: b["rew"] + g * (1 - b["term"]) * n.q_target(b["next_obs"], n.mu(b["next_obs"])),
       "the target actor mu'"),
      (lambda b, n, g: b["rew"] + g * n.q_target(b["next_obs"], n.mu_target(b["next_obs"])), "no future"),
      (lambda b, n, g: b["rew"] + g * (1 - b["term"]) * n.q_target(b["next_obs"], b["act"]), "not the stored action"),
      (lambda b, n, g: b["rew"] * 0, "none of the usual mistakes")]),
]
MORE_IDS = [c[0].__name__ for c in MORE_CASES]


@pytest.mark.parametrize("check,solution,other,wrongs", MORE_CASES, ids=MORE_IDS)
def test_more_written_mechanisms_pass_solutions_and_name_each_mistake(check, solution, other, wrongs, capsys):
    test_a_written_mechanism_check_passes_solutions_and_names_each_mistake(check, solution, other, wrongs, capsys)


@pytest.mark.parametrize("check,wrong", [
    (mechanisms.gae, lambda r, *a: np.zeros(len(r))), (mechanisms.ddpg_target, lambda b, n, g: b["rew"] * 0),
    (mechanisms.round_trip, lambda env, s: (env.reset(), env.unwrapped.get_start())[1]),
    (mechanisms.matching, lambda m, rng: [(k, k + 1) for k in range(0, m, 2)])])
def test_a_hint_points_at_the_mistake_and_never_states_the_solution(check, wrong, capsys):
    """The fallback hints of 01 and 08, 02's reset hint and 04's matching hint: no formula, call or method that is
    the answer."""
    assert check(wrong) is False
    out = capsys.readouterr().out
    for answer in ("delta_t = r_t", "gamma V(s_{t+1}) (1 - terminated", "r + gamma (1 - terminated)",
                   "Q_target(s_next, mu_target", "options={'start': s}", "get_start()", "permutation"):
        assert answer not in out, (answer, out)


def test_the_start_state_check_passes_the_projects_own_maze_and_refuses_a_predicate_true_at_its_far_start(capsys):
    import gymnasium as gym

    import envs  # noqa: F401  (registers prcg/PointMaze-v0)
    from envs.start_state import StartStateEnv
    assert checks.start_state_api(gym.make("prcg/PointMaze-v0")) is True
    assert capsys.readouterr().out.startswith("right: ")
    base = gym.make("InvertedPendulum-v5").unwrapped
    wide = StartStateEnv(base, goal_states=[np.zeros(4)], is_success=lambda env: abs(env.state()[1]) < 1.0,
                         eval_starts={lvl: np.array([0.0, a, 0.0, 0.0]) for lvl, a in (("near", 0.07), ("mid", 0.1),
                                                                                       ("far", 0.14))})
    assert checks.start_state_api(wide) is False
    out = capsys.readouterr().out
    assert out.startswith("wrong: is_success holds at your far test start already"), out
