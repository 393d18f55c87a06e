"""Safety: one command per run folder, --force replaces only what we wrote, damaged state files
are named with the way out, and a damaged success archive is never trusted."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from pipeline.cli import main
from pipeline.util.lock import exclusive
from pipeline.util.paths import REPO_ROOT

MUG = ["--robot", "kuka_wsg50", "--object", "mug"]
SMALL = ["--robot", "kuka_wsg50", "--object", "power_drill", "--budget", "10",
         "--batch-size", "5", "--initial-population", "5", "--executor", "serial"]


def _error(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_a_second_command_on_a_busy_run_folder_fails_at_once_naming_the_holder(tmp_path,
                                                                              capsys):
    run_dir = tmp_path / "run"
    with exclusive(run_dir, "run folder"):
        assert main(["ingest", *MUG, "--run-dir", str(run_dir)]) == 2
        assert f"run folder {run_dir} is in use by PID {os.getpid()}" in _error(capsys)
    assert main(["ingest", *MUG, "--run-dir", str(run_dir)]) == 0  # released with the block


def test_the_lock_of_a_killed_command_does_not_block_the_next(tmp_path):
    run_dir = tmp_path / "run"
    script = ("import os, sys; from pipeline.util.lock import exclusive\n"
              f"with exclusive(__import__('pathlib').Path({str(run_dir)!r}), 'run folder'):\n"
              "    os.kill(os.getpid(), 9)\n")
    killed = subprocess.run([sys.executable, "-c", script], cwd=REPO_ROOT, timeout=60)
    assert killed.returncode == -9
    assert (run_dir / ".qd-grasp.lock").read_text().strip().isdigit()  # left behind, unlocked
    with exclusive(run_dir, "run folder"):
        pass


def test_force_never_replaces_a_folder_we_did_not_write(tmp_path, capsys):
    foreign = tmp_path / "my_thesis"
    foreign.mkdir()
    (foreign / "chapter1.tex").write_text("years of work")
    for extra in ([], ["--force", "export"], ["--force"]):
        assert main(["export", *MUG, "--run-dir", str(tmp_path / "run"), "--dataset-dir",
                     str(foreign), *extra]) == 2
        assert "is not a qd-grasp dataset" in _error(capsys)
    assert (foreign / "chapter1.tex").read_text() == "years of work"
    assert not (tmp_path / "run").exists()  # refused before anything ran


def test_stale_staging_folders_of_killed_exports_are_removed(tmp_path):
    from pipeline.formats.destination import remove_stale_staging

    destination = tmp_path / "datasets" / "mug"
    destination.parent.mkdir(parents=True)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = destination.with_name(f".mug.partial-{dead}")
    live = destination.with_name(f".mug.partial-{os.getpid()}")
    other = destination.with_name(f".bowl.partial-{dead}")
    for folder in (stale, live, other):
        folder.mkdir()
    remove_stale_staging(destination)
    assert not stale.exists() and live.exists() and other.exists()


def test_a_damaged_manifest_is_named_and_force_gets_past_it(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["ingest", *MUG, "--run-dir", str(run_dir)]) == 0
    manifest = run_dir / "ingest" / "manifest.json"
    manifest.write_text(manifest.read_text()[:40])  # truncated, as by a full disk
    capsys.readouterr()
    assert main(["ingest", *MUG, "--run-dir", str(run_dir)]) == 2
    assert _error(capsys) == (f"error: {manifest} is damaged; pass --force ingest to redo the "
                              f"ingest stage")
    assert main(["ingest", *MUG, "--run-dir", str(run_dir), "--force", "ingest"]) == 0
    assert json.loads(manifest.read_text())["stage"] == "ingest"


def test_a_damaged_ingested_object_is_made_again(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["ingest", *MUG, "--run-dir", str(run_dir)]) == 0
    obj = run_dir / "ingest" / "object.json"
    good = json.loads(obj.read_text())
    obj.write_text(obj.read_text()[:100])
    capsys.readouterr()
    assert main(["ingest", *MUG, "--run-dir", str(run_dir)]) == 0
    assert "(damaged) is missing, rerunning" in capsys.readouterr().out
    assert json.loads(obj.read_text())["urdf"] == good["urdf"]


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["cut at a row boundary", "cut mid-row", "edited"])
@pytest.mark.parametrize("grasps, name, recorded", [
    ("elites", "success_archive.csv", ("success_archive_sha256", "success_cells")),
    ("all", "successes.csv", ("successes_sha256", "successes"))])
def test_replay_refuses_search_results_generate_did_not_write(tmp_path, capsys, damage, grasps,
                                                              name, recorded):
    from pipeline.objects.catalogue import file_sha256

    run_dir = tmp_path / "run"
    assert main(["generate", *SMALL, "--run-dir", str(run_dir)]) == 0
    # As if generate had found two successes: the file and what its manifest records of it.
    path = run_dir / "generate" / name
    header = path.read_text().splitlines(keepends=True)[0]
    first = "12," if name == "successes.csv" else ""  # the evaluation number
    rows = [f"{first}{cell},True,0.5," + ",".join(["0.1"] * (header.count(",") - 2
                                                              - bool(first))) + "\n"
            for cell in (7, 9)]
    path.write_text(header + "".join(rows))
    manifest_path = run_dir / "generate" / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["outputs"].update({recorded[0]: file_sha256(path), recorded[1]: 2})
    manifest_path.write_text(json.dumps(manifest))
    path.write_text({"cut at a row boundary": header + rows[0],
                     "cut mid-row": header + rows[0] + rows[1][:9],
                     "edited": header + rows[0] + rows[1].replace("0.5", "0.9")}[damage])
    capsys.readouterr()
    assert main(["replay", *SMALL, "--run-dir", str(run_dir), "--robustness-trials", "0",
                 "--grasps", grasps]) == 2
    assert f"{path} is not the file generate wrote" in _error(capsys)
    assert not (run_dir / "replay" / "manifest.json").exists()
