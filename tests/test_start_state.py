"""envs/start_state.py: the start-state API on Gymnasium MuJoCo envs (round trips on two envs, the sparse reward,
the flattened goal-conditioned observation, bad input), alone in an empty folder, and under rcg.py as it is."""
from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
from conftest import ROOT
from gymnasium import spaces
from gymnasium.envs.mujoco.inverted_pendulum_v5 import InvertedPendulumEnv

from envs.start_state import StartStateEnv
from prcg_minimal import ppo, rcg


def _pendulum(**kw):
    base = gym.make("InvertedPendulum-v5").unwrapped
    upright = np.zeros(base.model.nq + base.model.nv)
    return StartStateEnv(base, goal_states=[upright], is_success=lambda env: abs(env.state()[1]) < 0.05, **kw)


def _double(**kw):
    base = gym.make("InvertedDoublePendulum-v5").unwrapped
    upright = np.zeros(base.model.nq + base.model.nv)
    return StartStateEnv(base, goal_states=[upright], is_success=lambda env: abs(env.state()[1:3]).max() < 0.05,
                         **kw)


@pytest.mark.parametrize("make", [_pendulum, _double])
def test_start_reset_get_start_round_trips(make):
    env = make()
    rng = np.random.default_rng(0)
    for _ in range(5):
        s = env.goal_starts()[0] + rng.uniform(-0.1, 0.1, env.start_dim)
        assert env.is_feasible(s)
        obs, info = env.reset(seed=1, options={"start": s})
        np.testing.assert_array_equal(env.get_start(), s)
        assert obs.shape == env.observation_space.shape and isinstance(info["is_success"], bool)
    env.close()


def test_the_reward_is_the_success_indicator_and_a_success_ends_the_episode():
    env = _pendulum()
    obs, info = env.reset(seed=0, options={"start": env.goal_starts()[0]})
    assert info["is_success"]
    obs, r, term, trunc, info = env.step(np.zeros(1, np.float32))
    assert info["is_success"] and r == 1.0 and term
    far = env.goal_starts()[0].copy()
    far[1] = 0.15  # the pole tilted well past the success band
    env.reset(seed=0, options={"start": far})
    obs, r, term, trunc, info = env.step(np.zeros(1, np.float32))
    assert not info["is_success"] and r == 0.0 and not term


def test_eval_start_and_feasibility():
    s0 = np.zeros(4)
    env = _pendulum(eval_starts={"near": s0, "mid": s0 + 0.05, "far": s0 + 0.1}, perturb_scale=0.02)
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(env.eval_start("mid", False, rng), s0 + 0.05)
    v = env.eval_start("far", True, rng)
    assert np.all(np.abs(v[:2] - 0.1) <= 0.02) and np.array_equal(v[2:], s0[2:] + 0.1)
    slider_limit = env.sim.model.jnt_range[0, 1]
    assert not env.is_feasible([slider_limit + 0.1, 0, 0, 0]) and not env.is_feasible([0, 0, 0])
    with pytest.raises(ValueError, match=re.escape("eval_start needs eval_starts={'near': s, 'mid': s, 'far': s}")):
        _pendulum().eval_start("near", False, rng)


class _GoalEnv(gym.Env):
    """A stand-in for a goal-conditioned MuJoCo env: set_state, data.qpos / qvel, a dict observation."""

    def __init__(self):
        class _M:
            nq, nv = 2, 2
            jnt_limited = np.zeros(1, bool)
            jnt_qposadr = np.zeros(1, int)
            jnt_range = np.zeros((1, 2))

        class _D:
            qpos, qvel = np.zeros(2), np.zeros(2)

        self.model, self.data, self.goal = _M(), _D(), np.array([0.5, -0.5])
        self.action_space = spaces.Box(-1, 1, (2,), np.float32)
        box = spaces.Box(-np.inf, np.inf, (4,), np.float64)
        self.observation_space = spaces.Dict({"observation": box, "achieved_goal": spaces.Box(-9, 9, (2,)),
                                              "desired_goal": spaces.Box(-9, 9, (2,))})

    def set_state(self, qpos, qvel):
        self.data.qpos, self.data.qvel = np.array(qpos), np.array(qvel)

    def _get_obs(self):
        return {"observation": np.concatenate([self.data.qpos, self.data.qvel]), "achieved_goal": self.data.qpos,
                "desired_goal": self.goal}

    def reset(self, *, seed=None, options=None):
        return self._get_obs(), {}

    def step(self, action):
        self.data.qpos = self.data.qpos + 0.1 * np.asarray(action)
        return self._get_obs(), 0.0, False, False, {}


