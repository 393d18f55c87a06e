"""``python -m pipeline sweep``: the dataset path over many objects, resumable object by object,
failures listed with their reason, the same datasets on one process or a Dask cluster."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.cli import build_parser, main
from pipeline.cli.sweep import dataset_flags
from pipeline.cli.sweep_object import Job, verdict
from pipeline.cli.sweep_report import object_row
from pipeline.core.attempts import ATTEMPTS, attempts
from pipeline.core.rundir import RunDir
from pipeline.util.errors import UserError
from pipeline.util.lock import exclusive
from pipeline.util.paths import REPO_ROOT
from tests.meshes import box, cylinder, nan_mesh

#: one generation of 10 with the grasp prior: a few grasps of a box, about 25 s an object
TINY = ["--budget", "10", "--n-ed", "4", "--batch-size", "10", "--initial-population", "10",
        "--robustness-trials", "1"]
STAGES = ("ingest", "difficulty", "generate", "replay", "export")
#: what differs between two runs of the same dataset: when and how fast it ran
TIMINGS = {"started", "wall_seconds", "evals_per_second"}


def _manifest_times(run_dir: Path) -> dict[str, int]:
    return {s: (run_dir / s / "manifest.json").stat().st_mtime_ns for s in STAGES}


def test_sweep_has_help():
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(["sweep", "--help"])
    assert info.value.code == 0


def test_the_dataset_flags_go_on_and_the_sweeps_own_do_not():
    argv = ["sweep", "--objects", "mug,banana", "--out", "d", "--budget", "10",
            "--workers=2", "--executor", "dask", "--robot", "so101", "--force", "export",
            "--merge", "all"]
    assert dataset_flags(argv) == ["--budget", "10", "--force", "export"]


def test_an_unknown_object_is_one_line_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--objects", f"{box(tmp_path)},powerdrill", "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "error: unknown object 'powerdrill'; did you mean power_drill, 035_power_drill?"]
    assert not out.exists()


def test_a_bad_flag_of_one_object_is_refused_before_anything_runs(tmp_path, capsys):
    box(tmp_path)
    listing = tmp_path / "objects.yaml"
    out = tmp_path / "sweep"
    for item, message in (("{object: box.stl, budget: -1}", "error: box: --budget"),
                          ("{object: box.stl, no_such_flag: 1}",
                           "error: box: unrecognized arguments: --no-such-flag 1")):
        listing.write_text(f"- mug\n- {item}\n")
        assert main(["sweep", "--objects", str(listing), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(message)
        assert not (out / "runs").exists()


def test_an_unreachable_scheduler_is_one_line_and_no_object_runs(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--objects", str(box(tmp_path)), "--out", str(out),
                 "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach the Dask scheduler tcp://127.0.0.1:9" in err[0]
    assert not (out / "logs").exists()


def test_an_attempt_is_finished_refused_or_failed_with_one_line():
    assert verdict(0, ["dataset: 3 validated grasps"]) == ("finished", None)
    refusal = "error: mug: 6.2 kg is over the hand's 5 kg; nothing was searched (--force-search)"
    assert verdict(2, ["ingest: …", refusal]) == ("refused", refusal[len("error: "):])
    assert verdict(2, ["error: bad.obj: the mesh has NaN"]) == ("failed", "bad.obj: the mesh "
                                                                          "has NaN")
    assert verdict(-9, ["me_scs: 10/20"])[1].startswith("killed by SIGKILL")
    assert verdict(1, ["Traceback …", "ValueError: boom"]) == ("failed",
                                                              "exit 1: ValueError: boom")


@pytest.mark.slow
def test_a_failed_object_is_listed_the_others_finish_and_a_rerun_redoes_nothing(tmp_path,
                                                                                capsys):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    box(meshes)
    nan_mesh(meshes)  # fails ingestion
    out = tmp_path / "sweep"
    command = ["sweep", "--objects", str(meshes), "--out", str(out), *TINY,
               "--executor", "serial"]
    assert main(command) == 1  # an object failed
    index = json.loads((out / "sweep.json").read_text())
    rows = {r["name"]: r for r in index["objects"]}
    assert rows["box"]["status"] == "finished" and rows["box"]["validated_grasps"] > 0
    assert rows["box"]["cpu_seconds"] > 0 and rows["box"]["eta_o"] is not None
    assert rows["nan"]["status"] == "failed" and "NaN" in rows["nan"]["reason"]
    assert index["dataset_flags"] == TINY and index["code_version"]
    assert (out / "datasets" / "box" / "grasps_robomimic.hdf5").exists()
    readme = (out / "README.md").read_text()
    assert "[datasets/box](datasets/box)" in readme and "NaN" in readme
    printed = capsys.readouterr().out
    assert "| box | finished |" in printed and "failed: nan" in printed

    before = _manifest_times(out / "runs" / "box")
    assert main(command) == 1
    printed = capsys.readouterr().out
    assert "sweep: box: every stage up to date, skipped" in printed
    assert "sweep: box: running" not in printed and "sweep: nan: running" in printed
    assert _manifest_times(out / "runs" / "box") == before  # nothing of box ran again
    again = {r["name"]: r for r in json.loads((out / "sweep.json").read_text())["objects"]}
    assert again["box"]["reused"] and again["box"]["cpu_seconds"] == rows["box"]["cpu_seconds"]


def test_an_object_killed_by_sigkill_adds_what_the_sweep_saw_to_its_journal(tmp_path):
    # The journal holds the attempts that wrote their line; one SIGKILLed (the OOM killer)
    # could not, but the sweep measured it.
    run = tmp_path / "run"
    run.mkdir()
    (run / ATTEMPTS).write_text(json.dumps({"started": 1.0, "ended": 2.0, "wall_seconds": 1.0,
                                            "cpu_seconds": 0.5, "outcome": "interrupted"})
                                + "\n")
    job = Job("box", (), str(run), str(tmp_path / "data"), str(tmp_path / "box.log"))
    killed = {"status": "failed", "reason": "killed by SIGKILL", "exit": -signal.SIGKILL,
              "started": 3.0, "cpu_seconds": 7.25, "wall_seconds": 9.0}
    row = object_row(job, "box", killed, None)
    assert (row["cpu_seconds"], row["wall_seconds"], row["attempts"]) == (7.75, 10.0, 2)
    interrupted = {**killed, "exit": 130}  # it wrote its own line: not counted twice
    assert object_row(job, "box", interrupted, None)["cpu_seconds"] == 0.5


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def _dataset_files(folder: Path) -> dict[str, object]:
    """Every file of a dataset folder: its bytes, or for the two files that record the run's
    timings (dataset_info.json, and export_files.json, which hashes it) their content without
    them."""
    files = {}
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        name = str(path.relative_to(folder))
        if name == "dataset_info.json":
            files[name] = _without_timings(json.loads(path.read_text()))
        elif name == "export_files.json":
            listed = json.loads(path.read_text())
            del listed["files"]["dataset_info.json"]
            files[name] = listed
        else:
            files[name] = path.read_bytes()
    return files


@pytest.mark.slow
def test_a_two_worker_dask_cluster_makes_the_datasets_of_a_serial_sweep(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    box(meshes)
    cylinder(meshes)
    out = tmp_path / "sweep"  # the same path both times: datasets name their run folder
    base = ["--out", str(out), *TINY]
    # The box alone on one process; then the box and the cylinder at once on two Dask workers.
    assert main(["sweep", "--objects", str(meshes / "box.stl"), *base, "--executor",
                 "serial"]) == 0
    serial = {"box": _dataset_files(out / "datasets" / "box")}
    archives = {"box": (out / "runs" / "box" / "generate" / "success_archive.csv").read_bytes()}
    assert b"," in archives["box"]
    os.rename(out, tmp_path / "serial")
    assert main(["sweep", "--objects", str(meshes), *base, "--executor", "dask",
                 "--workers", "2"]) == 0
    rows = json.loads((out / "sweep.json").read_text())["objects"]
    assert [r["status"] for r in rows] == ["finished", "finished"]
    for name in serial:
        assert (out / "runs" / name / "generate" / "success_archive.csv").read_bytes() \
            == archives[name]
        assert _dataset_files(out / "datasets" / name) == serial[name]


@pytest.mark.slow
def test_after_kill_9_a_rerun_redoes_nothing(tmp_path, capsys):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    box(meshes)
    cylinder(meshes)
    out = tmp_path / "sweep"
    # Uniform genomes find no grasp in 20: nothing to replay or export, the cheapest whole path.
    command = ["sweep", "--objects", str(meshes), "--out", str(out), "--budget", "20",
               "--n-ed", "4", "--batch-size", "10", "--initial-population", "10",
               "--checkpoint-every", "10", "--prior", "uniform", "--workers", "1"]
    sweep = subprocess.Popen([sys.executable, "-m", "pipeline", *command], cwd=REPO_ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    second = RunDir(out / "runs" / "cylinder")
    try:  # box finished, cylinder searching: its first checkpoint is written
        deadline = time.time() + 240
        while not second.generate.checkpoint.exists() and time.time() < deadline:
            time.sleep(0.2)
        assert second.generate.checkpoint.exists(), "the sweep did not reach the cylinder"
    finally:
        os.kill(sweep.pid, signal.SIGKILL)
        sweep.wait()
    assert not second.generate.manifest.exists()  # killed mid-search
    finished = _manifest_times(out / "runs" / "box")
    deadline = time.time() + 30  # its Dask worker and the cylinder's command stop too
    while True:
        try:
            with exclusive(second.root, "run folder"):
                break
        except UserError:
            assert time.time() < deadline, "an orphan still holds the cylinder's run folder"
            time.sleep(0.5)
    assert main(command) == 0
    assert "sweep: box: every stage up to date, skipped" in capsys.readouterr().out
    assert _manifest_times(out / "runs" / "box") == finished
    log = (out / "logs" / "cylinder.log").read_text()
    for stage in ("ingest", "difficulty"):
        assert f"{stage}: up to date" in log
    assert "generate: resuming at" in log
    index = json.loads((out / "sweep.json").read_text())
    rows = {r["name"]: r for r in index["objects"]}
    assert {r["status"] for r in rows.values()} == {"finished"}
    # the sweep's wall time: while any object ran, over both invocations (an attempt's span is
    # kept to the ms, its wall_seconds to 10 ms: 5 ms of rounding each)
    attempts_made = sum(r["attempts"] for r in rows.values())
    assert 0 < index["summary"]["wall_seconds"] <= sum(
        r["wall_seconds"] for r in rows.values()) + 0.005 * attempts_made
    # The killed attempt wrote its own line on the way out (SIGTERMed by the sweep's death), so
    # the cylinder's cost is both attempts', not only the one the rerun saw.
    journal = attempts(second.root)
    assert [a["outcome"] for a in journal] == ["interrupted", "finished"]
    assert rows["cylinder"]["attempts"] == 2
    assert rows["cylinder"]["cpu_seconds"] == pytest.approx(
        sum(a["cpu_seconds"] for a in journal), abs=0.02)
    assert journal[0]["cpu_seconds"] > 0
