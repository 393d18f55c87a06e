"""The object prior: genomes in [-1, 1], the same for the same seed, that decode to grasps of
the resting object's surface with the robot's approach axis against the surface normal."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pipeline.errors import UserError
from pipeline.objects import ingest_object
from pipeline.priors import ApproachParams, object_prior
from pipeline.sim.controller import decode
from pipeline.sim.robot_config import load_robot_config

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
    exact = object_prior(manifest, cfg, EXACT)(np.random.default_rng(1), 30)
    noisy = object_prior(manifest, cfg)(np.random.default_rng(1), 30)
    assert 0 < np.abs(noisy - exact)[:, :18].mean() < 0.05


def test_a_robot_without_its_tool_geometry_is_one_line(domain):
    cfg, manifest = domain
    raw = {k: v for k, v in cfg.raw.items() if k != "approach_axis"}
    bare = type(cfg)(**{**vars(cfg), "raw": raw})
    with pytest.raises(UserError, match="approach_axis / grasp_centre"):
        object_prior(manifest, bare)