def test_a_goal_conditioned_observation_is_flattened_observation_then_goal():
    g = _GoalEnv()
    env = StartStateEnv(g, goal_states=[np.r_[g.goal, 0, 0, g.goal]], extra_dim=2,
                        is_success=lambda e: np.linalg.norm(e.sim.data.qpos - e.sim.goal) < 0.1,
                        get_extra=lambda e: e.sim.goal, set_extra=lambda e, v: setattr(e.sim, "goal", np.array(v)))
    assert env.observation_space.shape == (6,) and env.start_dim == 6
    obs, info = env.reset(options={"start": [0, 0, 0, 0, 0.3, 0.3]})
    np.testing.assert_array_equal(obs, [0, 0, 0, 0, 0.3, 0.3])  # observation, then the desired goal
    np.testing.assert_array_equal(env.get_start(), [0, 0, 0, 0, 0.3, 0.3])
    assert not info["is_success"]
    env.step(np.array([1.0, -1.0], np.float32))
    np.testing.assert_allclose(env.get_start()[:2], [0.1, -0.1], atol=1e-6)  # the step moved the state it reads


@pytest.mark.parametrize("start, message", [
    (np.zeros(3), "start must have 4 numbers (qpos (2), qvel (2)); got 3"),
    (np.array([0.0, np.nan, 0.0, 0.0]), "start must be finite; got [0.0, nan, 0.0, 0.0]"),
])
def test_a_bad_start_gets_one_line_naming_the_problem(start, message):
    env = _pendulum()
    with pytest.raises(ValueError, match=re.escape(message)):
        env.reset(options={"start": start})


def test_an_env_without_set_state_is_refused():
    with pytest.raises(ValueError, match=re.escape("StartStateEnv needs a MuJoCo env with set_state(qpos, qvel); "
                                                   "CartPoleEnv has none")):
        StartStateEnv(gym.make("CartPole-v1"), goal_states=[np.zeros(4)], is_success=lambda e: False)


def test_rcg_grows_a_curriculum_on_a_wrapped_env_unchanged():
    env_fn = lambda: gym.wrappers.TimeLimit(_pendulum(), max_episode_steps=20)  # noqa: E731
    ln = rcg.RCGLearner(env_fn, ppo.PPOConfig.tiny(), rcg.RCGConfig.tiny(), np.random.SeedSequence(0))
    row = ln.collect(1)
    ln.update(1.0)
    assert row["steps"] == 256 and row["pool"] >= 1 and row["episodes"] > 1


def test_start_state_runs_alone_in_an_empty_folder(standalone):
    out = standalone(["envs/start_state.py"], (
        "import gymnasium as gym, numpy as np\n"
        "from start_state import StartStateEnv\n"
        "base = gym.make('InvertedPendulum-v5').unwrapped\n"
        "upright = np.zeros(base.model.nq + base.model.nv)\n"
        "env = gym.wrappers.TimeLimit(StartStateEnv(base, goal_states=[upright],\n"
        "    is_success=lambda env: abs(env.state()[1]) < 0.05, perturb_scale=0.05), max_episode_steps=50)\n"
        "obs, info = env.reset(seed=0, options={'start': upright})\n"
        "obs, reward, terminated, truncated, info = env.step(env.action_space.sample())\n"
        "assert info['is_success'] == bool(reward)\n"
        "print('ok', env.unwrapped.get_start().shape)\n"))
    assert out.strip().endswith("ok (4,)")


def test_the_readme_use_grows_its_curriculum_and_acts_with_the_copied_files_alone(standalone):
    readme = (ROOT / "README.md").read_text()
    start = readme.index("import os\nos.environ.setdefault(\"OPENBLAS_NUM_THREADS\"")
    code = readme[start: readme.index("```", start)]
    assert "iterations=10" in code
    code = code.replace("iterations=10", "iterations=6")
    check = ("far = evaluate.run_experiment(policies[best], env_fn(), 6, 20)\n"
             "goal = {tuple(g) for g in env.unwrapped.goal_starts()}\n"
             "outside = [s for s in pool if abs(s[1]) >= 0.05 and tuple(s) not in goal]\n"
             "print('CHECK', len(outside), far, env_fn().unwrapped.batched)\n")
    out = standalone(["prcg_minimal/swap.py", "prcg_minimal/rcg.py", "prcg_minimal/lanes.py", "prcg_minimal/ppo.py",
                      "prcg_minimal/evaluate.py", "envs/start_state.py"], code + check)
    assert "it 6/6 pool " in out  # the progress lines
    n_outside, far, batched = out.split("CHECK ")[1].split()
    assert batched == "True", out  # the README's env steps its lanes through mujoco.rollout
    assert int(n_outside) >= 50, out  # the pool left the success region
    # the reported model succeeds from tilted starts the goal states do not hold (an untrained actor: 0 of 20)
    assert float(far) >= 0.5, out
    assert "brought the pole upright: True" in out, out


