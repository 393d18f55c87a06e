"""A robot is data: hand families hold the only hand-specific code, and nothing assumes the
Kuka's seven arm joints (an arm of six, from a YAML alone, loads, searches and plays)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.sim.hands import FAMILIES
from pipeline.sim.robot_config import WAYPOINT_GENES, load_robot_config
from pipeline.sim.robot_schema import COMMON, OPTIONAL
from pipeline.util.paths import CONFIG_DIR, REPO_ROOT


def test_every_family_is_registered_under_its_kind_with_keys_of_its_own():
    for kind, family in FAMILIES.items():
        required, optional = family.schema()
        assert family.kind == kind
        assert not (set(required) | set(optional)) & (set(COMMON) | set(OPTIONAL))


def test_no_hand_family_is_named_outside_the_hands_package():
    family_name = re.compile("[\"'](" + "|".join(FAMILIES) + ")[\"']")  # "wsg50", 'allegro'
    named = [str(p.relative_to(REPO_ROOT)) for p in (REPO_ROOT / "pipeline").rglob("*.py")
             if "hands" not in p.parts and family_name.search(p.read_text())]
    assert named == []


@pytest.mark.parametrize("robot", ["kuka_wsg50", "kuka_allegro"])
def test_the_kuka_typed_description(robot):
    cfg = load_robot_config(robot)
    assert cfg.upper_arm_links == (-1, 0, 1, 2, 3, 4)  # base + every arm link but the wrist's
    assert cfg.genome_size == WAYPOINT_GENES + cfg.family.primitive_genes
    assert (cfg.grasp is not None) == bool(cfg.raw.get("grasp"))


def _six_joint_robot(tmp_path, drop: tuple[str, ...] = (), **changes) -> str:
    """kuka_wsg50 with its wrist joint left out of the arm (held by pybullet's default motor)."""
    raw = yaml.safe_load((CONFIG_DIR / "robots" / "kuka_wsg50.yaml").read_text())
    raw["name"] = "six_joint_kuka"
    for key in ("arm_joints", "initial_arm_positions", "arm_forces", "ik_rest_pose"):
        raw[key] = raw[key][:6]
    raw.update(changes)
    for key in drop:
        del raw[key]
    path = tmp_path / "six_joint_kuka.yaml"
    path.write_text(yaml.safe_dump(raw))
    return str(path)


def test_upper_arm_links_and_the_ik_link_come_from_the_yaml(tmp_path):
    from pipeline.sim.bullet import pb
    from pipeline.sim.robots import load_robot
    from pipeline.sim.scene import configure_physics

    cfg = load_robot_config(_six_joint_robot(tmp_path, drop=("ik_link",),
                                             upper_arm_links=[-1, 0, 1]))
    client = pb.connect(pb.DIRECT)
    configure_physics(client)
    robot = load_robot(cfg, client)
    pb.disconnect(client)
    assert robot.upper_arm_links == frozenset({-1, 0, 1})
    assert robot.ik_link == 5  # no ik_link: the link of the last arm joint
    assert robot.gripper_links[0] == 6  # what follows the arm is the gripper's


@pytest.mark.slow
def test_a_six_joint_arm_searches_and_plays_its_actions(tmp_path):
    from pipeline.env.grasp import GraspEnv
    from pipeline.objects.assets import asset_from_manifest, ingest_object
    from pipeline.sim.evaluation import evaluate
    from pipeline.sim.scene import World
    from pipeline.validation.validate import play_actions
    from tests import meshes

    cfg = load_robot_config(_six_joint_robot(tmp_path))
    assert cfg.upper_arm_links == (-1, 0, 1, 2, 3)
    manifest = ingest_object(str(meshes.box(tmp_path)), robot=cfg, log=lambda *a: None)
    with World(cfg, asset_from_manifest(manifest)) as world:
        genome = np.random.default_rng(3).uniform(-1, 1, cfg.genome_size)
        result = evaluate(world, genome, record=True)
        trajectory = result.trajectory
        assert trajectory["arm_targets"].shape[1] == 6
        actions = np.column_stack([trajectory["arm_targets"], trajectory["gripper_closed"]])
        assert play_actions(world, actions, 0)["object_position"] is not None
    env = GraspEnv(_six_joint_robot(tmp_path), manifest=manifest)
    assert env.action_space.shape == (7,)
    env.reset()
    env.step(np.zeros(7, dtype=np.float32))


@pytest.mark.slow
def test_a_users_robot_from_a_folder_of_its_own_searches_with_no_code(tmp_path):
    """Bring your own robot: a URDF with its meshes and a YAML beside it, in a folder of the
    user's (the model path relative to the YAML, meshes as ``package://meshes/…``), is checked,
    searched and its successes replayed by the CLI alone."""
    import json
    import shutil

    import pybullet_data

    from pipeline.cli import main
    from tests import meshes

    folder = tmp_path / "my_arm"
    shutil.copytree(Path(pybullet_data.getDataPath()) / "franka_panda", folder)
    raw = yaml.safe_load((CONFIG_DIR / "robots" / "franka_panda.yaml").read_text())
    raw.update(name="my_arm", model="panda.urdf")
    (folder / "my_arm.yaml").write_text(yaml.safe_dump(raw))
    robot = str(folder / "my_arm.yaml")
    assert main(["robot-check", robot, "--out", str(tmp_path / "check")]) == 0
    box = meshes.box(tmp_path, (0.04, 0.04, 0.08))
    run = tmp_path / "run"
    assert main(["generate", "--robot", robot, "--object", str(box), "--budget", "40",
                 "--initial-population", "20", "--batch-size", "20", "--workers", "1",
                 "--run-dir", str(run)]) == 0
    summary = json.loads((run / "generate" / "manifest.json").read_text())["outputs"]["summary"]
    assert summary["evaluations"] == 40
    assert summary["successes"] > 0  # the grasp prior's pinches of a 4 cm box hold


def test_an_edited_mesh_makes_a_new_model_copy(tmp_path):
    """The cached copy of a user's URDF is named after its meshes' bytes too: an edited mesh
    is never simulated from the copy (and hulls) of the old one."""
    import shutil

    import pybullet_data

    folder = tmp_path / "my_arm"
    shutil.copytree(Path(pybullet_data.getDataPath()) / "franka_panda", folder)
    raw = yaml.safe_load((CONFIG_DIR / "robots" / "franka_panda.yaml").read_text())
    raw.update(name="my_arm", model="panda.urdf")
    (folder / "my_arm.yaml").write_text(yaml.safe_dump(raw))
    cfg = load_robot_config(str(folder / "my_arm.yaml"))
    before = cfg.family.model_file(cfg)
    assert cfg.family.model_file(cfg) == before  # reused while nothing changed
    mesh = folder / "meshes" / "collision" / "finger.obj"
    mesh.write_text(mesh.read_text() + "\n# edited\n")
    assert cfg.family.model_file(cfg) != before
