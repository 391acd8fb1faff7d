"""The six test experiments and best-of-m selection on the point task, with scripted policies."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from envs.point_env import PointEnv
from prcg_minimal import evaluate
from prcg_minimal.experiments import registry


def env():
    return gym.wrappers.TimeLimit(PointEnv(), max_episode_steps=10)


def straight(obs):  # heads straight for the goal: blocked by the wall from the far start
    return np.clip(obs[2:] / 0.35, -1, 1)


def still(obs):
    return np.zeros(2, np.float32)


def test_scripted_policies_score_as_expected():
    rates = evaluate.evaluate_policy(straight, env(), 4)
    assert rates[1] == rates[4] == 1.0 and rates[3] == 0.0  # near solved; far blocked by the wall
    assert set(evaluate.evaluate_policy(still, env(), 2).values()) == {0.0}


def test_select_best_uses_the_selection_seeds_and_picks_the_better_policy():
    best, scores = evaluate.select_best([still, straight, still], env(), 3)
    assert best == 1 and scores[1] > scores[0] == scores[2] == 0.0
    assert evaluate.SELECT_SEED != evaluate.TEST_SEED


@pytest.mark.parametrize("kw, match", [({"experiment": 7, "n_episodes": 1}, "experiment must be one of"),
                                       ({"experiment": 1, "n_episodes": 0}, "n_episodes must be >= 1")])
def test_bad_arguments_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        evaluate.run_experiment(still, env(), **kw)


@pytest.mark.parametrize("task", ["point", "grasp", "door", "key"])
def test_selection_episodes_share_no_episode_with_the_test_set(task):

    e = registry.env_fn_for(task)()
    test = np.concatenate([evaluate.experiment_starts(e, x, 100) for x in evaluate.EXPERIMENTS])
    sel = evaluate.selection_starts(e, 100)
    assert len(sel) == 300 and len(np.unique(sel, axis=0)) == 300
    # every selection start differs from every test start (its arm is perturbed and its generator is another)
    gap = np.abs(sel[:, None, :] - test[None, :, :]).max(-1)  # (300, n_test)
    assert gap.min() > 1e-6
    fixed = {x: evaluate.is_deterministic(e, x) for x in (1, 2, 3)}
    # door and key: a fixed experiment is one deterministic trial; grasp: the cube moves, so it is not
    assert all(fixed.values()) == (task in ("door", "key", "point"))
    if task == "grasp":
        f = evaluate.experiment_starts(e, 2, 50)
        assert np.ptp(f[:, :7], axis=0).max() == 0 and len(np.unique(f[:, 7:], axis=0)) == 50


def test_deterministic_experiment_is_one_trial():
    out = evaluate.experiment_outcomes(straight, env(), 1, 100)
    assert out.shape == (1,) and out[0]
    assert evaluate.experiment_outcomes(straight, env(), 4, 7).shape == (7,)
