"""The grasp prior: antipodal pairs that fit the gripper's opening, pinched from above the table,
deterministic per seed; objects no pair of which fits are refused in one line."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pipeline.objects.assets import ingest_object
from pipeline.seeding.antipodal import PinchParams, antipodal_pairs, grasp_prior
from pipeline.seeding.graspability import assess, why_ungraspable
from pipeline.seeding.gripper import gripper_geometry
from pipeline.seeding.surface import oriented_surface
from pipeline.sim.controller import decode
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.errors import UserError
from tests import meshes

EXACT = PinchParams(noise=0.0, depth_spread=0.0)
WSG50 = load_robot_config("kuka_wsg50")
#: the WSG50's closed-finger gap by depth, as robot-check measures it (m, m)
SWING = ((-0.05, 0.0115), (-0.04, 0.0173), (-0.03, 0.0235), (-0.02, 0.0306), (-0.01, 0.0393),
         (0.0, 0.036), (0.01, 0.0319), (0.02, 0.0277), (0.03, 0.0236))


@pytest.fixture(scope="module")
def banana():
    return ingest_object("banana", robot=WSG50, log=lambda *a: None)


def _box(tmp_path, extents, mass=0.5):
    return ingest_object(str(meshes.box(tmp_path, extents)), mass=mass, robot=WSG50,
                         log=lambda *a: None)


def test_genomes_are_in_the_box_and_deterministic_per_seed(banana):
    prior = grasp_prior(banana, WSG50)
    a = prior(np.random.default_rng(3), 50)
    assert a.shape == (50, WSG50.genome_size) and np.all(np.abs(a) <= 1.0)
    np.testing.assert_array_equal(a, grasp_prior(banana, WSG50)(np.random.default_rng(3), 50))
    assert not np.array_equal(a, prior(np.random.default_rng(4), 50))


def test_genomes_pinch_a_pair_along_its_axis_from_above_the_table(banana):
    prior = grasp_prior(banana, WSG50, EXACT)
    gripper = gripper_geometry(WSG50)
    genomes = prior(np.random.default_rng(0), 40)
    _, _, picked = prior.waypoints(np.random.default_rng(0), 40)
    for genome, k in zip(genomes, picked, strict=True):
        w = decode(genome, WSG50)
        rotation = Rotation.from_quat(w.quaternions[1])
        # The centre, or deeper for a pair too thin for it (pinch_depths)
        point = gripper.pinch_points(prior.widths[k:k + 1])[0]
        pinch = w.positions[1] + rotation.apply(point)
        np.testing.assert_allclose(pinch, prior.midpoints[k], atol=1e-6)
        closing = rotation.apply(gripper.closing)
        assert abs(closing @ prior.axes[k]) == pytest.approx(1.0, abs=1e-6)
        approach = rotation.apply(gripper.approach)
        assert approach[2] <= EXACT.max_up + 1e-9  # never from below
        np.testing.assert_allclose(w.positions[0], w.positions[1] - EXACT.far * approach,
                                   atol=1e-6)
        assert w.positions[2][2] > w.positions[1][2]  # waypoint 3 lifts
        assert pinch[2] >= WSG50.table_top_z + EXACT.clearance - 1e-9


def test_pairs_of_a_box_are_its_widths_and_opposed(tmp_path):
    manifest = _box(tmp_path, (0.04, 0.08, 0.06))
    points, normals, planes = oriented_surface(manifest, WSG50)
    mid, axes, widths = antipodal_pairs(points, normals, planes, (0.0, 0.07), 30.0)
    assert len(mid) > 100
    np.testing.assert_allclose(widths, np.abs(axes) @ np.array([0.04, 0.08, 0.06]),
                               atol=1e-3)  # each axis is along a box axis
    # the 0.08 side does not fit 0.07; only the 0.04 and 0.06 sides are pinched
    assert set(np.round(widths, 3)) <= {0.04, 0.06}
    assert np.all(np.isclose(np.abs(axes).max(axis=1), 1.0, atol=1e-6))


def test_an_object_wider_than_the_opening_in_every_direction_is_one_line(tmp_path):
    manifest = _box(tmp_path, (0.25, 0.25, 0.25))
    with pytest.raises(UserError, match=r"fits kuka_wsg50's opening \(19\.0 cm\)") as info:
        grasp_prior(manifest, WSG50)
    assert "\n" not in str(info.value)


def test_a_robot_without_a_gripper_geometry_is_one_line(banana):
    allegro = load_robot_config("kuka_allegro")
    with pytest.raises(UserError, match="no grasp: block") as info:
        grasp_prior(banana, allegro)
    assert "\n" not in str(info.value)


def test_a_smaller_opening_keeps_fewer_pairs(banana):
    wide = grasp_prior(banana, WSG50)
    narrow = grasp_prior(banana, WSG50, replace(PinchParams(), margin=0.15))
    assert 0 < len(narrow.midpoints) < len(wide.midpoints)


def test_a_holdable_object_has_no_reason(banana):
    assert why_ungraspable(banana, WSG50) is None
    assert assess(banana, WSG50) == (None, None)  # 97 % of its pinches fit


def test_an_object_pinched_only_end_to_end_is_searched_with_a_warning(tmp_path):
    rod = ingest_object(str(meshes.box(tmp_path, (0.12, 0.02, 0.02), name="rod.stl")),
                        robot=WSG50, log=lambda *a: None)
    reason, caveat = assess(rod, WSG50)
    assert reason is None  # its 12 cm end-to-end pinch fits
    assert caveat.startswith("only 8.3% of rod's pinches (two opposite faces) fit kuka_wsg50's "
                             "fingers (2.5-18.0 cm; ")
    assert caveat.endswith("are thinner): expect few grasps")


def test_too_wide_too_heavy_and_undescribed_hands_are_told(tmp_path, banana):
    wide = why_ungraspable(_box(tmp_path, (0.25, 0.25, 0.25)), WSG50)
    assert "is wider than the opening in every direction: its narrowest pinch (two opposite " \
           "faces) is 25.0 cm, the fingers take 2.5-18.0 cm (kuka_wsg50)" in wide
    thin = why_ungraspable(_box(tmp_path, (0.015, 0.015, 0.015)), WSG50)
    assert "is too thin to pinch: its widest pinch (two opposite faces) is 1.5 cm, the " \
           "closed fingers squeeze nothing thinner than 2.5 cm (kuka_wsg50)" in thin
    long = why_ungraspable(_box(tmp_path, (0.3, 0.01, 0.01)), WSG50)
    assert "has no pinch between 2.5 and 18.0 cm: its pinches are 1.0 cm or less and 30.0 cm " \
           "or more (kuka_wsg50)" in long
    swinging = replace(WSG50, grasp=replace(WSG50.grasp, closed_gaps=SWING))
    thin = why_ungraspable(_box(tmp_path, (0.012, 0.012, 0.012), mass=0.01), swinging)
    assert "closed fingers squeeze nothing thinner than 1.6 cm" in thin  # 1.15 cm deepest
    heavy = ingest_object(str(meshes.box(tmp_path, (0.05, 0.05, 0.06), name="heavy.stl")),
                          mass=40.0, robot=WSG50, log=lambda *a: None)
    assert "weighs 40.00 kg" in why_ungraspable(heavy, WSG50)
    assert why_ungraspable(banana, load_robot_config("kuka_allegro")) is None  # not described


def test_a_fixed_jaw_lands_beside_the_pair_not_on_it(banana):
    """One jaw moving onto a fixed one: the fixed face goes JAW_CLEARANCE beside the pair's
    near side, so the midpoint moves with the pair's width."""
    from pipeline.seeding.gripper import JAW_CLEARANCE

    block = replace(WSG50.grasp, fixed_jaw=True)
    cfg = replace(WSG50, grasp=block)
    prior = grasp_prior(banana, cfg, EXACT)
    gripper = gripper_geometry(cfg)
    assert gripper.fixed_jaw
    genomes = prior(np.random.default_rng(0), 20)
    _, _, picked = prior.waypoints(np.random.default_rng(0), 20)
    for genome, k in zip(genomes, picked, strict=True):
        w = decode(genome, cfg)
        rotation = Rotation.from_quat(w.quaternions[1])
        face = w.positions[1] + rotation.apply(gripper.centre)
        closing = rotation.apply(gripper.closing)
        # the face is ahead of the midpoint along the closing direction, by w/2 + clearance
        offset = 0.5 * prior.widths[k] + JAW_CLEARANCE
        np.testing.assert_allclose(face - prior.midpoints[k], offset * closing, atol=1e-6)


