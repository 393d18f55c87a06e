"""kill -9 in any stage, then the same command again: the run folder and the dataset are byte
for byte those of a run that was never interrupted (timings and process ids aside)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.util.paths import REPO_ROOT
from tests.sim.grasps import GRASPS

pytestmark = pytest.mark.slow  # real physics end to end, several runs

#: What differs between two uninterrupted runs: timings, process ids, provenance (and the
#: journal of attempts, which holds the timings of each command: pipeline.core.attempts).
VARYING = {".qd-grasp.lock", "manifest.json", "checkpoint.npz", "summary.json",
           "dataset_info.json", "export_files.json", "attempts.jsonl"}
STAGES = ("ingest", "difficulty", "generate", "replay", "export")


def _seed_table(path: Path) -> Path:
    """A genome table holding the committed drill grasp, so the tiny run has one to replay."""
    genes = GRASPS[("kuka_wsg50", "power_drill")]
    header = ["cell", "success", "fitness", "descriptor_x", "descriptor_y", "descriptor_z",
              *(f"gene_{k}" for k in range(len(genes)))]
    path.write_text(",".join(header) + "\n" + ",".join(
        ["0", "True", "0.5", "0", "0", "0", *(repr(float(g)) for g in genes)]) + "\n")
    return path


def _command(tmp_path: Path, name: str) -> list[str]:
    return [sys.executable, "-m", "pipeline", "dataset", "--object", "power_drill",
            "--budget", "12", "--batch-size", "4", "--initial-population", "4", "--n-ed", "6",
            "--robustness-trials", "1", "--executor", "serial",
            "--init-from", str(_seed_table(tmp_path / "seed.csv")),
            "--run-dir", str(tmp_path / name), "--dataset-dir", str(tmp_path / f"{name}_data")]


def _contents(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name not in VARYING}


def _running(tmp_path: Path, name: str, stage: str) -> bool:
    """Whether the run has started ``stage`` (its folder, or export's staging folder, exists)."""
    if stage == "export":
        return any(tmp_path.glob(f".{name}_data.partial-*"))
    return (tmp_path / name / stage).is_dir()


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> tuple[dict, dict]:
    tmp_path = tmp_path_factory.mktemp("reference")
    subprocess.run(_command(tmp_path, "run"), cwd=REPO_ROOT, check=True, capture_output=True,
                   timeout=600)
    return _contents(tmp_path / "run"), _contents(tmp_path / "run_data")


@pytest.mark.parametrize("stage", STAGES)
def test_kill_9_in_a_stage_then_rerun_equals_an_uninterrupted_run(stage, tmp_path, reference):
    command = _command(tmp_path, "run")
    killed = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not _running(tmp_path, "run", stage) and killed.poll() is None \
            and time.time() < deadline:
        time.sleep(0.01)
    time.sleep(0.3)  # inside the stage's work, not at its first line
    if killed.poll() is None:
        os.kill(killed.pid, signal.SIGKILL)
    killed.wait()
    rerun = subprocess.run(command, cwd=REPO_ROOT, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    run, data = reference
    assert _contents(tmp_path / "run") == run
    assert _contents(tmp_path / "run_data") == data
    files = json.loads((tmp_path / "run_data" / "export_files.json").read_text())["files"]
    assert set(files) - {"dataset_info.json"} == set(data)
    assert not [p for p in tmp_path.iterdir() if ".partial-" in p.name or ".old-" in p.name]
