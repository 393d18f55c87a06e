"""Pinches for a multi-finger hand: a second layout of the object prior, its genomes told apart
from the palm layout's by their primitive gene, drawn in the shares asked for; and the plan
step at which ``--closing waypoint`` closes an untouched hand, per robot."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.qd.variation import Seeding
from pipeline.seeding.pinch_prior import PinchPrior, object_sampler
from pipeline.seeding.priors import ObjectPrior, object_prior
from pipeline.sim.controller import decode
from pipeline.sim.evaluation import PlausibilityLimits, Rollout
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.errors import UserError

PINCH = (0.09, 0.045, 0.035)  #: the Allegro's index-thumb meeting point (results README)


@pytest.fixture(scope="module")
def allegro():
    cfg = load_robot_config("kuka_allegro")
    return cfg, ingest_object("mug", robot=cfg, log=lambda *a: None)


def with_pinch(cfg, **extra):
    return replace(cfg, prior={**cfg.prior, "pinch_centre": list(PINCH), **extra})


def test_without_a_pinch_centre_the_sampler_is_the_object_prior_draw_for_draw(allegro):
    cfg, manifest = allegro
    cfg = replace(cfg, prior={**cfg.prior, "pinch_centre": None})
    sampler = object_sampler(manifest, cfg)
    assert isinstance(sampler, ObjectPrior)
    np.testing.assert_array_equal(sampler(np.random.default_rng(3), 12),
                                  object_prior(manifest, cfg)(np.random.default_rng(3), 12))


def test_pinches_put_the_meeting_point_where_the_palm_layout_puts_its_centre(allegro):
    cfg, manifest = allegro
    sampler = object_sampler(manifest, with_pinch(cfg, noise=0.0))
    assert isinstance(sampler, PinchPrior) and Seeding(sampler).has_families
    families = np.array([0, 1] * 10)
    genomes = sampler(np.random.default_rng(5), 20, families)
    np.testing.assert_array_equal(sampler.families(genomes), families)
    primitives = np.array([decode(g, cfg).primitive for g in genomes])
    assert np.all(primitives[families == 1] == 0) and np.all(primitives[families == 0] != 0)
    # Waypoint 1 of the layout (early_lift): the grasp centre ``far`` outside a surface point
    # and ``drop`` below it. For a pinch that centre is the pinch point, for the palm its own.
    p = sampler.params
    starts = (sampler.pinch.points + p.far * sampler.pinch.normals
              - p.drop * np.array([0.0, 0.0, 1.0]))
    for genome, family in zip(genomes, families, strict=True):
        w = decode(genome, cfg)
        rotation = Rotation.from_quat(w.quaternions[0])
        gap = {name: np.min(np.linalg.norm(starts - (w.positions[0] + rotation.apply(c)),
                                           axis=1))
               for name, c in (("pinch", PINCH), ("palm", cfg.grasp_centre))}
        right, wrong = (gap["pinch"], gap["palm"]) if family else (gap["palm"], gap["pinch"])
        assert right < 1e-4 and wrong > 10 * right  # decode rounds the genes a little


def test_without_a_bandit_the_pinch_share_is_drawn(allegro):
    cfg, manifest = allegro
    sampler = object_sampler(manifest, with_pinch(cfg, pinch_share=0.25))
    genomes = sampler(np.random.default_rng(0), 400)
    assert 0.18 < sampler.families(genomes).mean() < 0.32
    again = sampler(np.random.default_rng(0), 400)
    np.testing.assert_array_equal(genomes, again)  # deterministic per seed


def test_a_pinch_primitive_the_hand_lacks_is_one_line(allegro):
    cfg, manifest = allegro
    with pytest.raises(UserError, match="pinch_primitive"):
        object_sampler(manifest, with_pinch(cfg, pinch_primitive=6))


def test_the_untouched_hand_closes_at_the_robots_waypoint_close_step(allegro):
    cfg, manifest = allegro
    genome = np.zeros(cfg.genome_size)
    for robot, expected in ((replace(cfg, waypoint_close_step=None), 100),
                            (replace(cfg, waypoint_close_step=65), 65)):
        world = World(robot, asset_from_manifest(manifest))
        try:
            rollout = Rollout(world, genome, "interpolate", PlausibilityLimits(),
                              closing="waypoint")
            assert rollout.close_step == expected
            assert Rollout(world, genome, "interpolate", PlausibilityLimits()).close_step is None
        finally:
            world.close()



def test_a_bandit_shares_out_palm_and_pinch_only_where_the_robot_has_a_pinch(allegro):
    from pipeline.seeding.options import prior_has_families

    cfg, _ = allegro
    assert prior_has_families("object", with_pinch(cfg))
    assert not prior_has_families("object", replace(cfg, prior={**cfg.prior,
                                                                "pinch_centre": None}))
    assert prior_has_families("grasp", cfg) and not prior_has_families("uniform", cfg)
