"""The six test experiments of PRCG (Sec. 5.2, Table 2), the selection episodes, and best-of-m selection.

Project dependencies: none (numpy; a policy is any callable obs -> action, e.g. ppo.numpy_policy(actor)).
Environment contract: eval_start(level, variable, rng), reset(options={"start": s, "keep_object": True}),
info["is_success"].

                 Near            Middle (Mid)     Far
    Fixed (F)    Experiment 1    Experiment 2     Experiment 3
    Variable (V) Experiment 4    Experiment 5     Experiment 6

Each experiment: N episodes from env.eval_start(level, variable, rng), the mean action (no exploration noise),
success = info["is_success"] at the episode's end. "Fixed" fixes the arm, not the world: where the task draws
its object anew (the grasp cube), a fixed experiment is still N different episodes. Where the start is the same
whatever the generator (door and key Experiments 1-3: fixed arm, fixed target) the episode is deterministic, so
the experiment is ONE trial (n = 1): a policy solves it or not, and a method's score there is "seeds solved out
of S".

Selection apart from the test set, by construction:
    test episodes       experiment e, episode i: the i-th start drawn from rng(TEST_SEED + 1000 e)
    selection episodes  VARIABLE starts only (perturbed arm, and a new object where the task draws one) at
                        near, mid and far, drawn from rng(SELECT_SEED + 1000 level): never a fixed test
                        start (those are unperturbed), never a start of the test generators
The best of m (PRCG Sec. 4.2) is chosen on the selection episodes alone; the test episodes only report.
"""
from __future__ import annotations

import numpy as np

EXPERIMENTS = {1: ("near", False), 2: ("mid", False), 3: ("far", False),
               4: ("near", True), 5: ("mid", True), 6: ("far", True)}
LEVELS = ("near", "mid", "far")
SELECT_EPISODES = 100  # selection episodes per level of a best-of-m choice: the export's, evaluate's, render's
TEST_SEED, SELECT_SEED = 10**6, 2 * 10**6


def is_deterministic(env, experiment: int) -> bool:
    """True where the experiment's start does not depend on the generator (a fixed arm and a fixed target)."""
    level, variable = EXPERIMENTS[experiment]
    base = env.unwrapped
    a = base.eval_start(level, variable, np.random.default_rng(1))
    return bool(np.array_equal(a, base.eval_start(level, variable, np.random.default_rng(2))))


def experiment_starts(env, experiment: int, n_episodes: int, seed: int = TEST_SEED) -> np.ndarray:
    """(n, start_dim) the experiment's test starts in episode order; n = 1 for a deterministic experiment."""
    if experiment not in EXPERIMENTS:
        raise ValueError(f"experiment must be one of {sorted(EXPERIMENTS)}; got {experiment!r}")
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1; got {n_episodes}")
    level, variable = EXPERIMENTS[experiment]
    n = 1 if is_deterministic(env, experiment) else n_episodes
    rng = np.random.default_rng(seed + 1000 * experiment)
    return np.stack([env.unwrapped.eval_start(level, variable, rng) for _ in range(n)])


def selection_starts(env, n_per_level: int, seed: int = SELECT_SEED) -> np.ndarray:
    """(3 n_per_level, start_dim) variable starts at near, mid, far from the selection generators."""
    if n_per_level < 1:
        raise ValueError(f"n_per_level must be >= 1; got {n_per_level}")
    out = []
    for k, level in enumerate(LEVELS):
        rng = np.random.default_rng(seed + 1000 * k)
        out += [env.unwrapped.eval_start(level, True, rng) for _ in range(n_per_level)]
    return np.stack(out)


def run_episodes(policy, env, starts: np.ndarray, seed: int) -> np.ndarray:
    """(n,) bool: success of one episode of `policy` from each start, exactly as the start says (its object too).
    env: wrapped with its time limit. Episode i resets with seed + i (the env's own draws, if any, repeat)."""
    low, high = env.action_space.low, env.action_space.high
    wins = np.zeros(len(starts), dtype=bool)
    for i, start in enumerate(starts):
        obs, info = env.reset(seed=seed + i, options={"start": start, "keep_object": True})
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(np.clip(policy(np.asarray(obs, np.float32)), low, high))
            done = term or trunc
        wins[i] = bool(info.get("is_success", False))
    return wins


def experiment_outcomes(policy, env, experiment: int, n_episodes: int, seed: int = TEST_SEED) -> np.ndarray:
    """(n,) bool outcomes of the experiment's test episodes (n = 1 where it is deterministic)."""
    return run_episodes(policy, env, experiment_starts(env, experiment, n_episodes, seed), seed + 1000 * experiment)


def run_experiment(policy, env, experiment: int, n_episodes: int, seed: int = TEST_SEED) -> float:
    """Success rate of `policy` on one experiment (env: wrapped with its time limit)."""
    return float(experiment_outcomes(policy, env, experiment, n_episodes, seed).mean())


def evaluate_policy(policy, env, n_episodes: int, seed: int = TEST_SEED, experiments=tuple(EXPERIMENTS)) -> dict:
    """{experiment: success rate} for the given experiments."""
    return {e: run_experiment(policy, env, e, n_episodes, seed) for e in experiments}


def selection_score(policy, env, n_per_level: int) -> float:
    """Mean success on the selection episodes (never a test episode)."""
    starts = selection_starts(env, n_per_level)
    return float(run_episodes(policy, env, starts, SELECT_SEED).mean())


def select_best(policies: list, env, n_per_level: int) -> tuple[int, list]:
    """Index of the best policy by its selection score, and every policy's score. Ties go to the lowest index."""
    scores = [selection_score(p, env, n_per_level) for p in policies]
    return int(np.argmax(scores)), scores