def test_a_pair_too_thin_for_the_centre_is_pinched_deeper_with_the_tips_above_the_table(
        tmp_path):
    """The WSG50's fingers swing: closed, 3.6 cm apart at the centre, 1.2 cm 5 cm deeper (as
    robot-check measures them; its YAML leaves grasp.closed_gaps out, measured worse on the
    mug). A 2.8 cm marker lying flat is squeezed only deeper, and the open tips then reach past
    it: the approach tilts so that they stay above the table."""
    from pipeline.seeding.gripper import SQUEEZE

    cfg = replace(WSG50, grasp=replace(WSG50.grasp, closed_gaps=SWING))
    gripper = gripper_geometry(cfg)
    depths = gripper.pinch_depths(np.array([0.028, 0.05]))
    assert depths[1] == 0.0  # wide enough for the centre: as without a profile
    profile = gripper.closed_gaps[np.argsort(gripper.closed_gaps[:, 0])]
    assert np.interp(depths[0], profile[:, 0], profile[:, 1]) <= 0.028 - SQUEEZE + 1e-9
    parallel = replace(gripper, closed_gaps=None)
    assert np.all(parallel.pinch_depths(np.array([0.01, 0.028])) == 0.0)

    marker = _box(tmp_path, (0.028, 0.13, 0.025), mass=0.02)
    prior = grasp_prior(marker, cfg, EXACT)
    assert prior.laid_out().all()  # pairs no approach lays out above the table are dropped
    genomes = prior(np.random.default_rng(0), 30)
    _, _, picked = prior.waypoints(np.random.default_rng(0), 30)
    for genome, k in zip(genomes, picked, strict=True):
        w = decode(genome, cfg)
        rotation = Rotation.from_quat(w.quaternions[1])
        depth = gripper.pinch_depths(prior.widths[k:k + 1])[0]
        tips = w.positions[1] + rotation.apply(gripper.centre)  # the open tips (depth 0)
        if depth < 0:  # deeper: the tips past the pair, above the table all the same
            approach = rotation.apply(gripper.approach)
            np.testing.assert_allclose(tips, prior.midpoints[k] - depth * approach, atol=1e-6)
        assert tips[2] >= WSG50.table_top_z - 1e-9


