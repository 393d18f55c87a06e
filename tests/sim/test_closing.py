"""The ``waypoint`` closing rule: an untouched hand closes when the plan reaches waypoint 2, so
the WSG50's open V, which straddles a low object without touching it, can pinch it; the paper's
``touch`` rule never closes it. Early stops stay exact under the new rule."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.seeding.gripper import gripper_geometry
from pipeline.sim.controller import encode
from pipeline.sim.evaluation import evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World

WSG50 = load_robot_config("kuka_wsg50")


@pytest.fixture(scope="module")
def world():
    manifest = ingest_object("rubiks_cube", robot=WSG50, log=lambda *a: None)
    with World(WSG50, asset_from_manifest(manifest)) as w:
        yield w


def top_down(world, height: float, yaw: float = np.pi) -> np.ndarray:
    """A genome that lowers the open hand straight over the object until the pinch point is
    ``height`` above the table, then lifts: the fingers straddle the cube. ``yaw`` turns the
    closing axis about the vertical (at 0 the arm misses the pose: ``tests/sim/test_reach.py``)."""
    gripper = gripper_geometry(WSG50)
    x, z = np.array([np.cos(yaw), np.sin(yaw), 0.0]), np.array([0.0, 0.0, -1.0])
    rotation = Rotation.from_matrix(np.stack([x, np.cross(z, x), z], axis=1))
    centre = world.object_rest_position
    pinch = np.array([centre[0], centre[1], WSG50.table_top_z + height])
    second = pinch - rotation.apply(gripper.centre)
    positions = np.stack([second + [0, 0, 0.12], second, second + [0, 0, 0.15]])
    return encode(positions, np.repeat(rotation.as_quat()[None], 3, axis=0), WSG50)


def test_the_paper_rule_never_closes_a_hand_that_straddles_the_object(world):
    result = evaluate(world, top_down(world, 0.02), record=True)
    assert not result.touched and not result.success
    assert not result.trajectory["gripper_closed"].any()


def test_the_waypoint_rule_closes_at_waypoint_2_and_lifts_the_object(world):
    result = evaluate(world, top_down(world, 0.02), record=True, closing="waypoint")
    closed = result.trajectory["gripper_closed"]
    first = int(np.argmax(closed > 0))
    assert first == 2 * WSG50.control_steps // 3  # the plan's waypoint-2 step, untouched
    assert result.touched and result.touch_step > first  # the closing fingers touch it
    assert result.success
    object_z = result.trajectory["object_pose"][:, 2]
    assert object_z[-1] > object_z[0] + 0.05


@pytest.mark.parametrize("height", [0.0, 0.02, 0.1, 0.3])
def test_early_stops_are_exact_under_the_waypoint_rule(world, height):
    genome = top_down(world, height)
    genome[0] += 0.3 * (height > 0.05)  # far ones pass beside the cube
    exact = evaluate(world, genome, closing="waypoint", stopping="exact")
    never = evaluate(world, genome, closing="waypoint", stopping="never")
    assert {**exact.to_dict(), "sim_steps": 0} == {**never.to_dict(), "sim_steps": 0}
