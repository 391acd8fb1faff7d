"""KUKA tasks: Gymnasium API, FK parity with PyBullet, start-state API, both fidelities, robustness.

Physics-mode tests run only a few short episodes (a physics step costs ~4 ms).
"""
import importlib
import resource

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs import kuka_envs as ke
from envs.kuka_envs import KukaConfig, KukaDoorEnv, KukaGraspEnv, KukaKeyEnv, fk

TASKS = [KukaGraspEnv, KukaDoorEnv, KukaKeyEnv]
IDS = ["grasp", "door", "key"]


@pytest.mark.parametrize("fidelity", ["kinematic", "physics"])
@pytest.mark.parametrize("cls", TASKS, ids=IDS)
def test_check_env(cls, fidelity):
    env = cls(fidelity=fidelity)
    check_env(env, skip_render_check=True)
    env.close()


def test_registration_time_limit_and_guard():
    importlib.reload(envs)  # registering twice must not raise or warn
    for env_id in ("prcg/KukaGrasp-v0", "prcg/KukaDoor-v0", "prcg/KukaKey-v0"):
        assert gym.spec(env_id).max_episode_steps == 10
    env = gym.make("prcg/KukaGrasp-v0")
    env.reset(seed=0)
    trunc, n = False, 0
    while not trunc:
        _, _, term, trunc, _ = env.step(np.zeros(7, np.float32))
        assert not term
        n += 1
    assert n == 10
    env.close()


def test_fk_matches_pybullet():
    env = KukaGraspEnv(fidelity="physics")
    rng = np.random.default_rng(0)
    qs = rng.uniform(ke.Q_LOW, ke.Q_HIGH, size=(30, 7))
    frames = fk(qs)  # (30, 7, 4, 4), one batched call
    for q, T in zip(qs, frames, strict=True):
        env.q = q
        env._pose_world()
        for link in range(7):
            s = p.getLinkState(env._robot, link, computeForwardKinematics=True, physicsClientId=env._cid)
            np.testing.assert_allclose(T[link, :3, 3], s[4], atol=1e-5)
            R = np.array(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)
            np.testing.assert_allclose(T[link, :3, :3], R, atol=1e-5)
    env.close()


@pytest.mark.parametrize("cls", TASKS, ids=IDS)
def test_batch_step_matches_step_loop(cls):
    """Parity: the lockstep batch_step of rcg.py against one env stepped state by state."""
    env, batch = cls(), cls()
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    starts = np.stack([env.goal_starts()[0], env.eval_start("near", False), env.eval_start("far", True, rng)]
                      + [env.goal_starts()[-1]])
    phys = cls(fidelity="physics")
    assert batch.batched and not phys.batched
    obs0 = env.reset(options={"start": starts[0], "keep_object": True})[0]
    np.testing.assert_allclose(batch.batch_obs(starts)[0], obs0, atol=1e-6)
    s, n_term = starts, 0
    for _ in range(12):
        a = rng.uniform(-1, 1, (len(s), 7)).astype(np.float32)
        nxt, obs, r, term, succ = batch.batch_step(s, a)
        for i in range(len(s)):
            env.reset(options={"start": s[i], "keep_object": True})
            o_i, r_i, term_i, _, info = env.step(a[i])
            np.testing.assert_allclose(nxt[i], env.get_start(), atol=1e-12)
            np.testing.assert_allclose(obs[i], o_i, atol=1e-6)
            assert (r[i], term[i], succ[i]) == (r_i, term_i, info["is_success"])
        s, n_term = nxt, n_term + term.sum()
    assert n_term >= 1  # the goal starts attempt at once: the predicate path is exercised
    with pytest.raises(ValueError, match=r"action must have shape \(4, 7\)"):
        batch.batch_step(s, np.zeros((4, 6)))
    with pytest.raises(RuntimeError, match="batch_step needs fidelity='kinematic'"):
        phys.batch_step(s, np.zeros((4, 7)))
    phys.close()


def test_render_rgb_array_both_fidelities():
    for fid in ("kinematic", "physics"):
        env = KukaDoorEnv(render_mode="rgb_array", cfg=KukaConfig(fidelity=fid, render_size=(48, 64)))
        env.reset(seed=0)
        img = env.render()
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 1.0
        env.close()
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array'"):
        KukaGraspEnv(render_mode="human")


