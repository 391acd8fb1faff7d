"""Environments of prcg-minimal, registered with Gymnasium on import.

Dependencies: gymnasium; envs.point_env, envs.kuka_envs and envs.pointmaze are imported lazily by gymnasium.make.
The paper's tasks have T_max = 10 steps (PRCG Sec. 5.1), applied by the TimeLimit wrapper of the registration; the
mazes keep Gymnasium-Robotics' time limits (U-maze 300, Medium 600, Large 800 steps).
"""
import gymnasium

_TASKS = {
    "prcg/Point-v0": "envs.point_env:PointEnv",
    "prcg/KukaGrasp-v0": "envs.kuka_envs:KukaGraspEnv",
    "prcg/KukaDoor-v0": "envs.kuka_envs:KukaDoorEnv",
    "prcg/KukaKey-v0": "envs.kuka_envs:KukaKeyEnv",
    "prcg/PointMaze-v0": "envs.pointmaze:make_env",
    "prcg/PointMazeMediumPark-v0": "envs.pointmaze:make_env",
    "prcg/PointMazeLarge-v0": "envs.pointmaze:make_env",
}
# the mazes keep Gymnasium-Robotics' own time limits; the Medium maze's success is parking (speed below 0.5)
_STEPS = {"prcg/PointMaze-v0": 300, "prcg/PointMazeMediumPark-v0": 600, "prcg/PointMazeLarge-v0": 800}
_KWARGS = {"prcg/PointMazeMediumPark-v0": {"maze": "medium", "park_speed": 0.5},
           "prcg/PointMazeLarge-v0": {"maze": "large"}}
for _env_id, _entry in _TASKS.items():
    if _env_id not in gymnasium.registry:  # guard: re-importing (or reloading) the package must not warn
        gymnasium.register(id=_env_id, entry_point=_entry, max_episode_steps=_STEPS.get(_env_id, 10),
                           kwargs=_KWARGS.get(_env_id, {}))