def _base():
    return gym.make("InvertedPendulum-v5").unwrapped


@pytest.mark.parametrize("kw, message", [
    (dict(goal_states=[]), "goal_states must hold at least one start (a list of [qpos, qvel] vectors); got []"),
    (dict(goal_states=np.zeros((0, 4))), "goal_states must hold at least one start"),
    (dict(goal_states=None), "goal_states must hold at least one start (a list of [qpos, qvel] vectors); got None"),
    (dict(is_success=None), "is_success must be a function env -> bool (your success predicate); got None"),
    (dict(is_success=True), "is_success must be a function env -> bool (your success predicate); got True"),
    (dict(start_sampler=3), "start_sampler must be a function or None; got 3"),
    (dict(goal_states=[[5.0, 0.0, 0.0, 0.0]]), "goal_states[0] puts joint 'slider' at 5, outside its range [-1, 1]"),
    (dict(goal_states=[np.zeros(4), np.zeros(3)]), "goal_states[1] must have 4 numbers (qpos (2), qvel (2)); got 3"),
    (dict(perturb_scale="0.05"), "perturb_scale must be a finite number >= 0; got '0.05'"),
    (dict(perturb_scale=True), "perturb_scale must be a finite number >= 0; got True"),
    (dict(eval_starts={"far": np.zeros(4)}), "eval_starts must be None or a dict of one start per level ('near', "
     "'mid', 'far'); got"),
    (dict(eval_starts=[np.zeros(4)] * 3), "eval_starts must be None or a dict of one start per level"),
    (dict(eval_starts={"near": np.zeros(4), "mid": np.zeros(4), "far": np.zeros(5)}),
     "eval_starts['far'] must have 4 numbers (qpos (2), qvel (2)); got 5"),
    (dict(is_success=lambda: True), "is_success must be a function env -> bool, called with this StartStateEnv; at "
     "goal_states[0] it raised TypeError"),
    (dict(is_success=lambda e: e.state()[1] > 0.5), "goal_states[0] does not satisfy is_success: RCG grows its "
     "curriculum from the goal states"),
])
def test_bad_wrapper_arguments_are_refused_at_construction(kw, message):
    args = {"goal_states": [np.zeros(4)], "is_success": lambda e: abs(e.state()[1]) < 0.05, **kw}
    with pytest.raises(ValueError, match=re.escape(message)):
        StartStateEnv(_base(), **args)


@pytest.mark.parametrize("env", [3, "InvertedPendulum-v5", None])
def test_a_non_env_is_refused(env):
    with pytest.raises(ValueError, match=r"env must be a Gymnasium env \(gym.make\(...\)\); got "):
        StartStateEnv(env, goal_states=[np.zeros(4)], is_success=lambda e: False)


def test_a_start_outside_a_limited_joint_is_refused_and_infeasible():
    env = _pendulum()
    s = np.array([0.0, 2.0, 0.0, 0.0])  # the hinge's range is [-pi/2, pi/2]
    assert not env.is_feasible(s)
    with pytest.raises(ValueError, match=re.escape("start puts joint 'hinge' at 2, outside its range [-1.571, 1.571]")):
        env.reset(options={"start": s})
    picky = _pendulum(is_feasible=lambda s: True)  # a predicate of the user's own does not lift the joint ranges
    assert not picky.is_feasible(s)


def test_dense_reward_terms_of_the_inner_env_are_dropped():
    base = gym.make("Reacher-v5").unwrapped
    env = StartStateEnv(base, goal_states=[np.zeros(base.model.nq + base.model.nv)],
                        is_success=lambda e: bool(np.all(e.state() == 0)))  # the goal state alone
    env.reset(seed=0, options={"start": env.goal_starts()[0]})
    _, reward, _, _, info = env.step(env.action_space.sample())
    assert reward == 0.0 and not any(k.startswith("reward") for k in info) and info["is_success"] is False


