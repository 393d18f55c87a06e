"""``qdgrasp/Grasp-v0``: a demonstration's actions replay through the environment exactly, the
environment passes Gymnasium's own checker, and resets place the object where asked."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pipeline.env  # noqa: F401 - registers qdgrasp/Grasp-v0
from pipeline.env import ENV_ID, episode_steps
from pipeline.sim.evaluation import evaluate
from tests.sim.grasps import GRASPS, WAYPOINT_GRASPS

pytestmark = pytest.mark.slow  # real physics


@pytest.mark.parametrize("robot, obj", [("kuka_wsg50", "power_drill"), ("kuka_allegro", "mug"),
                                        ("franka_panda", "mug"), ("so101", "golf_ball")])
def test_a_demonstrations_actions_replayed_through_the_env_reproduce_the_grasp(robot, obj):
    env = gym.make(ENV_ID, robot=robot, object=obj)
    _assert_replays(env.unwrapped, robot, obj)
    env.close()


def _assert_replays(env, robot: str, obj: str, options: dict | None = None) -> None:
    """The demo of ``obj``'s committed grasp, its actions stepped through ``env`` after a reset
    with ``options``, gives the demo's states bit for bit and succeeds."""
    obs, info = env.reset(options={**(options or {}), "primitive": 0})
    world = env.world
    # The robots added as data grasp under the fast protocol's closing at waypoint 2: the
    # gripper command in the actions carries it, the env needs no rule of its own.
    waypoint = (robot, obj) in WAYPOINT_GRASPS
    genome = (WAYPOINT_GRASPS if waypoint else GRASPS)[(robot, obj)]
    result = evaluate(world, np.array(genome), record=True,
                      closing="waypoint" if waypoint else "touch")
    demo = result.trajectory
    actions = np.column_stack([demo["arm_targets"], demo["gripper_closed"]])
    assert result.success and len(actions) == episode_steps(robot)

    obs, info = env.reset(options={**(options or {}), "primitive": result.primitive})
    assert info["object"] == obj
    rewards = []
    for t, action in enumerate(actions):
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        # Bit for bit: the observation after action t is the demo's recorded state.
        assert np.array_equal(obs["observation.state"],
                              demo["joint_positions"][t].astype(np.float32)), t
        assert np.array_equal(obs["observation.environment_state"],
                              np.concatenate([demo["object_pose"][t], demo["object_size"][t]])
                              .astype(np.float32)), t
        assert not terminated
    assert truncated and info["is_success"]
    assert rewards == demo["grasp_ok"].tolist()


def test_one_env_of_several_objects_grasps_the_one_each_reset_picks():
    env = gym.make(ENV_ID, robot="kuka_wsg50", object=["mug", "power_drill"]).unwrapped
    obs, info = env.reset(seed=0, options={"object": "mug"})
    assert info["object"] == "mug" and env.task == "grasp the mug and lift it"
    # The environment state ends with the object's size: what tells a policy which it holds.
    for name in ("mug", "power_drill"):
        size = env.reset(seed=0, options={"object": name})[0]["observation.environment_state"][7:]
        assert np.allclose(size, env.manifests[name]["extents"], atol=1e-6), name
    env.reset(seed=0, options={"object": "mug"})
    env.step(env.action_space.sample())  # an episode on the mug, then the drill's demo
    _assert_replays(env, "kuka_wsg50", "power_drill", {"object": "power_drill"})
    assert env.task == "grasp the power drill and lift it"
    drawn = [env.reset(seed=seed)[1]["object"] for seed in range(8)]
    assert set(drawn) == {"mug", "power_drill"}  # no option: drawn per reset
    assert drawn == [env.reset(seed=seed)[1]["object"] for seed in range(8)]  # by the seed
    with pytest.raises(ValueError, match="unknown object 'banana'; this environment has mug"):
        env.reset(options={"object": "banana"})
    env.close()


def test_gymnasium_env_checker_accepts_the_env_with_random_poses_and_a_camera():
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, robot="kuka_wsg50", object="power_drill", cameras=["front"],
                   image_size=32, pose_region="dx=-0.03:0.03,dy=-0.03:0.03,dyaw=-0.3:0.3",
                   render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    assert env.observation_space["observation.images.front"].shape == (32, 32, 3)
    assert env.metadata["render_fps"] == 24
    env.close()


def test_resets_place_the_object_at_the_given_or_a_seeded_random_pose():
    env = gym.make(ENV_ID, robot="kuka_wsg50", object="power_drill",
                   pose_region="dx=-0.04:0.04,dy=-0.02:0.02,dyaw=-0.5:0.5").unwrapped
    rest = env.world.object_rest_position
    obs, info = env.reset(options={"pose": (0.03, -0.01, 0.0)})
    com_shift = obs["observation.environment_state"][:2] - env.reset(
        options={"pose": (0.0, 0.0, 0.0)})[0]["observation.environment_state"][:2]
    assert np.allclose(com_shift, [0.03, -0.01], atol=1e-6)  # no yaw: the COM moves as much
    first, info = env.reset(seed=7)
    again, info_again = env.reset(seed=7)
    assert np.array_equal(first["observation.environment_state"],
                          again["observation.environment_state"])
    dx, dy, dyaw = info["pose"]
    assert np.array_equal(info["pose"], info_again["pose"])
    assert -0.04 <= dx <= 0.04 and -0.02 <= dy <= 0.02 and -0.5 <= dyaw <= 0.5
    assert not np.allclose(first["observation.environment_state"][:2], rest[:2], atol=1e-4)
    env.close()


def test_an_idle_policy_fails_and_the_episode_ends_once_success_is_out_of_reach():
    env = gym.make(ENV_ID, robot="kuka_wsg50", object="power_drill").unwrapped
    env.reset()
    hold = np.append(env.world.robot_config.initial_arm_positions, 0.0)
    steps = 0
    while True:
        _, reward, terminated, truncated, info = env.step(hold)
        steps += 1
        if terminated or truncated:
            break
    assert terminated and not info["is_success"] and reward == 0.0
    assert steps == env.world.robot_config.control_steps  # decided at the episode's end
    env.close()
