"""The notebooks' exercise checks (notebooks/checks.py): each passes its reference solution and fails a wrong
answer with the reason; an unanswered exercise fails without an error."""
import sys

import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "notebooks"))
import checks  # noqa: E402

# (check, keyword arguments, the reference answer, a wrong answer, a phrase of the reason printed)
CASES = [
    (checks.clip_objective, {}, 1.2, 1.5, "the clip caps the gain"),
    (checks.clip_objective, {"ratio": 0.7, "adv": 1.0}, 0.7, 0.8, "does not bind"),
    (checks.start_length, {"task": "grasp"}, 10, 7, "the grasp start is 10 numbers"),
    (checks.start_length, {"task": "door"}, 7, 10, "the door start is 7 numbers"),
    (checks.kept_by_filter, {}, [2], [1, 2, 3], "the band is strict"),
    (checks.kept_before_after_swap, {}, (False, True), (True, True), "judged by the partner's estimate"),
    (checks.reported_test_score, {}, 0.5, 0.9, "which the protocol forbids"),
    (checks.swaps_per_learner, {}, 5, 10, "exactly one pair: 5"),
    (checks.swaps_per_learner, {"iterations": 100, "K": 5}, 20, 10, "exactly one pair: 20"),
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


def test_an_unanswered_exercise_says_so(capsys):
    assert checks.kept_by_filter(None) is False
    assert "not answered yet" in capsys.readouterr().out


def test_the_start_state_check_passes_a_wrapped_env_and_fails_a_bare_one(capsys):
    import gymnasium as gym
    import numpy as np

    from envs.start_state import StartStateEnv
    base = gym.make("Hopper-v5").unwrapped
    wrapped = StartStateEnv(base, goal_states=[np.concatenate([base.init_qpos, base.init_qvel])],
                            is_success=lambda env: env.state()[0] > 1.0)
    assert checks.start_state_api(wrapped) is True
    assert capsys.readouterr().out.startswith("right: ")
    assert checks.start_state_api(gym.make("Hopper-v5")) is False
    out = capsys.readouterr().out
    assert out.startswith("wrong: HopperEnv has no goal_starts") and "wrap it in StartStateEnv" in out, out
