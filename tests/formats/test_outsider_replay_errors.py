"""The dataset's ``scene/replay.py`` on a missing or damaged input: one ``error:`` line on
stderr, exit status 2, nothing printed on stdout (no result of a half-done replay), and every
file left as it was. The script runs as an outsider runs it, ``python scene/replay.py``, in a
dataset folder made for each case (its scene is a stand-in: every case fails before the scene
is simulated, and the real scene's replay is tests/formats/test_scene.py's)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from pipeline.formats import outsider_replay

SCENE = {"simulation": {"engine": {}, "gravity": [0, 0, -9.81], "sim_steps_per_control": 10},
         "floor": {"position": [0, 0, 0]},
         "table": {"half_extents": [0.4, 0.4, 0.3], "mass": 0, "position": [0.5, 0, 0.3],
                   "lateralFriction": 1.0},
         "object": {"urdf": "object/object.urdf", "position": [0.5, 0, 0.65],
                    "orientation": [0, 0, 0, 1], "useMaximalCoordinates": False,
                    "dynamics": {}},
         "robot": {"model": "robot/model.sdf"}}


def _robomimic(path: Path, demos: int = 3, actions=None) -> Path:
    with h5py.File(path, "w") as h5:
        data = h5.create_group("data")
        data.attrs["action_scale"], data.attrs["action_offset"] = np.ones(8), np.zeros(8)
        for i in range(demos):
            demo = data.create_group(f"demo_{i}")
            demo.create_dataset("actions", data=np.zeros((5, 8)) if actions is None else actions)
            demo.attrs["primitive"] = 0
    return path


def _dataset(root: Path) -> Path:
    scene = root / "scene"
    (scene / "object").mkdir(parents=True)
    (scene / "robot").mkdir()
    shutil.copyfile(outsider_replay.__file__, scene / "replay.py")
    (scene / "scene.json").write_text(json.dumps(SCENE))
    (scene / "object" / "object.urdf").write_text("<robot name='object'/>")
    (scene / "robot" / "model.sdf").write_text("<sdf/>")
    _robomimic(root / "grasps_robomimic.hdf5")
    return root


def _cut(name: str, keep: float):
    def cut(root: Path) -> list[str]:
        data = (root / name).read_bytes()
        (root / name).write_bytes(data[:int(len(data) * keep)])
        return []
    return cut


def _no_actions(root: Path) -> list[str]:
    with h5py.File(root / "grasps_robomimic.hdf5", "a") as h5:
        del h5["data/demo_1/actions"]
    return []


def _write(name: str, text: str, *args: str):
    def write(root: Path) -> list[str]:
        (root / name).write_text(text)
        return list(args)
    return write


# (damage to the dataset → extra arguments, a fragment of the error line)
CASES = {
    "hdf5 missing": (lambda r: (r / "grasps_robomimic.hdf5").unlink() or [],
                     "grasps_robomimic.hdf5: no such file"),
    "--hdf5 missing": (lambda r: ["--hdf5", str(r / "other.hdf5")], "other.hdf5: no such file"),
    "hdf5 cut off": (_cut("grasps_robomimic.hdf5", 0.5),
                     "grasps_robomimic.hdf5 is damaged or not an HDF5 file (Unable to "
                     "synchronously open file (truncated file"),
    "hdf5 empty": (_cut("grasps_robomimic.hdf5", 0.0), "is damaged or not an HDF5 file"),
    "hdf5 is text": (_write("grasps_robomimic.hdf5", "demo_0: lifted\n"),
                     "is damaged or not an HDF5 file"),
    "not robomimic": (lambda r: h5py.File(r / "grasps_robomimic.hdf5", "w").close() or [],
                      "is not a robomimic file (no data group)"),
    "unknown demo": (lambda r: ["--demo", "demo_0", "demo_99"],
                     "no demo demo_99 in {root}/grasps_robomimic.hdf5 (it holds 3: demo_0 … "
                     "demo_2)"),
    "demo without actions": (_no_actions, "demo_1 cannot be read, the file is damaged"),
    "actions not finite": (lambda r: _robomimic(r / "grasps_robomimic.hdf5",
                                                actions=np.full((5, 8), np.nan)) and [],
                           "demo_0's actions are not all finite numbers"),
    "scene missing": (lambda r: (r / "scene" / "scene.json").unlink() or [],
                      "scene/scene.json is missing"),
    "scene cut off": (_cut("scene/scene.json", 0.5), "scene/scene.json is damaged or not JSON"),
    "scene not ours": (_write("scene/scene.json", "[]"), "is not a qd-grasp scene"),
    "object file missing": (lambda r: (r / "scene" / "object" / "object.urdf").unlink() or [],
                            "scene/object/object.urdf is missing: scene.json's object needs it"),
    "object urdf damaged": (_write("scene/object/object.urdf", "<robot name='x'><link"),
                            "pybullet cannot build the scene of"),
}


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts}


@pytest.mark.parametrize("case", CASES)
def test_a_bad_input_is_one_error_line_and_exit_2(case, tmp_path):
    root = _dataset(tmp_path / "dataset")
    damage, message = CASES[case]
    extra = damage(root)
    before = _files(root)
    done = subprocess.run([sys.executable, str(root / "scene" / "replay.py"), *extra],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr[-2000:]
    assert message.format(root=root) in lines[0]
    assert done.stdout.strip() == "" or case == "object urdf damaged", done.stdout
    assert "{" not in done.stdout  # no demo's result printed
    assert _files(root) == before


def test_the_shipped_script_imports_nothing_new():
    """Still plain pybullet + h5py: the error handling needs no module an outsider lacks."""
    import ast

    tree = ast.parse(Path(outsider_replay.__file__).read_text())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom)}
    assert imported <= {"__future__", "argparse", "json", "os", "pathlib", "h5py", "numpy",
                        "pybullet", "pybullet_data"}, imported
