"""The command line: help everywhere, one-line errors with exit code 2, stages that skip."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.cli import build_parser, main
from pipeline.util.paths import REPO_ROOT


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline", *args], cwd=REPO_ROOT,
                          env=os.environ.copy(), capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("command", ["ingest", "difficulty", "generate", "replay", "export",
                                     "dataset", "evaluate", "objects", "policy-eval"])
def test_every_command_has_help(command):
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args([command, "--help"])
    assert info.value.code == 0


@pytest.mark.slow
def test_unknown_object_is_one_line_and_exit_2():
    out = _run("ingest", "--object", "powerdrill")
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "error: unknown object 'powerdrill'; did you mean power_drill, 035_power_drill?"]
    assert "Traceback" not in out.stderr


def test_missing_file_and_unknown_robot(tmp_path, capsys):
    assert main(["ingest", "--object", str(tmp_path / "nope.stl")]) == 2
    assert "mesh file not found" in capsys.readouterr().err
    assert main(["ingest", "--robot", "kuka_allegor", "--object", "mug"]) == 2
    assert "did you mean kuka_allegro" in capsys.readouterr().err


def test_ingest_stage_writes_manifest_and_skips_when_current(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["ingest", "--object", "mug", "--run-dir", str(run_dir)]) == 0
    manifest = (run_dir / "ingest" / "manifest.json").read_text()
    assert '"code_version"' in manifest and '"packages"' in manifest
    assert (run_dir / "ingest" / "object.json").exists()
    capsys.readouterr()
    assert main(["ingest", "--object", "mug", "--run-dir", str(run_dir)]) == 0
    assert "skipped" in capsys.readouterr().out
    cached = json.loads((run_dir / "ingest" / "object.json").read_text())["urdf"]
    shutil.rmtree(Path(cached).parent)  # the asset cache was cleared
    assert main(["ingest", "--object", "mug", "--run-dir", str(run_dir)]) == 0
    assert f"ingest: {cached} is missing, rerunning" in capsys.readouterr().out
    assert Path(cached).exists()


@pytest.mark.slow
def test_dataset_runs_every_stage_and_reuses_finished_ones(tmp_path, capsys):
    run_dir = tmp_path / "r"
    # Uniform genomes (about 1 in 2,000 grasps): 8 of them find none, the empty-dataset path.
    tiny = ["--n-ed", "4", "--budget", "8", "--batch-size", "4", "--initial-population", "4",
            "--executor", "serial", "--robustness-trials", "1", "--prior", "uniform",
            "--dataset-dir", str(tmp_path / "dataset")]
    assert main(["dataset", "--object", "mug", "--run-dir", str(run_dir), *tiny]) == 0
    out, err = capsys.readouterr()
    assert "0 validated grasps in" in out and "warning: the dataset has no grasps" in err
    for stage in ("ingest", "difficulty", "generate", "replay", "export"):
        assert (run_dir / stage / "manifest.json").exists()
    for name in ("grasps_robomimic.hdf5", "grasps.mcap", "coverage.png", "trajectories.png",
                 "dataset_info.json"):
        assert (tmp_path / "dataset" / name).exists()
    card = (tmp_path / "dataset" / "README.md").read_text()
    assert "# Grasp demonstrations" in card
    assert "Difficulty (4 uniform random genomes): η_o = " in card and "Wilson" in card
    assert main(["dataset", "--object", "mug", "--run-dir", str(run_dir), *tiny]) == 0
    out = capsys.readouterr().out
    assert out.count("skipped") == 5  # finished stages are reused
    # The closing table: one line per stage, what it did (reused here), where the files are.
    table = out[out.index("stage "):].splitlines()
    assert [line.split()[0] for line in table[1:6]] == ["ingest", "difficulty", "generate",
                                                        "replay", "export"]
    assert all("reused" in line for line in table[1:6])
    assert "8 evaluations" in table[3] and f"0 grasps → {tmp_path / 'dataset'}" in table[5]
    base = ["dataset", "--object", "mug", "--run-dir", str(run_dir), *tiny]
    assert main([*base, "--force", "export"]) == 0  # the search is kept, the export redone
    out = capsys.readouterr().out
    assert out.count("skipped") == 4 and "export: up to date" not in out
    assert main([*base, "--force", "exprot"]) == 2
    assert "--force names unknown stage(s) exprot" in capsys.readouterr().err
    shutil.rmtree(tmp_path / "dataset")  # deleted by hand: not "up to date"
    (run_dir / "generate" / "metrics.csv").unlink()
    assert main(base) == 0
    out = capsys.readouterr().out
    assert f"export: {tmp_path / 'dataset' / 'export_files.json'} is missing, rerunning" in out
    assert "generate: resuming at 8/8 evaluations" in out  # rebuilt from its checkpoint
    assert (tmp_path / "dataset" / "dataset_info.json").exists()
    assert (run_dir / "generate" / "metrics.csv").exists()


@pytest.mark.slow
def test_an_edited_mesh_is_reingested_and_the_search_starts_over(tmp_path, capsys):
    from tests.meshes import box

    mesh = box(tmp_path, extents=(0.05, 0.05, 0.12))
    run = ["generate", "--object", str(mesh), "--budget", "8", "--batch-size", "4",
           "--initial-population", "4", "--executor", "serial", "--run-dir", str(tmp_path / "r")]
    assert main(run) == 0
    before = (tmp_path / "r" / "ingest" / "object.json").read_text()
    capsys.readouterr()
    box(tmp_path, extents=(0.06, 0.05, 0.12))  # the same file, edited in place
    assert main(run) == 0
    out = capsys.readouterr().out
    assert "ingest: its inputs changed (mesh_sha256), rerunning" in out
    assert "generate: its inputs changed (upstream_sha256), rerunning" in out
    assert "the object or the robot changed since the checkpoint was written; starting " \
        "over" in out
    assert (tmp_path / "r" / "ingest" / "object.json").read_text() != before
    assert main(run) == 0 and capsys.readouterr().out.count("skipped") == 2
    cached = json.loads((tmp_path / "r" / "ingest" / "object.json").read_text())["urdf"]
    shutil.rmtree(Path(cached).parent)  # a cleared cache is rebuilt: the same object
    assert main(run) == 0
    out = capsys.readouterr().out
    assert "ingest: " in out and "is missing, rerunning" in out
    assert "generate: up to date" in out
    assert main([*run, "--force", "generate"]) == 0  # searches again, not "resuming at 8/8"
    out = capsys.readouterr().out
    assert "resuming" not in out and "generate: 8 evaluations" in out
    assert main([*run, "--force", "export"]) == 2
    assert "--force export: this command does not run it" in capsys.readouterr().err


@pytest.mark.parametrize("flag, message", [
    (["--valid-fraction", "1"], "--valid-fraction must be in [0, 1)"),
    (["--robustness-trials", "-1"], "--robustness-trials must be ≥ 0"),
    (["--cameras", "top"], "top"),
    (["--method", "me-sc"], "unknown method"),
    (["--budget", "0"], "--budget must be positive"),
])
def test_dataset_refuses_bad_flags_of_any_stage_before_running_one(tmp_path, capsys, flag,
                                                                     message):
    run_dir = tmp_path / "r"
    assert main(["dataset", "--object", "mug", "--run-dir", str(run_dir), *flag]) == 2
    assert message in capsys.readouterr().err
    assert not run_dir.exists()  # not even ingest ran


@pytest.mark.slow
def test_evaluate_replays_a_grasp_on_the_asset_the_ingest_flags_describe(capsys):
    from tests.sim.grasps import GRASPS

    genome = ",".join(repr(float(g)) for g in GRASPS[("kuka_wsg50", "power_drill")])
    assert main(["evaluate", "--object", "power_drill", f"--genome={genome}"]) == 0
    assert json.loads(capsys.readouterr().out)["success"] is True
    heavy = ["evaluate", "--object", "power_drill", "--mass", "20", f"--genome={genome}"]
    assert main(heavy) == 0  # a 20 kg drill: another asset, and the grasp no longer lifts it
    assert json.loads(capsys.readouterr().out)["success"] is False


def test_evaluate_rejects_a_bad_genome(capsys):
    assert main(["evaluate", "--object", "mug", "--genome", "1,2,x"]) == 2
    assert main(["evaluate", "--object", "mug", "--genome", "0.1,0.2"]) == 2
    assert "18 finite genes" in capsys.readouterr().err


@pytest.mark.slow
def test_an_edited_robot_yaml_reruns_every_stage_and_the_search_starts_over(tmp_path, capsys):
    from pipeline.util.paths import CONFIG_DIR

    robot = tmp_path / "my_robot.yaml"
    text = (CONFIG_DIR / "robots" / "kuka_wsg50.yaml").read_text()
    robot.write_text(text)
    run = ["generate", "--robot", str(robot), "--object", "power_drill", "--budget", "8",
           "--batch-size", "4", "--initial-population", "4", "--executor", "serial",
           "--run-dir", str(tmp_path / "r")]
    assert main(run) == 0
    assert main(run) == 0
    assert "generate: up to date" in capsys.readouterr().out
    robot.write_text(text.replace("finger_force: 10.0", "finger_force: 0.5"))
    assert main(run) == 0
    out = capsys.readouterr().out
    assert "ingest: its inputs changed (robot_sha256), rerunning" in out
    assert "generate: its inputs changed (robot_sha256), rerunning" in out
    assert "the object or the robot changed since the checkpoint was written" in out