@pytest.mark.parametrize("fidelity", ["kinematic", "physics"])
@pytest.mark.parametrize("cls", TASKS, ids=IDS)
def test_start_round_trip(cls, fidelity):
    env = cls(fidelity=fidelity)
    env.reset(seed=1, options={"start": env.eval_start("mid", True), "keep_object": True})
    for _ in range(2):
        env.step(np.full(7, 0.3, np.float32))
    s = env.get_start()
    assert s.dtype == np.float64 and s.shape == (env.start_dim,)
    obs_a = env._obs()
    obs_b, _ = env.reset(options={"start": s, "keep_object": True})
    np.testing.assert_allclose(obs_b, obs_a, atol=1e-6)
    np.testing.assert_allclose(env.get_start(), s, atol=1e-12)
    env.close()


@pytest.mark.parametrize("fidelity", ["kinematic", "physics"])
def test_same_seed_same_episode(fidelity):
    def episode(seed):
        env = KukaGraspEnv(fidelity=fidelity)
        env.action_space.seed(seed)
        out = [env.reset(seed=seed)[0]]
        for _ in range(4 if fidelity == "physics" else 10):
            out.append(env.step(env.action_space.sample())[0])
        env.close()
        return np.array(out)

    np.testing.assert_array_equal(episode(3), episode(3))
    assert not np.array_equal(episode(3), episode(4))


@pytest.mark.parametrize("cls", TASKS, ids=IDS)
def test_goal_starts_succeed_and_home_never(cls):
    kin, phys = cls(), cls(fidelity="physics")
    wins = []
    for s in kin.goal_starts():
        kin.reset(options={"start": s, "keep_object": True})
        _, r, term, _, info = kin.step(np.zeros(7, np.float32))
        assert r == 1.0 and term and info["is_success"]
        phys.reset(options={"start": s, "keep_object": True})
        wins.append(phys.step(np.zeros(7, np.float32))[1] == 1.0)
    assert np.mean(wins) >= 0.9
    for env in (kin, phys):
        env.reset(seed=0, options={"start": env.eval_start("far", False), "keep_object": True})
        for _ in range(10 if env is kin else 3):
            _, r, term, _, info = env.step(np.zeros(7, np.float32))
            assert r == 0.0 and not term and not info["is_success"]
    phys.close()


def test_kinematic_collision_shortens_or_rejects_move():
    env = KukaGraspEnv()
    env.reset(seed=0, options={"start": env.goal_starts()[0], "keep_object": True})
    q0 = env.q.copy()
    a = np.zeros(7, np.float32)
    a[1] = 1.0  # shoulder down: the fingertips would go through the table
    env.step(a)
    np.testing.assert_array_equal(env.q, q0)
    env.reset(options={"start": env.eval_start("near", False), "keep_object": True})
    dq = []
    for _ in range(6):  # shoulder down, again and again: the last moves stop short of the table
        q = env.q.copy()
        env.step(a)
        dq.append(env.q[1] - q[1])
        assert env.is_feasible(env.get_start())
    assert all(-1e-12 <= d <= 0.2 + 1e-12 for d in dq) and any(1e-6 < d < 0.2 - 1e-6 for d in dq), dq
    s = env.goal_starts()[0].copy()
    s[1] += 0.2
    assert not env.is_feasible(s)
    with pytest.raises(ValueError, match="infeasible"):
        env.reset(options={"start": s, "keep_object": True})


def test_random_steps_no_nan_and_always_feasible():
    rng = np.random.default_rng(0)
    for cls, n in zip(TASKS, (4000, 3000, 3000), strict=True):
        env, checker = cls(), cls()  # checker: another state, so is_feasible really re-checks the geometry
        env.reset(seed=0)
        for t in range(n):
            obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 7).astype(np.float32))
            assert obs.dtype == np.float32 and np.all(np.isfinite(obs)) and r in (0.0, 1.0)
            assert checker.is_feasible(env.get_start())
            if term or t % 10 == 9:
                env.reset()


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_create_close_cycles_do_not_grow_memory():
    def cycle(fidelity, n):
        for i in range(n):
            env = TASKS[i % 3](fidelity=fidelity)
            env.reset(seed=i)
            env.step(np.zeros(7, np.float32))
            env.close()

    cycle("kinematic", 10)
    cycle("physics", 6)  # warm-up: imports, caches, allocator pools
    m0 = _rss_mb()
    cycle("kinematic", 200)
    cycle("physics", 30)
    assert _rss_mb() - m0 < 25.0


