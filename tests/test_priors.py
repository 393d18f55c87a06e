"""The object prior: genomes in [-1, 1], the same for the same seed, that decode to grasps of
the resting object's surface with the robot's approach axis against the surface normal."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pipeline.objects.assets import ingest_object
from pipeline.seeding.approach import ApproachParams, approach_params, prior_settings
from pipeline.seeding.priors import object_prior, start_orientation
from pipeline.sim.controller import decode
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.errors import UserError

EXACT = ApproachParams(noise=0.0)


@pytest.fixture(scope="module", params=["kuka_wsg50", "kuka_allegro"])
def domain(request):
    cfg = load_robot_config(request.param)
    return cfg, ingest_object("power_drill", robot=cfg, log=lambda *a: None)


def test_genomes_are_in_the_box_and_deterministic_per_seed(domain):
    cfg, manifest = domain
    prior = object_prior(manifest, cfg)
    a = prior(np.random.default_rng(3), 50)
    assert a.shape == (50, cfg.genome_size) and np.all(np.abs(a) <= 1.0)
    np.testing.assert_array_equal(a, object_prior(manifest, cfg)(np.random.default_rng(3), 50))
    assert not np.array_equal(a, prior(np.random.default_rng(4), 50))
    # its per-candidate caches (alignment, nearest roll) now hold what both draws used
    np.testing.assert_array_equal(a, prior(np.random.default_rng(3), 50))


def test_genomes_decode_to_an_approach_of_the_surface_along_its_normal(domain):
    cfg, manifest = domain
    prior = object_prior(manifest, cfg, EXACT)
    positions, quats, picked = prior.waypoints(np.random.default_rng(0), 40)
    genomes = prior(np.random.default_rng(0), 40)
    points, normals = prior.points[picked], prior.normals[picked]
    for genome, point, normal in zip(genomes, points, normals, strict=True):
        w = decode(genome, cfg)
        rotation = Rotation.from_quat(w.quaternions)
        centres = w.positions + rotation.apply(prior.centre)
        # far outside → just inside the surface → lifted; the tool axis against the normal
        np.testing.assert_allclose(centres[0], point + EXACT.far * normal, atol=1e-6)
        np.testing.assert_allclose(centres[1], point - EXACT.depth * normal, atol=1e-6)
        assert centres[2][2] > centres[1][2] and np.allclose(centres[2][:2], centres[1][:2])
        np.testing.assert_allclose(rotation.apply(prior.axis), np.tile(-normal, (3, 1)),
                                   atol=1e-6)
    # the surface points are on the resting object: near its pose, above the table
    centre = np.array([*cfg.object_position, cfg.table_top_z])
    assert np.all(np.linalg.norm(points[:, :2] - centre[:2], axis=1) < 0.2)
    assert np.all(points[:, 2] > cfg.table_top_z - 1e-3) and np.all(normals[:, 2] >= -0.3)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)


def test_noise_keeps_genomes_close_to_the_exact_approach(domain):
    cfg, manifest = domain
    own = approach_params(cfg)  # the robot's layout (the Allegro's own, pipeline/seeding/priors.py)
    exact = object_prior(manifest, cfg, replace(own, noise=0.0))(np.random.default_rng(1), 30)
    noisy = object_prior(manifest, cfg)(np.random.default_rng(1), 30)
    assert 0 < np.abs(noisy - exact)[:, :18].mean() < 0.05


def test_the_parallel_gripper_keeps_the_default_layout_and_its_recorded_settings():
    cfg = load_robot_config("kuka_wsg50")
    assert approach_params(cfg) == ApproachParams()
    assert prior_settings(approach_params(cfg)) == {
        "kind": "object", "far": 0.1, "depth": 0.02, "lift": 0.15, "noise": 0.02,
        "max_down": 0.3, "candidates": 4000}


def test_the_allegro_lifts_at_waypoint_2_near_its_start_roll_and_above_the_table():
    # Its reflex holds the plan for 50 of 150 control steps: a touched rollout ends at
    # waypoint 2, so that one must already be lifted (pipeline/seeding/priors.py).
    cfg = load_robot_config("kuka_allegro")
    manifest = ingest_object("mug", robot=cfg, log=lambda *a: None)
    params = approach_params(cfg)
    assert params.early_lift and params.roll_spread is not None
    assert "early_lift" in prior_settings(params)
    exact = replace(params, noise=0.0)
    prior = object_prior(manifest, cfg, exact)
    positions, quats, picked = prior.waypoints(np.random.default_rng(0), 40)
    start = start_orientation(cfg)
    for genome, point, normal in zip(prior(np.random.default_rng(0), 40), prior.points[picked],
                                     prior.normals[picked], strict=True):
        w = decode(genome, cfg)
        rotation = Rotation.from_quat(w.quaternions)
        centres = w.positions + rotation.apply(prior.centre)
        up = np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(centres[0], point + exact.far * normal - exact.drop * up,
                                   atol=1e-6)
        inside = point - exact.depth * normal + exact.lift * up
        top = cfg.workspace.high[2]
        if w.positions[1][2] < top - 1e-6:  # not clipped to the workspace's top
            np.testing.assert_allclose(centres[1], inside, atol=1e-6)
        assert centres[2][2] >= centres[1][2] - 1e-9
        np.testing.assert_allclose(rotation.apply(prior.axis), np.tile(-normal, (3, 1)),
                                   atol=1e-6)
        # within roll_spread (+ the 5° grid) of the roll nearest the start orientation
        rolls = [Rotation.from_rotvec(normal * a) * rotation[0]
                 for a in np.linspace(-np.pi, np.pi, 73)]
        nearest = min((start.inv() * r).magnitude() for r in rolls)
        assert (start.inv() * rotation[0]).magnitude() <= nearest + exact.roll_spread + 0.1
        for k in (0, 1):  # the hand's clear points above the table top
            z = w.positions[k][2] + rotation[k].apply(prior.clear_points)[:, 2]
            assert np.all(z > cfg.table_top_z + exact.table_clearance)


def test_an_unknown_prior_setting_is_one_line():
    cfg = load_robot_config("kuka_allegro")
    bare = replace(cfg, prior={"lfit": 0.1})
    with pytest.raises(UserError, match="unknown prior: setting"):
        approach_params(bare)


def test_a_robot_without_its_tool_geometry_is_one_line(domain):
    cfg, manifest = domain
    bare = replace(cfg, approach_axis=None)
    with pytest.raises(UserError, match="approach_axis / grasp_centre"):
        object_prior(manifest, bare)


def test_a_hand_the_table_blocks_is_told_so_with_the_shares(tmp_path):
    # The Allegro's layout (waypoint 1 low and outside, the hand's clear points above the
    # table) fits no approach to an object 3 cm tall: the refusal names the table, not the box.
    from tests.meshes import box

    cfg = load_robot_config("kuka_allegro")
    manifest = ingest_object(str(box(tmp_path, extents=(0.12, 0.08, 0.03))), robot=cfg,
                             log=lambda *a: None)
    unraised = replace(approach_params(cfg), raise_to_clear=0.0)
    with pytest.raises(UserError, match=r"put the hand in the table: of 1,000 laid out on this "
                                        r"object \(3\.\d cm tall\), 1000 fit the workspace box "
                                        r"and 0 keep"):
        object_prior(manifest, cfg, unraised)(np.random.default_rng(0), 10)


def test_a_low_object_gets_approaches_raised_just_clear_of_the_table(tmp_path):
    # The Allegro's open thumb reaches 13 cm past its palm: on an object 3 cm tall every
    # approach as laid out puts it in the table. Raised by at most raise_to_clear, each waypoint
    # by its own shortfall, the hand's clear points end just above the table top.
    from tests.meshes import box

    cfg = load_robot_config("kuka_allegro")
    manifest = ingest_object(str(box(tmp_path, extents=(0.12, 0.08, 0.03))), robot=cfg,
                             log=lambda *a: None)
    exact = replace(approach_params(cfg), noise=0.0)
    assert exact.raise_to_clear > 0
    prior = object_prior(manifest, cfg, exact)
    assert prior.raise_by == exact.raise_to_clear
    # with low_table_clearance, a low object's clear points may go that far into the table
    lower = object_prior(manifest, cfg, replace(exact, low_table_clearance=-0.02))
    assert lower.table_clearance == -0.02 < exact.table_clearance == prior.table_clearance
    positions, quats, picked = prior.waypoints(np.random.default_rng(0), 30)
    up = np.array([0.0, 0.0, 1.0])
    floor = cfg.table_top_z + prior.table_clearance
    raised = []
    for w, q, point, normal in zip(positions, quats, prior.points[picked],
                                   prior.normals[picked], strict=True):
        rotation = Rotation.from_quat(q)
        lowest = [w[k][2] + rotation[k].apply(prior.clear_points)[:, 2].min() for k in (0, 1)]
        assert min(lowest) >= floor - 1e-6
        centre = w[0] + rotation[0].apply(prior.centre)
        unraised = point + exact.far * normal - exact.drop * up
        np.testing.assert_allclose(centre[:2], unraised[:2], atol=1e-9)  # only raised
        lift = centre[2] - unraised[2]
        assert -1e-9 <= lift <= exact.raise_to_clear + 1e-9
        if lift > 1e-6:  # raised just enough: the lowest clear point on the table top
            assert lowest[0] == pytest.approx(floor, abs=1e-6)
        raised.append(lift)
    assert max(raised) > 0.01
    # The mug has enough approaches that clear the table as laid out: none is raised, and its
    # hand stays above the table.
    mug = object_prior(ingest_object("mug", robot=cfg, log=lambda *a: None), cfg, exact)
    assert mug.raise_by == 0.0 and mug.table_clearance == exact.table_clearance
