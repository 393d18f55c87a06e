"""Gymnasium environments of the grasping domains (``import pipeline.env`` registers them).

``gymnasium.make("qdgrasp/Grasp-v0", robot="kuka_wsg50", object="power_drill")``: see
:class:`pipeline.env.grasp.GraspEnv`. The environment ends its episodes itself (at
``env.unwrapped.horizon`` control steps, the length of a demonstration), so no ``TimeLimit``
is registered; pass ``max_episode_steps`` to ``make`` where a caller wants one.
"""

from __future__ import annotations

import gymnasium as gym

ENV_ID = "qdgrasp/Grasp-v0"

if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="pipeline.env.grasp:GraspEnv")


def episode_steps(robot: str) -> int:
    """Control steps of one episode of ``robot`` (its demonstrations' length)."""
    from pipeline.sim.evaluation import HOLD_CONTROL_STEPS
    from pipeline.sim.robot_config import load_robot_config

    return load_robot_config(robot).control_steps + HOLD_CONTROL_STEPS
