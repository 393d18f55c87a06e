"""The robot description is checked whole before anything runs: every key, nested blocks,
ranges, lengths, indices against the model, no YAML aliases. One line, exit 2, nothing made."""

from __future__ import annotations

import pytest
import yaml

from pipeline.cli import main
from pipeline.util.paths import CONFIG_DIR


def _robot(tmp_path, edit=None, text: str | None = None) -> str:
    """A copy of kuka_wsg50.yaml with ``edit`` applied to its mapping (or ``text`` as is)."""
    path = tmp_path / "my_robot.yaml"
    if text is None:
        raw = yaml.safe_load((CONFIG_DIR / "robots" / "kuka_wsg50.yaml").read_text())
        if edit is not None:
            edit(raw)
        text = yaml.safe_dump(raw)
    path.write_text(text)
    return str(path)


def _set(key, value):
    def edit(raw):
        target = raw
        *parents, last = key.split(".")
        for p in parents:
            target = target[p]
        target[last] = value
    return edit


def _drop(key):
    def edit(raw):
        target = raw
        *parents, last = key.split(".")
        for p in parents:
            target = target[p]
        del target[last]
    return edit


def _rename(old, new):
    def edit(raw):
        raw[new] = raw.pop(old)
    return edit


#: A ``lerobot:`` block for kuka_wsg50's seven arm joints.
LEROBOT = {"robot_type": "kuka_wsg50", "fps": 30, "arm_features": [f"j{i}.pos" for i in range(7)],
           "gripper_feature": "gripper.pos"}
LEROBOT_TEXT = ("# LeRobot's layout of this arm\nlerobot:\n  robot_type: kuka_wsg50\n  fps: 30\n"
                "  arm_features: [j0.pos, j1.pos, j2.pos, j3.pos, j4.pos, j5.pos,\n"
                "                 j6.pos]\n\n  gripper_feature: gripper.pos\n")

BOMB = ("a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
        "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\n")