def test_an_arm_of_five_joints_approaches_in_the_plane_through_its_base():
    """The SO-101 (a pan, three pitches, a roll) points its fingers only in the vertical plane
    through its base and the target: the prior draws approaches there, not all around."""
    from pipeline.seeding.antipodal import PLANE_BAND

    so101 = load_robot_config("so101")
    ball = ingest_object("golf_ball", robot=so101, log=lambda *a: None)
    prior = grasp_prior(ball, so101, EXACT)
    gripper = gripper_geometry(so101)
    positions, quaternions, picked = prior.waypoints(np.random.default_rng(0), 20)
    for q, k in zip(quaternions[:, 1], picked, strict=True):
        approach = Rotation.from_quat(q).apply(gripper.approach)
        radial = (prior.midpoints[k] - np.asarray(so101.base_position)) * [1, 1, 0]
        normal = np.cross([0, 0, 1.0], radial / np.linalg.norm(radial))
        assert abs(approach @ normal) <= np.sin(PLANE_BAND) + 1e-9


def test_the_family_prior_draws_the_families_asked_and_is_the_grasp_prior_otherwise(banana):
    from pipeline.seeding.families import FAMILY_NAMES
    from pipeline.seeding.family_prior import FamilyPrior

    grasps = grasp_prior(banana, WSG50)
    prior = FamilyPrior(grasps)
    np.testing.assert_array_equal(prior(np.random.default_rng(2), 8),
                                  grasps(np.random.default_rng(2), 8))
    assert grasps.long_axis is not None  # a banana lies long
    available = [FAMILY_NAMES[f] for f in np.flatnonzero(prior.available)]
    assert "top" in available and "end" in available
    own = prior.families(prior(np.random.default_rng(3), 60))  # the prior's own shares
    for family in np.flatnonzero(prior.available):
        drawn = prior.families(prior(np.random.default_rng(3), 10, np.full(10, family)))
        # The prior's noise moves some across a family's border (oblique is a 30° band).
        assert np.mean(drawn == family) >= max(0.5, np.mean(own == family)), (
            FAMILY_NAMES[family], drawn)
