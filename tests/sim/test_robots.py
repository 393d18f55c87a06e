"""Robot models: built from wheels, hand rigidly mounted, limits and forces as configured."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.robots import allegro_model_file, load_robot, wsg50_model_file
from pipeline.sim.scene import configure_physics


@pytest.fixture
def client():
    c = pb.connect(pb.DIRECT)
    configure_physics(c)
    yield c
    pb.disconnect(c)


def _palm_offset(body: int, flange: int, palm: int, client: int) -> np.ndarray:
    f = pb.getLinkState(body, flange, computeForwardKinematics=True, physicsClientId=client)
    p = pb.getLinkState(body, palm, computeForwardKinematics=True, physicsClientId=client)
    inv = pb.invertTransform(f[4], f[5])
    return np.array(pb.multiplyTransforms(inv[0], inv[1], p[4], p[5])[0])


def test_model_files_come_from_wheels_not_shared(client):
    for path in (wsg50_model_file(load_robot_config("kuka_wsg50")),
                 allegro_model_file(load_robot_config("kuka_allegro"))):
        text = path.read_text()
        assert "shared" not in text and "package://" not in text


def test_model_files_follow_the_pybullet_install_they_point_into(tmp_path, monkeypatch):
    """A cached model names its meshes by absolute path; another pybullet install (a new venv)
    must get its own copy, not one pointing into a deleted environment."""
    import shutil

    import pybullet_data

    real = Path(pybullet_data.getDataPath())
    monkeypatch.setenv("QDGRASP_CACHE", str(tmp_path / "cache"))
    cfg = load_robot_config("kuka_wsg50")
    first = wsg50_model_file(cfg)
    other = tmp_path / "other_venv"
    shutil.copytree(real / Path(cfg.model).parent, other / Path(cfg.model).parent)
    monkeypatch.setattr(pybullet_data, "getDataPath", lambda: str(other))
    second = wsg50_model_file(cfg)
    assert second != first and str(other) in second.read_text()
    allegro = load_robot_config("kuka_allegro")
    monkeypatch.setattr(pybullet_data, "getDataPath", lambda: str(real))
    first = allegro_model_file(allegro)
    monkeypatch.setattr(pybullet_data, "getDataPath", lambda: str(other))
    assert allegro_model_file(allegro) != first


def test_allegro_hand_stays_on_its_mount_under_gravity_and_closing(client):
    cfg = load_robot_config("kuka_allegro")
    robot = load_robot(cfg, client)
    names = {pb.getJointInfo(robot.body, j, physicsClientId=client)[1].decode(): j
             for j in range(pb.getNumJoints(robot.body, physicsClientId=client))}
    palm = names["flange_to_palm"]
    nominal = np.array([0.0, 0.0, cfg.raw["hand_mount_offset"]])
    for j, q, f in zip(robot.arm_joints, cfg.initial_arm_positions, cfg.arm_forces, strict=True):
        pb.setJointMotorControl2(robot.body, j, pb.POSITION_CONTROL, targetPosition=q, force=f,
                                 physicsClientId=client)
    worst = 0.0
    for step in range(480):
        targets = robot.open_targets if step < 120 else robot.close_targets[-1]
        for j, q in zip(robot.hand_joints, targets, strict=True):
            pb.setJointMotorControl2(robot.body, j, pb.POSITION_CONTROL, targetPosition=q,
                                     force=cfg.finger_force, physicsClientId=client)
        pb.stepSimulation(physicsClientId=client)
        worst = max(worst, np.linalg.norm(_palm_offset(robot.body, 6, palm, client) - nominal))
    assert worst < 1e-3
    # the fingers really closed
    closed = [pb.getJointState(robot.body, j, physicsClientId=client)[0] for j in robot.hand_joints]
    assert np.mean(np.abs(np.array(closed) - robot.open_targets)) > 0.3


def test_wsg50_gripper_joint_is_fixed_and_finger_limits_set(client):
    cfg = load_robot_config("kuka_wsg50")
    robot = load_robot(cfg, client)
    info = pb.getJointInfo(robot.body, 7, physicsClientId=client)
    assert info[2] == pb.JOINT_FIXED
    assert robot.movable_joints == [0, 1, 2, 3, 4, 5, 6, 8, 10, 11, 13]
    assert len(robot.ik_lower) == len(robot.movable_joints)  # else IK ignores limits (SPEC §10)


def test_allegro_primitives_close_the_right_fingers(client):
    cfg = load_robot_config("kuka_allegro")
    robot = load_robot(cfg, client)
    assert len(robot.close_targets) == 6
    moved = [int(np.sum(t != robot.open_targets)) for t in robot.close_targets]
    # index+thumb, middle+thumb, ring+thumb: 3 + 2 joints; three-finger: 8; all: 11
    assert moved == [5, 5, 5, 8, 8, 11]