def test_an_episode_at_an_unasked_goal_warns_once_that_a_baseline_learns_nothing_there():
    import warnings
    env, a = _pendulum(), np.zeros(1, np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=0)  # RCG seeds its env so, then names a start before every episode: no warning
        env.reset(seed=1, options={"start": np.zeros(4)})
        env.step(a)
    env.reset(seed=2)
    with pytest.warns(RuntimeWarning, match="an episode began at a goal state"):
        env.step(a)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=3)
        env.step(a)  # once


# --- many states at once: batch_step through mujoco.rollout -------------------------------------------------
PENDULUM_FALLS = lambda env: abs(env.state()[1]) > 0.2  # noqa: E731  (InvertedPendulum-v5's own termination)


def test_batch_step_is_step_for_every_lane():
    """Each row of batch_step is what reset-then-step gives from that state: state, observation, reward,
    termination (the pole falling, or a success) and success, on states near and far from the goal."""
    env, ref = _pendulum(is_terminal=PENDULUM_FALLS), _pendulum()
    rng = np.random.default_rng(3)
    states = rng.uniform([-0.5, -0.25, -1, -1], [0.5, 0.25, 1, 1], (64, 4))
    actions = rng.uniform(-3, 3, (64, 1)).astype(np.float32)
    new, obs, rew, term, succ = env.batch_step(states, actions)
    np.testing.assert_allclose(env.batch_obs(states), [ref.reset(options={"start": s})[0] for s in states])
    for i, (s, a) in enumerate(zip(states, actions)):
        ref.reset(options={"start": s})
        o, r, te, _, info = ref.step(a)
        np.testing.assert_allclose(new[i], ref.get_start(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(obs[i], o, rtol=1e-12, atol=1e-12)
        assert (rew[i], term[i], succ[i]) == (r, te, info["is_success"])
    assert term.any() and (~term).any() and succ.any()  # the sample holds every case


def test_batch_feasible_is_is_feasible_row_by_row():
    env = _pendulum(is_feasible=lambda s: s[0] < 0.3)
    rows = np.array([[0.0, 0.0, 0, 0], [0.0, 2.0, 0, 0], [0.0, np.nan, 0, 0], [0.5, 0.0, 0, 0], [-0.5, -1.5, 1, 1]])
    assert env.batch_feasible(rows).tolist() == [env.is_feasible(s) for s in rows] == [True, False, False, False,
                                                                                         True]


def test_a_wrong_is_terminal_is_refused_at_construction():
    with pytest.raises(ValueError, match=r"is_terminal given, but it says terminated=False where step\(\) says "
                                         r"True on a random walk from goal_states\[0\], step \d+: is_terminal must "
                                         r"be the inner env's own termination"):
        _pendulum(is_terminal=lambda env: False)


class _ClippedPendulum(InvertedPendulumEnv):
    """A step that does more than MuJoCo's physics: it clips the velocities afterwards (as a maze's point does)."""

    def step(self, action):
        out = super().step(action)
        self.set_state(self.data.qpos.copy(), np.clip(self.data.qvel, -0.05, 0.05))
        return out


def test_a_step_that_is_more_than_physics_cannot_be_batched():
    base = _ClippedPendulum()
    with pytest.raises(ValueError, match=r"batch_step \(mujoco.rollout\) reached another state or observation than "
                                         r"step\(\) on a random walk from goal_states\[0\], step 0: the inner "
                                         r"step\(\) does more than MuJoCo's physics"):
        StartStateEnv(base, goal_states=[np.zeros(4)], is_success=lambda e: abs(e.state()[1]) < 0.05,
                      is_terminal=PENDULUM_FALLS)
    assert not StartStateEnv(base, goal_states=[np.zeros(4)], is_success=lambda e: True).batched  # unbatched: fine


def test_batching_is_opt_in_and_refused_with_extra_numbers():
    assert not _pendulum().batched and _pendulum(is_terminal=PENDULUM_FALLS).batched
    with pytest.raises(RuntimeError, match=r"batch_step needs is_terminal"):
        _pendulum().batch_step(np.zeros((1, 4)), np.zeros((1, 1)))
    with pytest.raises(ValueError, match=r"is_terminal \(batched stepping\) needs extra_dim 0"):
        _pendulum(is_terminal=PENDULUM_FALLS, extra_dim=1, get_extra=lambda e: [0.0], set_extra=lambda e, v: None)
    with pytest.raises(ValueError, match=r"is_terminal must be a function or None; got 1"):
        _pendulum(is_terminal=1)
