"""Where a multi-finger hand's fingertips meet, read off its model (robot-check's pinch)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pipeline.sim.bullet import pb
from pipeline.sim.pinch_probe import best_pinch, pinch_points, tip_link
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.robot_verdicts import PASS, SKIP, WARN, pinch_verdict
from pipeline.sim.robots import load_robot

#: the Allegro's index-thumb meeting point as first measured by hand (results README,
#: "Pinch centres"): what robot-check must find again from the model alone
MEASURED = (0.09, 0.045, 0.035)


@pytest.fixture(scope="module")
def allegro():
    cfg = load_robot_config("kuka_allegro")
    client = pb.connect(pb.DIRECT)
    try:
        robot = load_robot(cfg, client)
        yield cfg, robot, client, pinch_points(robot, client, cfg.hand.fingers,
                                               cfg.hand.primitives)
    finally:
        pb.disconnect(client)


def test_the_tip_is_the_link_fixed_beyond_the_last_joint(allegro):
    cfg, robot, client, _ = allegro
    index = {pb.getJointInfo(robot.body, j, physicsClientId=client)[1].decode(): j
             for j in range(pb.getNumJoints(robot.body, physicsClientId=client))}
    tip = tip_link(robot.body, client, index["joint_3.0"])
    assert pb.getJointInfo(robot.body, tip, physicsClientId=client)[12] == b"link_3.0_tip"


def test_the_allegro_pinches_index_and_thumb_where_it_was_measured_by_hand(allegro):
    cfg, _, _, pinches = allegro
    assert len(pinches) == len(cfg.hand.primitives)
    best = best_pinch(pinches, cfg.approach_axis, cfg.grasp_centre)
    assert best["fingers"] == ["index", "thumb"] and best["spread_m"] < 0.04
    assert 0.0 < best["closing_share"] < 1.0  # they meet on the way, then pass each other
    assert np.linalg.norm(np.subtract(best["centre_ik"], MEASURED)) < 0.025
    # the middle finger meets the thumb too, but in the fist, behind the palm layout's centre
    middle = next(p for p in pinches if p["fingers"] == ["middle", "thumb"])
    assert middle["centre_ik"][0] < cfg.grasp_centre[0]


def test_the_verdict_compares_the_yaml_with_the_measured_pinch(allegro):
    cfg, _, _, pinches = allegro
    pinch = {"primitives": pinches, "best": best_pinch(pinches, cfg.approach_axis,
                                                      cfg.grasp_centre)}
    off = pinch_verdict(replace(cfg, prior={**cfg.prior, "pinch_centre": None}), pinch)
    assert off.status == PASS and "pinch_primitive: 0" in off.note
    near = pinch_verdict(replace(cfg, prior={**cfg.prior, "pinch_centre": list(MEASURED)}),
                         pinch)
    assert near.status == PASS and "cm from it" in near.summary
    far = pinch_verdict(replace(cfg, prior={**cfg.prior, "pinch_centre": [0.2, 0.0, 0.0]}),
                        pinch)
    assert far.status == WARN and str(pinch["best"]["centre_ik"]) in far.fix
    assert pinch_verdict(cfg, None).status == SKIP
    assert pinch_verdict(cfg, {"primitives": pinches, "best": None}).status == PASS
