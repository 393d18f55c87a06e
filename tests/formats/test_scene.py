"""The dataset's scene/ folder: an outsider's pybullet script replays a demo from it alone."""

from __future__ import annotations

import ast
import json
import subprocess
import sys

import numpy as np
import pytest

from pipeline.formats.hdf5 import action_limits, env_args, raw_actions, write_robomimic
from pipeline.formats.scene_folder import write_scene

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it


def test_the_shipped_replay_script_reproduces_our_own_playback(episodes, world, manifest,
                                                               tmp_path):
    from pipeline.validation.validate import play_actions

    dataset = tmp_path / "dataset"
    dataset.mkdir()
    hdf5 = dataset / "grasps_robomimic.hdf5"
    write_robomimic(hdf5, episodes(), env_args("kuka_wsg50", "power_drill", {}),
                    action_limits(world))
    scene = write_scene(dataset, world, manifest)
    for name in ("scene.json", "replay.py", "object/object.urdf", "object/collision.obj",
                 "object/visual.obj", "robot/" + json.loads(
                     (scene / "scene.json").read_text())["robot"]["model"].split("/")[-1]):
        assert (scene / name).is_file(), name
    model = next((scene / "robot").glob("*.sdf")).read_text()
    assert "/work/" not in model and "<uri>pybullet_data/kuka_iiwa/meshes/" in model
    assert "zlib" in (scene / "robot" / "pybullet_data" / "LICENSE.txt").read_text().lower()
    script = (scene / "replay.py").read_text()
    imported = set()
    for node in ast.walk(ast.parse(script)):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module.split(".")[0])
    assert imported <= {"__future__", "argparse", "json", "os", "pathlib", "h5py", "numpy",
                        "pybullet", "pybullet_data"}, imported

    out = subprocess.run([sys.executable, str(scene / "replay.py"), "--demo", "demo_0"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    outsider = json.loads(out.stdout.splitlines()[0])
    assert outsider["lifted"] and "1 of 1 demos lift the object again" in out.stdout

    with __import__("h5py").File(hdf5) as h5:
        primitive = int(h5["data/demo_0"].attrs["primitive"])
    ours = play_actions(world, raw_actions(hdf5, "demo_0"), primitive)
    assert np.allclose(outsider["object_position"], ours["object_position"], atol=1e-9)
    assert np.allclose(outsider["object_orientation"], ours["object_orientation"], atol=1e-9)
