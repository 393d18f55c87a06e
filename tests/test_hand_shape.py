"""The hand's points the object prior keeps above the table, read off the robot's model when its
YAML gives none (``pipeline.seeding.hand_shape``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pipeline.objects.assets import ingest_object
from pipeline.seeding.hand_shape import open_hand_points
from pipeline.seeding.priors import object_prior
from pipeline.sim.robot_config import load_robot_config


def _lowest(points: np.ndarray, rotations: Rotation) -> np.ndarray:
    return np.min([rotations.apply(np.tile(p, (len(rotations), 1)))[:, 2] for p in points],
                  axis=0)


def test_the_open_allegro_from_its_model_spans_its_written_clear_points():
    # The six written points are the tips' and the palm corners' centres; the model's collision
    # boxes reach a little further. Under any orientation the model's lowest point is at most
    # 1.5 cm above the written one's, and not more than 5 cm below it.
    cfg = load_robot_config("kuka_allegro")
    derived, written = open_hand_points(cfg), np.asarray(cfg.prior["clear_points"], float)
    rotations = Rotation.random(500, random_state=0)
    gap = _lowest(derived, rotations) - _lowest(written, rotations)
    assert gap.max() <= 0.015 and gap.min() >= -0.05
    assert np.ptp(derived[:, 2]) > 0.2  # open fingers and thumb: over 20 cm from end to end


@pytest.mark.parametrize("robot", ["kuka_wsg50", "franka_panda", "so101"])
def test_grippers_of_meshes_have_points_too(robot):
    points = open_hand_points(load_robot_config(robot))
    assert points.shape[1] == 3 and len(points) >= 8
    assert np.all(np.ptp(points, axis=0) > 0.005)  # a solid, not a point or a plane


def test_a_hand_without_clear_points_gets_them_from_its_model():
    cfg = load_robot_config("kuka_allegro")
    bare = replace(cfg, prior={k: v for k, v in cfg.prior.items() if k != "clear_points"})
    manifest = ingest_object("mug", robot=cfg, log=lambda *a: None)
    prior = object_prior(manifest, bare)
    np.testing.assert_array_equal(prior.clear_points, open_hand_points(cfg))
    positions, quats, _ = prior.waypoints(np.random.default_rng(0), 20)
    for w, q in zip(positions, quats, strict=True):
        rotation = Rotation.from_quat(q)
        for k in (0, 1):
            z = w[k][2] + rotation[k].apply(prior.clear_points)[:, 2]
            # no lower than the object's floor: the table top, or a YAML's low_table_clearance
            # on an object that fewer than raise_below of the approaches clear
            assert np.all(z >= cfg.table_top_z + prior.table_clearance - 1e-6)