CASES = [
    (_set("arm_forces", [50, "lots", 50, 50, 50, 50, 1]), "arm_forces[1]: must be a finite number"),
    (_drop("workspace.low"), "workspace: missing low"),
    (_set("arm_joints", [0, 1, 2, 3, 4, 5, 42]), "arm_joints: joint 42 is not in the model"),
    (_set("fingers", {8: [-0.5, -0.05], 99: [0.5, 0.05]}), "fingers: joint 99 is not in the model"),
    (_set("model", "kuka_iiwa/no_such_model.sdf"), "no_such_model.sdf does not exist"),
    (_set("model", "/etc/hostname"), "model must be a .sdf or .urdf file"),
    (_set("arm_forces", [50, 100, 50, 50, 50, 50]), "arm_forces: must have one entry per arm"),
    (_set("episode_sim_steps", 0), "episode_sim_steps: must be > 0"),
    (_set("episode_sim_steps", 20), "episode_sim_steps: must be at least 30"),
    (_set("hold_control_steps", 500), "hold_control_steps: must be below"),
    (_set("waypoint_close_step", 1000), "waypoint_close_step: must be below the episode's"),
    (_set("prior", {"pinch_centre": [0.1, 0.0]}), "prior.pinch_centre: must have 3"),
    (_set("contact_links", [[8, 9], 10]), "contact_links[0]: must be an integer"),
    (_set("contact_links", [8, 9, 77]), "contact_links: link 77 is not in the model"),
    (_set("arm_forces", [-50, 100, 50, 50, 50, 50, 1]), "arm_forces[0]: must be > 0"),
    (_set("finger_force", -1.0), "finger_force: must be > 0"),
    (_set("table_top_z", float("nan")), "table_top_z: must be a finite number"),
    (_rename("finger_force", "finger_forse"), "finger_forse: unknown key (did you mean "
                                              "finger_force?)"),
    (_set("workspace", {"low": [0.5, -0.2, -0.2], "high": [-0.5, 0.5, 0.3]}),
     "workspace: low.x (0.5) must be below high.x (-0.5)"),
    (_set("kind", "robotiq"), "kind: must be one of wsg50, allegro"),
    (_set("prior", {"far": "near"}), "prior.far: must be a finite number"),
    (_set("prior", {"lfit": 0.1}), "prior.lfit: unknown key (did you mean lift?)"),
    (_set("disabled_collision_pairs", [[8, 11, 3]]), "disabled_collision_pairs[0]: must have 2"),
    (_set("ik_link", 40), "ik_link: link 40 is not in the model"),
    (_set("arm_joints", [0, 1, 2, 3, 4, 5, 5]), "arm_joints: a joint is listed twice"),
    (_set("energy_bounds", [-10000.0, -30000.0]), "energy_bounds: the first must be below"),
    (_set("upper_arm_links", [-1, 0, 99]), "upper_arm_links: link 99 is not in the model"),
    (_set("upper_arm_links", "arm"), "upper_arm_links: must be a list"),
    (_set("lerobot", {**LEROBOT, "arm_features": ["a.pos"]}),
     "lerobot.arm_features: must have one name per arm joint (7), got 1"),
    (_set("lerobot", {**LEROBOT, "arm_unit": "grad"}),
     "lerobot.arm_unit: must be one of degrees, radians"),
    (_set("lerobot", {**LEROBOT, "fps": 0}), "lerobot.fps: must be > 0"),
    (_set("lerobot", {**LEROBOT, "gripper_feature": "j0.pos"}),
     "lerobot: a feature name is used twice"),
    (_set("lerobot", {**LEROBOT, "gripper_joint": 3}),
     "lerobot.gripper_joint: joint 3 is not one of the hand's"),
    (_set("lerobot", {**LEROBOT, "gripper_scael": "raw"}),
     "lerobot.gripper_scael: unknown key (did you mean gripper_scale?)"),
    (_set("cameras", {"front_distanse": 0.3}),
     "cameras.front_distanse: unknown key (did you mean front_distance?)"),
    (_set("cameras", {"front_distance": -0.3}), "cameras.front_distance: must be > 0"),
    (_set("default_budget", 0), "default_budget: must be > 0"),
    (_set("default_budget", 1.5), "default_budget: must be an integer"),
]


def _fails(argv, capsys) -> str:
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("edit, message", CASES, ids=[m.split(":")[0] + f"-{i}"
                                                    for i, (_, m) in enumerate(CASES)])
def test_a_bad_robot_description_is_one_line_before_anything_runs(edit, message, tmp_path,
                                                                   capsys):
    robot = _robot(tmp_path, edit)
    line = _fails(["dataset", "--robot", robot, "--object", "mug", "--run-dir",
                   str(tmp_path / "run"), "--dataset-dir", str(tmp_path / "data")], capsys)
    assert message in line
    assert not (tmp_path / "run").exists() and not (tmp_path / "data").exists()


def test_every_problem_is_named_in_the_one_line(tmp_path, capsys):
    def edit(raw):
        raw["finger_force"] = "strong"
        raw["table_top_z"] = None
        del raw["workspace"]["high"]
    line = _fails(["ingest", "--robot", _robot(tmp_path, edit), "--object", "mug"], capsys)
    for part in ("finger_force: must be a finite number", "table_top_z: must be a finite",
                 "workspace: missing high"):
        assert part in line


def test_a_yaml_bomb_is_refused_before_it_expands(tmp_path, capsys):
    text = (CONFIG_DIR / "robots" / "kuka_wsg50.yaml").read_text() + "extras:\n  " + \
        BOMB.replace("\n", "\n  ")
    line = _fails(["ingest", "--robot", _robot(tmp_path, text=text), "--object", "mug"], capsys)
    assert "YAML aliases (*name) are not allowed" in line


def test_an_oversized_description_is_refused(tmp_path, capsys):
    text = (CONFIG_DIR / "robots" / "kuka_wsg50.yaml").read_text() + "#" * 300_000 + "\n"
    line = _fails(["ingest", "--robot", _robot(tmp_path, text=text), "--object", "mug"], capsys)
    assert "a robot description is at most" in line


