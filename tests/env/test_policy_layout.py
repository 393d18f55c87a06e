"""policy-eval drives a policy trained on a robot's own LeRobot layout (the SO-101's export) in
that layout's units and at its fps, and one trained on ours in ours (the shapes agree on the
SO-101, so only the training dataset tells the two apart)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline.env.layout_driver import layout_driver
from pipeline.env.policy_checkpoint import TRAIN_CONFIG, LoadedPolicy, trained_layout
from pipeline.formats.resample import held, held_indices
from pipeline.formats.robot_layout import joint_map, motor_values, our_action
from pipeline.sim.robot_config import load_robot_config
from tests.formats.layout_data import CONTROL_FPS, episode, loaded_robot


def _policy(tmp_path, robot_type: str, fps: int) -> LoadedPolicy:
    data = tmp_path / "data" / "lerobot"
    (data / "meta").mkdir(parents=True)
    (data / "meta" / "info.json").write_text(json.dumps({"robot_type": robot_type, "fps": fps}))
    weights = tmp_path / "pretrained_model"
    weights.mkdir()
    (weights / TRAIN_CONFIG).write_text(json.dumps({"dataset": {"root": str(data)}}))
    return LoadedPolicy(weights, None, None, None, None)


def test_the_layout_is_the_robots_own_unless_the_training_dataset_says_ours(tmp_path):
    so101 = load_robot_config("so101")
    block = so101.lerobot
    assert trained_layout(_policy(tmp_path / "a", block.robot_type, block.fps), so101) == block
    # what our export writes for a robot with the block, also without the dataset at hand
    assert trained_layout(LoadedPolicy(tmp_path, None, None, None, None), so101) == block
    assert trained_layout(_policy(tmp_path / "b", "so101", 24), so101) is None  # ours
    kuka = load_robot_config("kuka_wsg50")  # no block: always ours
    assert trained_layout(_policy(tmp_path / "c", "so_follower", 30), kuka) is None


@pytest.fixture(scope="module")
def so101():
    robot = loaded_robot("so101")
    return robot, joint_map(robot, robot.config.lerobot)


def test_the_layouts_actions_and_states_come_back_to_ours(so101):
    robot, joints = so101
    block = robot.config.lerobot
    demo = episode(robot, joints, 48)
    states, actions = motor_values(demo, block, joints)  # what the export writes
    driver = layout_driver(robot, block, CONTROL_FPS)
    for step in (0, 23, 24, 47):  # open, then closing
        ours = driver.action(actions[step])
        assert np.allclose(ours[:-1], demo.actions[step, :-1], atol=1e-6)
        assert (ours[-1] > 0.5) == bool(demo.actions[step, -1])  # the environment's rule
        seen = driver.observation({"observation.state": demo.obs["joint_positions"][step],
                                   "observation.images.front": np.zeros((4, 4, 3), np.uint8),
                                   "observation.environment_state": np.zeros(7)})
        assert sorted(seen) == ["observation.images.front", "observation.state"]
        assert np.allclose(seen["observation.state"], states[step], atol=1e-4)
    assert np.allclose(our_action(actions[30], block, joints)[-1], 1.0)


def test_each_frame_sees_the_step_the_export_shows_it_and_each_step_gets_its_command(so101):
    robot, joints = so101
    block = robot.config.lerobot
    driver = layout_driver(robot, block, CONTROL_FPS)
    steps = 224
    seen_at, applied = [], []  # per frame: the step whose observation it saw; per step: a frame
    for step in range(steps):  # rollout()'s loop
        while len(seen_at) < driver.frames_by(step):
            seen_at.append(step)
        applied.append(len(seen_at) - 1)
    frames = len(seen_at)
    assert frames == round(steps * block.fps / CONTROL_FPS) == 280  # the export's frame count
    assert seen_at == list(held_indices(steps, CONTROL_FPS, block.fps, frames))
    # A policy that learnt the export's commands (held, frame k shows step ⌊k·24/30⌋'s) gives
    # every step back its own command.
    commands = np.arange(steps)
    shown = held(commands, CONTROL_FPS, block.fps, frames)
    assert list(shown[applied]) == list(commands)
    slow = layout_driver(robot, type(block)(**{**vars(block), "fps": 10}), CONTROL_FPS)
    assert [slow.frames_by(s) for s in range(5)] == [1, 1, 2, 2, 3]  # slower than 24 Hz: held


class _Replay:
    """A 'policy' that plays recorded layout frames in order, one per ``select_action``."""

    def __init__(self, actions: list[np.ndarray]) -> None:
        self.actions, self.asked = actions, 0

    def reset(self) -> None:
        self.asked = 0

    def select_action(self, batch: dict):
        import torch

        action = self.actions[min(self.asked, len(self.actions) - 1)]
        self.asked += 1
        return torch.from_numpy(np.asarray(action))[None]


@pytest.mark.slow  # real physics
def test_the_so101_demo_exported_in_its_layout_and_played_back_as_a_policy_grasps():
    # The whole round trip: a grasp recorded at 24 Hz, resampled to the SO-101 layout's 30 fps
    # frames as the export writes them, then asked frame by frame through policy-eval's rollout.
    from pipeline.env.grasp import GraspEnv
    from pipeline.env.policy_eval import rollout
    from pipeline.formats.episodes import trajectory_episode
    from pipeline.formats.robot_layout import frames
    from pipeline.sim.evaluation import evaluate
    from tests.sim.grasps import WAYPOINT_GRASPS

    env = GraspEnv("so101", "golf_ball")
    env.reset()
    result = evaluate(env.world, np.array(WAYPOINT_GRASPS[("so101", "golf_ball")]),
                      record=True, closing="waypoint")
    assert result.success
    env.reset()
    for action in np.column_stack([result.trajectory["arm_targets"],
                                   result.trajectory["gripper_closed"]]):
        env.step(action)
    demo = trajectory_episode("demo", env.trajectory(), {"cell": -1, "fitness": 1.0})
    block = env.world.robot.config.lerobot
    driver = layout_driver(env.world.robot, block, CONTROL_FPS)
    recorded = [f["action"] for f in frames(demo, block, driver.joints, CONTROL_FPS, "grasp")]
    outcome = rollout(env, _Replay(recorded), lambda batch: batch, lambda action: action, 0,
                      driver)
    env.close()
    assert outcome["success"], outcome
    assert outcome["policy_frames"] == len(recorded) == round(len(demo) * 30 / CONTROL_FPS)
