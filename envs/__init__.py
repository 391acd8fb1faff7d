"""Environments of prcg-minimal, registered with Gymnasium on import.

Dependencies: gymnasium; envs.point_env, envs.kuka_envs and envs.pointmaze are imported lazily by gymnasium.make.
The paper's tasks have T_max = 10 steps (PRCG Sec. 5.1), applied by the TimeLimit wrapper of the registration; the
U-maze keeps the 300 steps of Gymnasium-Robotics' PointMaze_UMaze-v3.
"""
import gymnasium

_TASKS = {
    "prcg/Point-v0": "envs.point_env:PointEnv",
    "prcg/KukaGrasp-v0": "envs.kuka_envs:KukaGraspEnv",
    "prcg/KukaDoor-v0": "envs.kuka_envs:KukaDoorEnv",
    "prcg/KukaKey-v0": "envs.kuka_envs:KukaKeyEnv",
    "prcg/PointMaze-v0": "envs.pointmaze:make_env",
}
_STEPS = {"prcg/PointMaze-v0": 300}  # the maze's own time limit
for _env_id, _entry in _TASKS.items():
    if _env_id not in gymnasium.registry:  # guard: re-importing (or reloading) the package must not warn
        gymnasium.register(id=_env_id, entry_point=_entry, max_episode_steps=_STEPS.get(_env_id, 10))
