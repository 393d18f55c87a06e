"""How heavy an object can a robot's gripper pinch and lift? (the ``max_payload`` of its YAML)

Question: with the ``waypoint`` closing rule and a straight top-down pinch (the grasp prior's
layout, no noise), which masses of a 5 × 5 × 6 cm box does the robot lift and hold through the
success window, at three pinch heights? The heaviest mass held at every height is the payload
the robot YAML's ``grasp.max_payload`` may declare (ingest refuses heavier objects before a
search, ``pipeline.seeding.graspability``).

Usage: QDGRASP_ASSETS=../shared/assets python -m benchmarks.gripper_limits [--robot kuka_wsg50]
       [--masses 1,2,3,4,5,6,7,8]
Output: benchmarks/results/gripper_limits/<robot>.json (per mass: success at each height)
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from pipeline.objects.assets import asset_from_manifest, ingest_object
from pipeline.seeding.gripper import gripper_geometry
from pipeline.sim.controller import encode
from pipeline.sim.evaluation import evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT

OUT = REPO_ROOT / "benchmarks" / "results" / "gripper_limits"
BOX = (0.05, 0.05, 0.06)  #: m
HEIGHTS = (0.015, 0.025, 0.035)  #: m above the table of the pinch point
YAW = np.pi  #: closing axis along -x (kuka_wsg50's arm reaches this pinch: tests/sim/test_reach.py)


def top_down(world: World, height: float) -> np.ndarray:
    """The straight top-down pinch of the object's centre at ``height`` above the table."""
    cfg, gripper = world.robot_config, gripper_geometry(world.robot_config)
    world_axes = np.stack([np.array([0.0, 0.0, -1.0]), [np.cos(YAW), np.sin(YAW), 0.0]], axis=1)
    link_axes = np.stack([gripper.approach, gripper.closing], axis=1)
    rotation = Rotation.align_vectors(world_axes.T, link_axes.T)[0]
    centre = world.object_rest_position
    pinch = np.array([centre[0], centre[1], cfg.table_top_z + height])
    second = pinch - rotation.apply(gripper.centre)
    positions = np.stack([second + [0, 0, 0.12], second, second + [0, 0, 0.15]])
    return encode(positions, np.repeat(rotation.as_quat()[None], 3, axis=0), cfg)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_wsg50")
    parser.add_argument("--masses", default="1,2,3,4,5,6,7,8")
    args = parser.parse_args()
    cfg = load_robot_config(args.robot)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for mass in (float(m) for m in args.masses.split(",")):
            path = Path(tmp) / f"box_{mass:g}kg.stl"
            trimesh.creation.box(extents=BOX).export(path)
            manifest = ingest_object(str(path), mass=mass, robot=cfg, log=lambda *a: None)
            with World(cfg, asset_from_manifest(manifest)) as world:
                held = [evaluate(world, top_down(world, h), closing="waypoint").success
                        for h in HEIGHTS]
            rows.append({"mass_kg": mass, "held": held})
            print(json.dumps(rows[-1]), flush=True)
    every = [r["mass_kg"] for r in rows if all(r["held"])]
    result = {"robot": args.robot, "box_m": BOX, "heights_m": HEIGHTS, "rows": rows,
              "heaviest_held_at_every_height_kg": max(every) if every else None}
    write_json(OUT / f"{args.robot}.json", result)
    print(json.dumps({k: v for k, v in result.items() if k != "rows"}))


if __name__ == "__main__":
    main()
