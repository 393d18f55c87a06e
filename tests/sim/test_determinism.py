"""Same genome ⇒ bit-identical result: repeated, after other evaluations, in a fresh process."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from pipeline.sim.evaluation import evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.paths import REPO_ROOT
from tests.sim.grasps import GRASPS

pytestmark = pytest.mark.slow  # real physics end to end


def _same(a, b) -> bool:
    if a.to_dict() != b.to_dict():
        return False
    return all(np.array_equal(a.trajectory[k], b.trajectory[k]) for k in a.trajectory)


def test_repeatable_in_process_and_after_other_evaluations(ingested):
    cfg = load_robot_config("kuka_wsg50")
    genome = np.array(GRASPS[("kuka_wsg50", "power_drill")])
    rng = np.random.default_rng(0)
    with World(cfg, ingested("power_drill")) as world:
        first = evaluate(world, genome, record=True)
        again = evaluate(world, genome, record=True)
        for _ in range(3):
            evaluate(world, rng.uniform(-1, 1, cfg.genome_size))
        later = evaluate(world, genome, record=True)
    assert first.success
    assert _same(first, again) and _same(first, later)


def test_allegro_repeatable_after_other_evaluations(ingested):
    cfg = load_robot_config("kuka_allegro")
    genome = np.array(GRASPS[("kuka_allegro", "mug")])
    with World(cfg, ingested("mug", "kuka_allegro")) as world:
        first = evaluate(world, genome, record=True)
        evaluate(world, np.random.default_rng(1).uniform(-1, 1, cfg.genome_size))
        later = evaluate(world, genome, record=True)
    assert _same(first, later)


def test_identical_in_a_fresh_process(ingested):
    genome = GRASPS[("kuka_wsg50", "mug")]
    with World(load_robot_config("kuka_wsg50"), ingested("mug")) as world:
        here = evaluate(world, np.array(genome)).to_dict()
    out = subprocess.run(
        [sys.executable, "-m", "pipeline", "evaluate", "--robot", "kuka_wsg50", "--object", "mug",
         f"--genome={','.join(repr(g) for g in genome)}"],
        cwd=REPO_ROOT, env=os.environ.copy(), capture_output=True, text=True, check=True)
    there = json.loads(out.stdout)
    assert there == json.loads(json.dumps(here))
