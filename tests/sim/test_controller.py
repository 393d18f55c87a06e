"""controller.encode is the inverse of decode: waypoints → genes → the same waypoints."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pipeline.sim.controller import decode, encode
from pipeline.sim.robot_config import load_robot_config


@pytest.mark.parametrize("robot", ["kuka_wsg50", "kuka_allegro"])
def test_encoded_waypoints_decode_to_themselves(robot):
    cfg = load_robot_config(robot)
    rng = np.random.default_rng(0)
    low, high = cfg.workspace.low, cfg.workspace.high
    positions = low + rng.uniform(0, 1, (20, 3, 3)) * (high - low)
    quaternions = Rotation.random(60, random_state=1).as_quat().reshape(20, 3, 4)
    primitive = rng.uniform(-1, 1, 20)
    genomes = encode(positions, quaternions, cfg, primitive)
    assert genomes.shape == (20, cfg.genome_size) and np.all(np.abs(genomes) <= 1)
    for genome, p, q, g in zip(genomes, positions, quaternions, primitive, strict=True):
        waypoints = decode(genome, cfg)
        np.testing.assert_allclose(waypoints.positions, p, atol=1e-12)
        # the same rotation (a quaternion and its negative are one)
        np.testing.assert_allclose(np.abs(np.sum(waypoints.quaternions * q, axis=1)), 1.0,
                                   atol=1e-9)
        if cfg.kind == "allegro":
            assert waypoints.primitive == decode(np.r_[genome[:18], g], cfg).primitive


def test_positions_outside_the_box_are_clipped_to_it():
    cfg = load_robot_config("kuka_wsg50")
    far = np.tile(cfg.workspace.high + 1.0, (3, 1))
    genome = encode(far, np.tile([0.0, 0.0, 0.0, 1.0], (3, 1)), cfg)
    np.testing.assert_allclose(decode(genome, cfg).positions, np.tile(cfg.workspace.high,
                                                                       (3, 1)))
