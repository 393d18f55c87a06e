"""The golden fixture: results of the current code that a restructuring must reproduce exactly.

``python -m tests.golden.record`` (from the repository root) rewrites ``fixture.json``; do that
only for a change that is meant to alter results, and say so in the commit. The fixture holds:

* ``evaluations``: per robot and schedule, the full result (and a digest of the recorded
  trajectory) of committed grasps, a never-touching genome, a knock-over and seeded random
  genomes, at full fidelity;
* ``methods``: per robot, every QD method for a few generations on real physics (cached by
  genome: evaluation is deterministic), and every method on the toy problem for longer, with a
  digest of the asked genomes, of the outcome archive and of the metrics rows.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from pathlib import Path

import numpy as np

FIXTURE = Path(__file__).with_name("fixture.json")
DOMAINS = {"kuka_wsg50": "power_drill", "kuka_allegro": "mug"}
SCHEDULES = ("interpolate", "piecewise")
N_RANDOM = 5
REAL_BUDGET, REAL_BATCH = 12, 4  #: real physics: three generations of four
TOY_BUDGET, TOY_BATCH = 600, 20  #: toy problem: thirty generations of twenty
CMA_TOY_BUDGET = 1200  #: past two generations of 15 × 36, where the three CMA rules part


def digest(arrays: dict) -> str:
    """sha256 over the sorted keys and the bytes (with dtype and shape) of each array."""
    h = hashlib.sha256()
    for key in sorted(arrays):
        a = np.ascontiguousarray(arrays[key])
        h.update(f"{key}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def evaluation_genomes(robot: str, genome_size: int) -> dict[str, list[float]]:
    from tests.sim.grasps import GRASPS, KNOCKS_OVER_DRILL, NEVER_TOUCHES

    grasp = np.array(GRASPS[(robot, DOMAINS[robot])])
    out = {"grasp": grasp.tolist(),
           "grasp_nudged": np.clip(grasp + 0.05, -1, 1).tolist(),
           "never_touches": (NEVER_TOUCHES + [0.0] * (genome_size - 18))}
    if robot == "kuka_wsg50":
        out["knocks_over"] = KNOCKS_OVER_DRILL
    rng = np.random.default_rng(2024)
    for k in range(N_RANDOM):
        out[f"random_{k}"] = rng.uniform(-1, 1, genome_size).tolist()
    return out


def record_evaluations(world, robot: str) -> dict:
    from pipeline.sim.evaluation import evaluate

    out = {}
    for schedule in SCHEDULES:
        rows = {}
        for name, genome in evaluation_genomes(robot, world.robot_config.genome_size).items():
            result = evaluate(world, np.array(genome), schedule=schedule, record=True)
            # The recorded object size is the asset's extents, repeated, not simulated: the
            # fixture guards what the physics gives, as recorded before the size was.
            simulated = {k: v for k, v in result.trajectory.items() if k != "object_size"}
            rows[name] = {"genome": genome, "result": json.loads(json.dumps(result.to_dict())),
                          "trajectory_sha256": digest(simulated)}
        out[schedule] = rows
    return out


class CachedEvaluator:
    """An executor that evaluates each distinct genome once (evaluation is deterministic)."""

    workers = 1

    def __init__(self, world) -> None:
        self.world, self.cache = world, {}

    def map(self, genomes) -> list:
        from pipeline.sim.evaluation import evaluate

        out = []
        for g in np.asarray(genomes, float):
            key = g.tobytes()
            if key not in self.cache:
                self.cache[key] = evaluate(self.world, g)
            out.append(self.cache[key])
        return out


class _Recording:
    """Wraps an executor and hashes every batch it is asked to evaluate."""

    def __init__(self, inner) -> None:
        self.inner, self.hash = inner, hashlib.sha256()
        self.workers = 1

    def map(self, genomes) -> list:
        self.hash.update(np.ascontiguousarray(genomes, dtype=float).tobytes())
        return self.inner.map(genomes)


def run_method(name: str, cfg, executor, budget: int, batch: int) -> dict:
    from pipeline.qd.archives import success_elites
    from pipeline.qd.generation import new_state, run_generation
    from pipeline.qd.methods import MethodParams, make_method

    params = MethodParams(batch_size=batch, initial_population=batch)
    state = new_state("golden", make_method(name, cfg, 0, params), cfg, 0)
    recording = _Recording(executor)
    with tempfile.TemporaryDirectory() as folder:
        state = run_generation(state, recording, budget, Path(folder),
                               checkpoint_every=10**9)
    archive = state.tracker.outcome.data()
    order = np.argsort(archive["index"])
    return {"asked_sha256": recording.hash.hexdigest(),
            "outcome_archive_sha256": digest({k: np.asarray(v)[order]
                                              for k, v in archive.items()}),
            "success_cells": int(len(success_elites(state.tracker.outcome)["fitness"])),
            "rows_sha256": hashlib.sha256(json.dumps(state.rows, sort_keys=True)
                                          .encode()).hexdigest(),
            "last_row": json.loads(json.dumps(state.rows[-1]))}


def record_methods(world, cfg) -> dict:
    from pipeline.qd.methods import METHODS

    executor = CachedEvaluator(world)
    return {name: run_method(name, cfg, executor, REAL_BUDGET, REAL_BATCH) for name in METHODS}


def record_toy() -> dict:
    from pipeline.qd.methods import METHODS
    from pipeline.sim.robot_config import load_robot_config
    from tests.qd.toy import ToyExecutor

    cfg = load_robot_config("kuka_wsg50")
    return {name: run_method(
        name, cfg, ToyExecutor(), CMA_TOY_BUDGET if name.startswith("cma") else TOY_BUDGET,
        TOY_BATCH)
            for name in METHODS}


def record(robots=tuple(DOMAINS)) -> dict:
    from pipeline.objects.assets import asset_from_manifest, ingest_object
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    out = {"evaluations": {}, "methods": {}, "toy": record_toy()}
    for robot in robots:
        cfg = load_robot_config(robot)
        asset = asset_from_manifest(ingest_object(DOMAINS[robot], robot=cfg, log=lambda *a: None))
        with World(cfg, asset) as world:
            out["evaluations"][robot] = record_evaluations(world, robot)
            out["methods"][robot] = record_methods(world, cfg)
    return out


if __name__ == "__main__":
    import os

    shared = Path(__file__).resolve().parents[3] / "shared" / "assets"
    if "QDGRASP_ASSETS" not in os.environ and shared.is_dir():
        os.environ["QDGRASP_ASSETS"] = str(shared)
    FIXTURE.write_text(json.dumps(record(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {FIXTURE}")