def test_resets_in_physics_do_not_grow_memory():
    env = KukaKeyEnv(fidelity="physics")  # the key re-creates its gripper constraint on every reset
    for _ in range(20):
        env.reset(options={"start": env.goal_starts()[0], "keep_object": True})
    m0 = _rss_mb()
    for _ in range(300):
        env.reset(options={"start": env.goal_starts()[0], "keep_object": True})
    assert _rss_mb() - m0 < 5.0
    env.close()


def test_two_envs_are_independent():
    a, b = KukaGraspEnv(fidelity="physics"), KukaGraspEnv(fidelity="physics")
    a.reset(seed=0)
    b.reset(seed=1, options={"start": a.eval_start("near", False), "keep_object": True})
    sb = b.get_start()
    for _ in range(3):
        a.step(np.ones(7, np.float32))
    b.step(np.zeros(7, np.float32))
    np.testing.assert_allclose(b.get_start()[:7], sb[:7], atol=0.02)  # b only settles under zero action
    assert np.abs(a.get_start()[:7] - a.HOME_Q).max() > 0.3
    a.close()
    b.close()


@pytest.mark.parametrize("cls", TASKS, ids=IDS)
def test_eval_starts_ordered_and_feasible(cls):
    env = cls()
    env.reset(seed=0)
    dist = []
    for lv in ("near", "mid", "far"):
        env.reset(options={"start": env.eval_start(lv, False), "keep_object": True})
        dist.append(np.linalg.norm(env._obs()[13:16]))  # target - ee
    assert dist[0] < dist[1] < dist[2]
    rng = np.random.default_rng(0)
    v = [env.eval_start("far", True, rng) for _ in range(20)]
    assert all(env.is_feasible(s) for s in v)
    assert 0 < np.abs(np.array(v)[:, :7] - env.eval_start("far", False)[:7]).max() <= env.cfg.perturbation
    np.testing.assert_array_equal(env.eval_start("mid", True, np.random.default_rng(5)),
                                  env.eval_start("mid", True, np.random.default_rng(5)))
    with pytest.raises(ValueError, match="level must be one of"):
        env.eval_start("middle", False)


def test_bad_inputs():
    env = KukaGraspEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"start must have shape \(10,\) = 7 joint angles \+ cube x, y, yaw"):
        env.reset(options={"start": np.zeros(7), "keep_object": True})
    with pytest.raises(ValueError, match="start must be finite"):
        env.reset(options={"start": np.full(10, np.nan), "keep_object": True})
    s = env.goal_starts()[0].copy()
    s[0] = 3.5  # beyond the joint limit
    with pytest.raises(ValueError, match="infeasible"):
        env.reset(options={"start": s, "keep_object": True})
    with pytest.raises(ValueError, match=r"action must have shape \(7,\)"):
        env.step(np.zeros(6, np.float32))
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.full(7, np.nan, np.float32))
    with pytest.raises(ValueError, match="fidelity must be 'kinematic' or 'physics'"):
        KukaGraspEnv(fidelity="fast")
    with pytest.raises(ValueError, match="contradicts cfg.fidelity"):
        KukaGraspEnv(fidelity="physics", cfg=KukaConfig())
    with pytest.raises(ValueError, match="substeps must be in"):
        KukaConfig(substeps=0)


def test_module_runs_standalone(standalone):
    out = standalone(["envs/kuka_envs.py"], """
import numpy as np
from kuka_envs import KukaGraspEnv, KukaDoorEnv, KukaKeyEnv
for cls in (KukaGraspEnv, KukaDoorEnv, KukaKeyEnv):
    for fid in ("kinematic", "physics"):
        env = cls(fidelity=fid)
        env.reset(seed=0, options={"start": env.goal_starts()[0], "keep_object": True})
        print(cls.__name__, fid, env.step(np.zeros(7, np.float32))[1])
        env.close()
""")
    assert out.count(" 1.0") == 6, out


def test_observation_layout_oracle():
    """At the key's goal pose (found by IK with the gripper straight down) the ee Euler angles are ~0, and the
    relative target entries are the keyhole minus the tool point, as the docstring lays them out."""
    env = KukaKeyEnv()
    obs, _ = env.reset(options={"start": env.goal_starts()[0], "keep_object": True})
    T = fk(env.GOAL_Q)[0, 6]
    tool = T[:3, 3] + T[:3, :3] @ ke.TOOL
    np.testing.assert_allclose(obs[:7], env.GOAL_Q, atol=1e-6)
    np.testing.assert_allclose(obs[7:10], tool, atol=1e-6)
    np.testing.assert_allclose(obs[10:13], 0.0, atol=2e-3)
    np.testing.assert_allclose(obs[13:16], env.hole - tool, atol=1e-6)
    np.testing.assert_allclose(obs[13:16], [0, 0, -(env.KEY_TIP + 0.005)], atol=1e-4)  # rim: 5 mm below tip
    np.testing.assert_allclose(obs[16:19], 0.0, atol=2e-3)


