"""robot-check (``pipeline.sim.robot_probe``, ``python -m pipeline robot-check``): a working
description passes, a broken one is caught, in simulation, before any search."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from pipeline.cli import main
from pipeline.sim.robot_probe import probe_robot
from pipeline.sim.robot_verdicts import FAIL, PASS, WARN, opening_verdict
from pipeline.util.paths import CONFIG_DIR


def _kuka_copy(tmp_path, name: str, **changes) -> str:
    """configs/robots/kuka_wsg50.yaml with ``changes``, as a YAML file of ``tmp_path``."""
    raw = yaml.safe_load((CONFIG_DIR / "robots" / "kuka_wsg50.yaml").read_text())
    raw.update(name=name, **changes)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return str(path)


@pytest.fixture(scope="module")
def kuka(tmp_path_factory):
    out = tmp_path_factory.mktemp("robot-check") / "kuka_wsg50"
    return probe_robot("kuka_wsg50", out), out


def _check(report: dict, name: str) -> dict:
    return next(c for c in report["checks"] if c["check"] == name)


def test_kuka_wsg50_closes_its_fingers_and_reaches_the_object_from_above(kuka):
    report, _ = kuka
    assert report["verdict"] != FAIL
    assert _check(report, "hand")["status"] == PASS
    joints = report["hand"]["primitives"][0]["joints"]
    assert [j["joint"] for j in joints] == [8, 10, 11, 13]
    for j in joints:
        assert j["moved"] and j["reached"] and j["reopened"]
        assert abs(j["closed_at"] - j["closed"]) <= 0.05 * abs(j["closed"] - j["open"])
        assert 0.0 < j["seconds"] <= 2.0
    assert _check(report, "reach")["status"] == PASS
    assert report["reach"]["object"]["reachable"]
    assert all(h["reached"] for h in report["reach"]["object"]["heights"])
    assert 0.0 < report["reach"]["grid"]["share"] <= 1.0
    assert _check(report, "self-collision")["status"] == PASS
    assert not any(e["rollout_check"] for e in report["self_collision"]["initial"])


def test_the_opening_is_measured_between_the_fingers(kuka):
    report, _ = kuka
    opening = report["opening"]
    # The WSG50's open fingers are ~20 cm apart at the grasp centre, closed a few cm.
    assert 0.15 < opening["max_opening"]["measured"] < 0.25
    assert 0.0 <= opening["min_opening"]["measured"] < 0.06
    assert opening["min_opening"]["measured"] < opening["max_opening"]["measured"]


def test_the_png_and_the_json_are_written(kuka):
    from PIL import Image

    from pipeline.sim.robot_check import robot_sha256

    report, out = kuka
    image = np.asarray(Image.open(out / "robot_check.png"))
    assert image.shape == (480, 960, 3)
    assert image.std() > 10  # a picture, not a blank canvas
    written = json.loads((out / "robot_check.json").read_text())
    assert written["robot"] == "kuka_wsg50"
    assert written["robot_sha256"] == robot_sha256("kuka_wsg50")
    assert written["verdict"] == report["verdict"]
    assert [c["check"] for c in written["checks"]] == ["hand", "opening", "reach",
                                                      "self-collision", "pinch"]
    assert written["pinch"] is None  # a parallel gripper: its grasp: block is its pinch
    assert not list(out.glob(".*.tmp"))  # atomic writes left nothing behind


def test_fingers_too_weak_to_move_fail_with_exit_status_1(tmp_path, capsys):
    robot = _kuka_copy(tmp_path, "weak_fingers", finger_force=0.001)
    out = tmp_path / "out"
    assert main(["robot-check", robot, "--out", str(out)]) == 1
    printed = capsys.readouterr().out
    assert "FAIL  hand" in printed and "did not move" in printed
    assert "finger_force" in printed  # the usual fix
    report = json.loads((out / "robot_check.json").read_text())
    assert report["verdict"] == FAIL
    assert not any(j["moved"] for j in report["hand"]["primitives"][0]["joints"])


def test_a_base_3_m_away_cannot_reach_the_object(tmp_path):
    robot = _kuka_copy(tmp_path, "far_base", base_position=[2.9, -0.5, -0.5])
    report = probe_robot(robot, tmp_path / "out")
    assert report["verdict"] == FAIL
    assert _check(report, "reach")["status"] == FAIL
    assert "base_position" in _check(report, "reach")["fix"]
    assert not report["reach"]["object"]["reachable"]
    assert _check(report, "hand")["status"] == PASS  # the hand itself is fine


def test_the_hand_touching_the_upper_arm_at_rest_fails_and_names_the_links(tmp_path):
    # Links 5 and 6 (the wrist) touch the gripper's base (7) by construction: listed as upper
    # arm, every rollout would be invalid from its first step.
    robot = _kuka_copy(tmp_path, "wrist_as_upper_arm", upper_arm_links=[-1, 0, 1, 2, 3, 4, 5, 6])
    report = probe_robot(robot, tmp_path / "out")
    verdict = _check(report, "self-collision")
    assert verdict["status"] == FAIL and report["verdict"] == FAIL
    at_rest = report["self_collision"]["initial"][0]
    assert at_rest["hand"] == "open" and at_rest["rollout_check"]
    assert [7, 6] in [c["links"] for c in at_rest["contacts"]]
    assert "lbr_iiwa_link_7" in verdict["summary"] and "upper_arm_links" in verdict["fix"]


def test_a_declared_opening_far_from_the_measured_one_is_a_warning():
    def opening(declared_max: float, declared_min: float) -> dict:
        gaps = [{"depth": 0.0, "gap": 0.08, "links": [9, 10]}]
        return {"open": gaps, "closed": [{"depth": 0.0, "gap": 0.0, "links": [9, 10]}],
                "max_opening": {"declared": declared_max, "measured": 0.08},
                "min_opening": {"declared": declared_min, "measured": 0.0}}

    assert opening_verdict(opening(0.085, 0.0)).status == PASS  # 6 % off
    verdict = opening_verdict(opening(0.12, 0.0))  # 50 % off
    assert verdict.status == WARN and "grasp.max_opening: 0.080" in verdict.fix
    assert opening_verdict(opening(0.08, 0.01)).status == WARN  # 1 cm where they touch
    assert opening_verdict(None).status == "SKIP"


def test_fingers_that_do_not_close_parallel_get_their_profile_noted():
    closed = [{"depth": -0.05, "gap": 0.0115, "links": [9, 12]},
              {"depth": 0.0, "gap": 0.036, "links": [9, 12]}]
    opening = {"open": [{"depth": 0.0, "gap": 0.2, "links": [9, 12]}], "closed": closed,
               "max_opening": {"declared": 0.2, "measured": 0.2},
               "min_opening": {"declared": 0.036, "measured": 0.036}}
    verdict = opening_verdict(opening)
    assert verdict.status == PASS  # a choice to measure, not a fault
    assert "grasp.closed_gaps: [[-0.05, 0.0115], [0.0, 0.036]]" in verdict.note
    assert opening_verdict({**opening, "closed_gaps_declared": True}).note is None


def test_an_invalid_description_is_one_error_line_and_exit_status_2(tmp_path, capsys):
    robot = _kuka_copy(tmp_path, "bad_index", contact_links=[8, 99])
    assert main(["robot-check", robot, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "99" in err[0]
    assert not (tmp_path / "out").exists()


def test_the_help_says_what_is_checked(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["robot-check", "--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    assert "ROBOT" in text and "--out" in text and "self-collision" in text and "pinch" in text
