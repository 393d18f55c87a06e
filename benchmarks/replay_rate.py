"""Do a dataset's actions reproduce its demonstrations?

Question (issue 19): replayed open-loop from the reset scene, how many exported demonstrations lift
the object again, through our own playback (``pipeline.validation.validate.play_actions``) and
through the outsider script shipped in the dataset (``scene/replay.py``, plain pybullet)?

Usage: python -m benchmarks.replay_rate DATASET_DIR [--out FILE.json]
       (e.g. datasets/kuka_wsg50/power_drill after ``make dataset``)
Output: JSON with both rates, printed (and written to --out).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import h5py

from pipeline.formats.hdf5 import raw_actions
from pipeline.objects.assets import asset_from_manifest
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from pipeline.util.atomic import write_json
from pipeline.validation.validate import play_actions


def ours(dataset: Path) -> tuple[int, int]:
    info = json.loads((dataset / "dataset_info.json").read_text())
    manifest = json.loads(Path(info["stages"]["ingest"]["outputs"]["object"]).read_text())
    hdf5 = dataset / "grasps_robomimic.hdf5"
    with h5py.File(hdf5) as h5:
        demos = {name: int(h5[f"data/{name}"].attrs["primitive"]) for name in h5["data"]}
    held = 0
    with World(load_robot_config(info["robot"]), asset_from_manifest(manifest)) as world:
        for name, primitive in demos.items():
            held += bool(play_actions(world, raw_actions(hdf5, name), primitive)["held"])
    return held, len(demos)


def outsider(dataset: Path) -> tuple[int, int]:
    out = subprocess.run([sys.executable, str(dataset / "scene" / "replay.py")],
                         capture_output=True, text=True, check=True)
    last = out.stdout.strip().splitlines()[-1]  # "N of M demos lift the object again"
    lifted, _, total = last.split()[:3]
    return int(lifted), int(total)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    (held, n), (lifted, m) = ours(args.dataset), outsider(args.dataset)
    result = {"dataset": str(args.dataset), "demos": n,
              "play_actions_held": held, "play_actions_rate": held / n if n else None,
              "outsider_lifted": lifted, "outsider_rate": lifted / m if m else None}
    if args.out:
        write_json(args.out, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