def _ray(env, a, b):
    hit = p.rayTest(list(a), list(b), physicsClientId=env._cid)[0]
    return hit[0], np.array(hit[3])


def test_kinematic_geometry_matches_the_pybullet_world():
    """Rays in the physics world hit the objects where the kinematic collision boxes say they are."""
    grasp = KukaGraspEnv(fidelity="physics")
    grasp.reset(options={"start": grasp.eval_start("far", False), "keep_object": True})  # the arm is far above the cube
    c = grasp._cube(grasp.obj[None])[0][0]
    body, pt = _ray(grasp, c + [0, 0, 0.3], c - [0, 0, 0.3])
    assert body == grasp._cube_id and abs(pt[2] - (ke.TABLE_TOP + 2 * grasp.HALF)) < 1e-3
    body, pt = _ray(grasp, c + [0.1, 0.1, 0.3], c + [0.1, 0.1, -0.3])  # beside the cube: the table top
    assert body == grasp._table and abs(pt[2] - ke.TABLE_TOP) < 1e-3
    door = KukaDoorEnv(fidelity="physics")
    door.reset(options={"start": door.eval_start("far", False), "keep_object": True})
    for off, depth in ((np.zeros(3), -0.01), (door.u * 0.03 + [0, 0, 0.05], door.STANDOFF)):
        body, pt = _ray(door, door.knob + off - door.n * 0.3, door.knob + off + door.n * 0.3)
        assert body == door._door and abs((pt - door.knob - off) @ door.n - depth) < 1e-3
    key = KukaKeyEnv(fidelity="physics")
    key.reset(options={"start": key.eval_start("far", False), "keep_object": True})
    h = key.hole
    body, pt = _ray(key, h + [0, 0, 0.05], h - [0, 0, 0.3])  # straight down the hole: the table below it
    assert body == key._table and abs(pt[2] - ke.TABLE_TOP) < 1e-3
    assert abs(h[2] - key.DEPTH - ke.TABLE_TOP) < 1e-3  # the table is the hole's floor
    body, pt = _ray(key, h + [0.05, 0, 0.05], h + [0.05, 0, -0.3])  # onto the block beside the hole: the rim
    assert body not in (key._table, key._key) and abs(pt[2] - h[2]) < 1e-3
    for env in (grasp, door, key):
        env.close()


@pytest.mark.parametrize("fidelity", ["kinematic", "physics"])
def test_grasp_cube_drawn_at_every_reset_in_the_papers_square(fidelity):
    env = KukaGraspEnv(fidelity=fidelity)
    goal = env.goal_starts()[0]
    cubes = []
    for i in range(40 if fidelity == "kinematic" else 8):
        env.reset(seed=i, options={"start": goal})  # the arm stays, the cube is drawn anew
        np.testing.assert_array_equal(env.q, goal[:7])
        cubes.append(env.obj.copy())
        assert env.is_feasible(env.get_start())
    c = np.array(cubes)
    assert len(np.unique(c, axis=0)) == len(c)
    assert (c[:, 0] >= 0.45).all() and (c[:, 0] <= 0.55).all() and (np.abs(c[:, 1]) <= 0.05).all()
    assert (np.abs(c[:, 2]) <= np.pi).all()
    if fidelity == "kinematic":
        assert np.ptp(c[:, 0]) > 0.06 and np.ptp(c[:, 1]) > 0.06 and np.ptp(c[:, 2]) > 4.0
        # the lockstep path's draw: the same region, from the generator it is handed
        d = env.draw_objects(np.repeat(goal[None], 500, 0), np.random.default_rng(0))
        np.testing.assert_array_equal(d[:, :7], np.repeat(goal[None, :7], 500, 0))
        assert (d[:, 7] >= 0.45).all() and (d[:, 7] <= 0.55).all() and np.abs(d[:, 8]).max() <= 0.05
        # with random_object=False a start's cube is kept
        fixed = KukaGraspEnv(cfg=KukaConfig(random_object=False))
        fixed.reset(seed=0, options={"start": goal})
        np.testing.assert_array_equal(fixed.get_start(), goal)
    env.close()
