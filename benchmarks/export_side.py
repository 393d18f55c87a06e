"""Does writing the LeRobot copy in a second process halve the export's wall time? (issue 30,
item 3)

Question: for one replay artifact, how long does ``bundle.write_formats`` take in one process
(``side=False``) and with the LeRobot copy written in a second one beside the rest
(``side=True``, the default from ``SIDE_FROM`` grasps on two cores)? Both alternate twice in
one run (wall time and CPU time of this process and its children), so the ratio holds on a
noisy machine; the two datasets are compared file for file.

Usage: python -m benchmarks.export_side --grasps RUN/replay/grasps.h5 --object power_drill
       [--robot kuka_wsg50] [--repeats 2]
Output: benchmarks/results/export_side/<robot>__<object>.json, printed too.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import resource
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline.formats.bundle import Source, write_formats
from pipeline.objects.assets import ingest_object
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT
from pipeline.util.provenance import code_version

OUT = REPO_ROOT / "benchmarks" / "results" / "export_side"


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)  # the side process, once joined
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _files(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def measure(grasps: Path, robot: str, obj: str, repeats: int) -> dict:
    manifest = ingest_object(obj, robot=load_robot_config(robot), log=lambda *a: None)
    source = Source(grasps, robot, manifest)
    times: dict[bool, list[tuple[float, float]]] = {False: [], True: []}
    files: dict[bool, dict] = {}
    with tempfile.TemporaryDirectory() as scratch:
        for _ in range(repeats):
            for side in (False, True):
                folder = Path(scratch) / str(side)
                shutil.rmtree(folder, ignore_errors=True)
                cpu, wall = _cpu(), time.perf_counter()
                out = write_formats(folder, source, {}, side=side)
                times[side].append((time.perf_counter() - wall, _cpu() - cpu))
                files[side] = _files(folder)
    wall = {side: float(np.median([w for w, _ in t])) for side, t in times.items()}
    cpu = {side: float(np.median([c for _, c in t])) for side, t in times.items()}
    return {"robot": robot, "object": obj, "grasps": str(grasps), "demos": out["demos"],
            "repeats": repeats, "code_version": code_version(),
            "one_process": {"wall_s": wall[False], "cpu_s": cpu[False]},
            "side_process": {"wall_s": wall[True], "cpu_s": cpu[True]},
            "wall_speedup": wall[False] / wall[True],
            "same_files": files[False] == files[True],
            "runs": {str(side): t for side, t in times.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=Path, required=True, help="a replay stage's grasps.h5")
    parser.add_argument("--object", required=True)
    parser.add_argument("--robot", default="kuka_wsg50")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    result = measure(args.grasps, args.robot, args.object, args.repeats)
    write_json(OUT / f"{args.robot}__{args.object}.json", result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