def test_a_model_pybullet_cannot_read_is_one_line(tmp_path, capsys):
    garbage = tmp_path / "garbage.sdf"
    garbage.write_text("this is not an SDF file")
    robot = _robot(tmp_path, _set("model", str(garbage)))
    line = _fails(["ingest", "--robot", robot, "--object", "mug"], capsys)
    assert "pybullet cannot load its model" in line


def test_the_shipped_robots_pass():
    from pipeline.sim.robot_check import check_model

    for name in ("kuka_wsg50", "kuka_allegro", "so101"):  # so101: with its lerobot: block
        assert check_model(name).name == name


def test_the_robot_hash_follows_content_not_path(tmp_path):
    from pipeline.sim.robot_check import robot_sha256

    shipped = robot_sha256("kuka_wsg50")
    copy = _robot(tmp_path)
    text = (CONFIG_DIR / "robots" / "kuka_wsg50.yaml").read_text()
    (tmp_path / "my_robot.yaml").write_text(text)
    assert robot_sha256(copy) == shipped  # the same bytes elsewhere are the same robot
    (tmp_path / "my_robot.yaml").write_text(text.replace("finger_force: 10.0",
                                                         "finger_force: 0.5"))
    assert robot_sha256(copy) != shipped


def test_an_edited_robot_reruns_the_stages_that_used_it(tmp_path, capsys):
    robot = _robot(tmp_path)
    run = ["ingest", "--robot", robot, "--object", "mug", "--run-dir", str(tmp_path / "run")]
    assert main(run) == 0
    assert main(run) == 0
    assert "ingest: up to date" in capsys.readouterr().out
    path = tmp_path / "my_robot.yaml"
    path.write_text(path.read_text().replace("finger_force: 10.0", "finger_force: 0.5"))
    assert main(run) == 0
    assert "ingest: its inputs changed (robot_sha256), rerunning" in capsys.readouterr().out


def test_the_lerobot_block_changes_the_export_not_the_search(tmp_path):
    from pipeline.sim.robot_check import robot_identity

    text = (CONFIG_DIR / "robots" / "kuka_wsg50.yaml").read_text()
    path = tmp_path / "my_robot.yaml"
    path.write_text(text)
    before = robot_identity(str(path)), robot_identity(str(path), layout=True)
    assert before[0] == before[1]  # no block: one hash, the bytes' (as before the block)
    path.write_text(text + LEROBOT_TEXT)
    assert robot_identity(str(path)) == before[0]  # ingest … replay: not rerun
    with_block = robot_identity(str(path), layout=True)
    assert with_block != before[1]  # export: rerun
    path.write_text(text + LEROBOT_TEXT.replace("fps: 30", "fps: 24"))
    assert robot_identity(str(path)) == before[0]
    assert robot_identity(str(path), layout=True) != with_block
    path.write_text(text.replace("finger_force: 10.0", "finger_force: 0.5") + LEROBOT_TEXT)
    assert robot_identity(str(path)) != before[0]  # the rest of the description still counts


def test_the_cameras_block_places_the_demonstration_cameras():
    from pipeline.sim.cameras import CameraPlacement, placement
    from pipeline.sim.robot_config import load_robot_config

    assert placement(load_robot_config("kuka_wsg50").cameras) == CameraPlacement()
    so101 = placement(load_robot_config("so101").cameras)
    assert so101.front_distance == 0.35 and so101.wrist_ahead == 0.12
    assert so101.front_yaw == CameraPlacement().front_yaw  # what the block leaves out


def test_a_search_without_budget_runs_the_robots_default_budget(tmp_path):
    from pipeline.seeding.search_config import GenerateConfig, generate_config

    def budget(robot, given=None):
        return generate_config(robot, "mug", "me_scs", given, 0).budget

    assert budget("so101") == 2500 and budget("franka_panda") == 1500
    assert budget("kuka_wsg50") == GenerateConfig.budget == 5000  # no default_budget: the paper's
    assert budget(_robot(tmp_path, _set("default_budget", 700))) == 700  # a user's robot
    assert budget("so101", given=40) == 40  # --budget wins
