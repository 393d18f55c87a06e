"""A full disk, a read-only folder: one line naming the file, exit 2, nothing that looks finished,
and a rerun once the disk is fixed makes the same bytes an uninterrupted run makes.

The disk is filled for real, unprivileged: the command runs in a subprocess whose file size
limit (``RLIMIT_FSIZE``, SIGXFSZ ignored) makes every write past it fail with EFBIG, HDF5's own
C-level writes included, where a full disk fails with ENOSPC. Each stage runs uninterrupted
first (the reference), its outputs are deleted, it runs into the limit, then again without it,
at the same paths, and must write the reference's bytes.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.util import disk
from pipeline.util.disk import disk_error, writing
from pipeline.util.h5writer import H5Writer
from pipeline.util.paths import REPO_ROOT
from tests.meshes import box
from tests.sim.grasps import GRASPS

SEARCH = ["--robot", "kuka_wsg50", "--object", "power_drill", "--executor", "serial",
          "--budget", "4", "--batch-size", "4", "--initial-population", "4"]
REPLAY = [*SEARCH, "--robustness-trials", "0"]
RERUN = "rerun the same command to resume"
#: runs ``pipeline.cli.main(argv[2:])`` with writes past argv[1] bytes refused (EFBIG). The
#: code version is asked first: git (``git status`` rewrites the index) must not run under the
#: limit, which would leave the repository's index.lock behind.
LIMITED = ("import resource, signal, sys\n"
           "from pipeline.util.provenance import code_version\n"
           "code_version()\n"
           "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
           "resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[1]),) * 2)\n"
           "from pipeline.cli import main\n"
           "sys.exit(main(sys.argv[2:]))\n")


def _limited(limit: int, *argv: str) -> str:
    """Run the command with writes past ``limit`` bytes refused; returns its one error line,
    having checked the exit status (2, not a crash) and that nothing else was printed wrong."""
    out = subprocess.run([sys.executable, "-c", LIMITED, str(limit), *argv], cwd=REPO_ROOT,
                         env=os.environ.copy(), capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stderr[-3000:]
    assert "Traceback" not in out.stderr and "Exception ignored" not in out.stderr
    errors = [line for line in out.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and out.stderr.rstrip().endswith(errors[0]), out.stderr[-3000:]
    assert errors[0].startswith("error: file too large writing ") and RERUN in errors[0]
    return errors[0]


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and err.endswith(errors[0]), err  # after progress bars only
    return errors[0]


def _hashes(*paths: Path, skip: tuple[str, ...] = ("manifest.json",)) -> dict[str, str]:
    """sha256 of every file under ``paths`` (files or folders) but those named in ``skip``, by
    name (a file) or path inside the folder: comparable between two run folders."""
    files = {path.name: path for path in paths if path.is_file()}
    for folder in (path for path in paths if path.is_dir()):
        files.update({str(p.relative_to(folder)): p for p in folder.rglob("*") if p.is_file()})
    return {name: hashlib.sha256(p.read_bytes()).hexdigest() for name, p in sorted(files.items())
            if p.name not in skip}


def _without(path: Path, *keys: str) -> dict:
    """A JSON file but its timing ``keys``, the only bytes two runs of a stage differ in."""
    return {k: v for k, v in json.loads(path.read_text()).items() if k not in keys}


@pytest.fixture(scope="module")
def searched(tmp_path_factory, plant_archive) -> Path:
    """A run folder of the drill, searched, with a grasp known to reproduce planted as found
    (a search this short finds none)."""
    run_dir = tmp_path_factory.mktemp("searched") / "run"
    assert main(["generate", *SEARCH, "--run-dir", str(run_dir)]) == 0
    row = {"cell": 7, "success": True, "fitness": 0.5, "descriptor_x": 0.0,
           "descriptor_y": 0.0, "descriptor_z": 0.0}
    row.update({f"gene_{k}": g for k, g in enumerate(GRASPS[("kuka_wsg50", "power_drill")])})
    plant_archive(run_dir, pd.DataFrame([row]))
    return run_dir


def _copy(run_dir: Path, tmp_path: Path, *stages: str) -> Path:
    """A copy of ``run_dir`` in ``tmp_path`` (only ``stages``' folders, if named)."""
    for name in stages or [p.name for p in run_dir.iterdir() if p.is_dir()]:
        shutil.copytree(run_dir / name, tmp_path / "run" / name)
    return tmp_path / "run"


@pytest.mark.slow
def test_ingest_into_a_full_cache_names_the_file_and_leaves_no_half_built_asset(tmp_path,
                                                                               monkeypatch):
    monkeypatch.setenv("QDGRASP_CACHE", str(tmp_path / "cache"))
    run_dir, objects = tmp_path / "run", tmp_path / "cache" / "objects"
    argv = ["ingest", "--object", str(box(tmp_path)), "--run-dir", str(run_dir)]
    assert main(argv) == 0
    expected = _hashes(objects, skip=("manifest.json",))
    expected_object = _without(run_dir / "ingest" / "object.json", "ingest_seconds")
    shutil.rmtree(objects)
    shutil.rmtree(run_dir)
    # trimesh names no file when its write fails: the line names the cache's folder.
    assert f"writing {objects} (" in _limited(200, *argv)
    assert not list((run_dir / "ingest").iterdir())  # no manifest, no object.json
    assert list(objects.iterdir()) == []  # no asset, and no staging folder of the failed build
    assert main(argv) == 0
    assert _hashes(objects, skip=("manifest.json",)) == expected  # asset manifests: timings
    assert _without(run_dir / "ingest" / "object.json", "ingest_seconds") == expected_object


@pytest.mark.slow
def test_difficulty_resumes_from_its_counts_after_a_full_disk(tmp_path, searched, capsys):
    run_dir = _copy(searched, tmp_path, "ingest")
    argv = ["difficulty", "--robot", "kuka_wsg50", "--object", "power_drill", "--n-ed", "4",
            "--executor", "serial", "--run-dir", str(run_dir)]
    assert main(argv) == 0
    result = run_dir / "difficulty" / "difficulty.json"
    expected, size = _hashes(result), result.stat().st_size
    shutil.rmtree(result.parent)
    # Room for the counts after the one batch, not for the result.
    line = _limited(size - 1, *argv)
    assert f"writing {result} (" in line and "needed" in line
    assert (result.parent / "difficulty.partial.json").exists()
    assert not result.exists() and not (result.parent / "manifest.json").exists()
    capsys.readouterr()
    assert main(argv) == 0
    assert "difficulty: resuming at 4/4 genomes" in capsys.readouterr().out
    assert _hashes(result) == expected


@pytest.mark.slow
def test_generate_resumes_from_its_last_checkpoint_after_a_full_disk(tmp_path, searched, capsys):
    run_dir = _copy(searched, tmp_path, "ingest")
    # At full fidelity the search keeps no rollouts (pipeline.core.search_records): the
    # checkpoint is the only file a generation writes, so its size decides which one fails.
    argv = ["generate", *SEARCH, "--budget", "4", "--batch-size", "2", "--initial-population",
            "2", "--checkpoint-every", "2", "--fidelity", "full", "--run-dir", str(run_dir)]
    assert main(argv) == 0
    folder = run_dir / "generate"
    tables = [folder / f"{name}.csv" for name in ("metrics", "outcome_archive",
                                                  "success_archive", "successes")]
    timings = ("wall_seconds", "evals_per_second")
    expected, summary = _hashes(*tables), _without(folder / "summary.json", *timings)
    size = (folder / "checkpoint.npz").stat().st_size
    shutil.rmtree(folder)
    # The size of the checkpoint after 2 evaluations (a budget-2 run's, in another folder).
    half = _copy(searched, tmp_path / "half", "ingest")
    assert main([*argv[:-1], str(half), "--budget", "2"]) == 0
    size_2 = (half / "generate" / "checkpoint.npz").stat().st_size
    # The compressed timings make sizes vary by a few bytes from run to run: the limit lies
    # halfway between, so the one after 2 evaluations fits and the one after 4 does not.
    assert size - size_2 > 64
    line = _limited((size + size_2) // 2, *argv)
    assert f"writing {folder / 'checkpoint.npz'} (" in line and "needed" in line
    assert sorted(p.name for p in folder.iterdir()) == ["checkpoint.npz"]
    capsys.readouterr()
    assert main(argv) == 0
    assert "generate: resuming at 2/4 evaluations" in capsys.readouterr().out
    assert _hashes(*tables) == expected
    assert _without(folder / "summary.json", *timings) == summary


@pytest.fixture(scope="module")
def replayed(tmp_path_factory, searched) -> tuple[Path, dict[str, str]]:
    """``searched`` replayed uninterrupted: the run folder and its replay outputs' hashes."""
    run_dir = _copy(searched, tmp_path_factory.mktemp("replayed"))
    assert main(["replay", *REPLAY, "--run-dir", str(run_dir)]) == 0
    return run_dir, _hashes(*_replay_outputs(run_dir))


def _replay_outputs(run_dir: Path) -> tuple[Path, Path]:
    return run_dir / "replay" / "grasps.h5", run_dir / "replay" / "summary.json"


@pytest.mark.slow
def test_replay_into_a_full_disk_is_an_error_not_a_crash_inside_hdf5(tmp_path, searched,
                                                                     replayed):
    run_dir = _copy(searched, tmp_path)
    argv = ["replay", *REPLAY, "--run-dir", str(run_dir)]
    folder, outputs = run_dir / "replay", _replay_outputs(run_dir)
    reference, expected = replayed
    line = _limited(_replay_outputs(reference)[0].stat().st_size // 2, *argv)
    assert f"writing {folder / '.grasps.h5.chunks' / '00000.h5'} (" in line  # a segfault once
    assert not any(p.exists() for p in (*outputs, folder / "manifest.json"))
    assert list((folder / ".grasps.h5.chunks").iterdir()) == []  # no half-written chunk
    assert main(argv) == 0
    assert _hashes(*outputs) == expected


@pytest.mark.slow
def test_replay_checks_the_space_for_its_file_and_resumes_from_its_chunks(tmp_path, searched,
                                                                          replayed,
                                                                          monkeypatch, capsys):
    run_dir = _copy(searched, tmp_path)
    argv = ["replay", *REPLAY, "--run-dir", str(run_dir)]
    folder, outputs = run_dir / "replay", _replay_outputs(run_dir)
    monkeypatch.setattr(disk, "free_bytes", lambda path: 1000)  # a disk nearly full
    capsys.readouterr()
    assert main(argv) == 2
    line = _error(capsys)
    assert line.startswith(f"error: not enough space to write {outputs[0]} (1 kB free on ")
    assert line.endswith(f" kB needed); free space and {RERUN}")
    assert (folder / ".grasps.h5.chunks" / "00000.h5").exists()  # the replayed grasps stay
    assert not outputs[0].exists() and not (folder / "manifest.json").exists()
    monkeypatch.undo()
    assert main(argv) == 0
    assert "replay: resuming at 1/1 grasps" in capsys.readouterr().out
    assert _hashes(*outputs) == replayed[1]
    assert not (folder / ".grasps.h5.chunks").exists()


@pytest.mark.slow
def test_export_into_a_full_disk_leaves_no_dataset_and_a_rerun_writes_the_same_one(tmp_path,
                                                                                   replayed):
    run_dir, dataset = _copy(replayed[0], tmp_path), tmp_path / "dataset"
    argv = ["export", *REPLAY, "--valid-fraction", "0", "--run-dir", str(run_dir),
            "--dataset-dir", str(dataset)]
    assert main(argv) == 0
    expected = _hashes(dataset, skip=())
    size = (dataset / "grasps_robomimic.hdf5").stat().st_size
    shutil.rmtree(dataset)
    shutil.rmtree(run_dir / "export")
    line = _limited(size // 2, *argv)  # the robomimic file is written first, by HDF5
    assert ".dataset.partial-" in line and "/grasps_robomimic.hdf5 (" in line
    assert not dataset.exists() and not (run_dir / "export" / "manifest.json").exists()
    assert not list(tmp_path.glob(".dataset.partial-*"))
    assert main(argv) == 0
    assert _hashes(dataset, skip=()) == expected


@pytest.mark.slow
def test_lerobot_writes_nothing_after_a_full_disk_failed_its_dataset(tmp_path, replayed,
                                                                     monkeypatch, capsys):
    """LeRobot's ``__del__`` flushed the episode metadata a full disk had refused, into the
    staging folder export had removed by then (creating it again)."""
    import gc

    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    run_dir, dataset = _copy(replayed[0], tmp_path), tmp_path / "dataset"
    flush = LeRobotDatasetMetadata._flush_metadata_buffer

    def full(self):
        if self.metadata_buffer:  # refused while the disk is full, as pyarrow refuses it
            raise OSError(errno.ENOSPC, "Error writing bytes to file")
        flush(self)

    monkeypatch.setattr(LeRobotDatasetMetadata, "_flush_metadata_buffer", full)
    argv = ["export", *REPLAY, "--valid-fraction", "0", "--run-dir", str(run_dir),
            "--dataset-dir", str(dataset)]
    capsys.readouterr()
    assert main(argv) == 2
    monkeypatch.undo()  # the disk has room again when the dataset object is collected
    line = _error(capsys)
    assert line.startswith(f"error: no space left on device writing {tmp_path}/.dataset.partial-")
    assert "/lerobot (" in line
    gc.collect()
    assert not list(tmp_path.glob(".dataset.partial-*")) and not dataset.exists()


def _skip_unless_read_only_is_enforced(tmp_path: Path) -> None:
    """Root (with its CAP_DAC_OVERRIDE) writes into a folder chmod made read-only."""
    probe = tmp_path / "probe"
    probe.mkdir(mode=0o555)
    try:
        (probe / "file").touch()
    except PermissionError:
        return
    finally:
        probe.chmod(0o755)
        shutil.rmtree(probe)
    pytest.skip(f"euid {os.geteuid()} writes into read-only folders (root ignores chmod)")


@pytest.mark.slow
def test_a_read_only_stage_folder_is_named_and_a_rerun_resumes(tmp_path, searched, capsys):
    _skip_unless_read_only_is_enforced(tmp_path)
    run_dir = _copy(searched, tmp_path, "ingest")
    argv = ["difficulty", "--robot", "kuka_wsg50", "--object", "power_drill", "--n-ed", "4",
            "--executor", "serial", "--run-dir", str(run_dir)]
    assert main(argv) == 0
    folder = run_dir / "difficulty"
    expected = _hashes(folder / "difficulty.json")
    shutil.rmtree(folder)
    folder.mkdir(mode=0o555)
    capsys.readouterr()
    try:
        assert main(argv) == 2
        assert _error(capsys) == (f"error: permission denied: {folder}/difficulty.partial.json;"
                                  f" fix the permissions of {folder} or choose another folder, "
                                  f"and {RERUN}")
    finally:
        folder.chmod(0o755)
    assert main(argv) == 0
    assert _hashes(folder / "difficulty.json") == expected


def test_an_hdf5_file_on_a_full_disk_raises_one_line_and_the_process_lives_on(tmp_path):
    script = ("import resource, signal, sys, numpy as np\n"
              "from pipeline.util.atomic import atomic_path\n"
              "from pipeline.util.disk import DiskError\n"
              "from pipeline.util.h5writer import H5Writer\n"
              "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
              "resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))\n"
              "path = sys.argv[1]\n"
              "try:\n"
              "    with atomic_path(path) as tmp, H5Writer(tmp, shown=path) as writer:\n"
              "        for i in range(20):\n"
              "            writer.file.create_dataset(f'd{i}', data=np.random.rand(2000, 7),\n"
              "                                       compression='gzip')\n"
              "except DiskError as exc:\n"
              "    print(exc)\n")
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path / "demo.h5")],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]  # was 139, a segfault, with plain h5py
    assert out.stderr == ""
    assert out.stdout.startswith(f"file too large writing {tmp_path / 'demo.h5'} (")
    assert list(tmp_path.iterdir()) == []  # the temporary file is gone


def test_ctrl_c_while_hdf5_writes_is_an_interrupt_in_our_code_not_a_crash(tmp_path):
    # Its handler runs at the next Python instruction: in the sink's write, inside HDF5.
    # Python's own Ctrl-C handler even where the test runner started with SIGINT ignored (a
    # background job of a non-interactive shell inherits it so, and no KeyboardInterrupt comes).
    script = ("import os, signal, sys, numpy as np\n"
              "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
              "from pipeline.util import h5writer\n"
              "from pipeline.util.atomic import atomic_path\n"
              "write, calls = h5writer._Sink.write, [0]\n"
              "def interrupted(self, data):\n"
              "    calls[0] += 1\n"
              "    if calls[0] == 5:\n"
              "        os.kill(os.getpid(), signal.SIGINT)\n"
              "    return write(self, data)\n"
              "h5writer._Sink.write = interrupted\n"
              "path = sys.argv[1]\n"
              "try:\n"
              "    with atomic_path(path) as tmp, h5writer.H5Writer(tmp) as writer:\n"
              "        for i in range(20):\n"
              "            writer.file.create_dataset(f'd{i}', data=np.random.rand(500, 7),\n"
              "                                       compression='gzip')\n"
              "            writer.check()\n"
              "except KeyboardInterrupt:\n"
              "    print('interrupted', calls[0] < 50)\n")
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path / "demo.h5")],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]  # was 139, a segfault
    assert out.stdout == "interrupted True\n" and out.stderr == ""  # at once, not at the end
    assert list(tmp_path.iterdir()) == []


def test_hdf5_goes_on_reading_what_it_wrote_after_the_disk_filled_up(tmp_path, monkeypatch):
    real, written = os.pwrite, [0]

    def filling(fd, data, offset):  # a disk with 5 kB free
        if written[0] + len(data) > 5000:
            raise OSError(errno.ENOSPC, "No space left on device")
        written[0] += len(data)
        return real(fd, data, offset)

    data = np.arange(20000, dtype=float).reshape(-1, 4)
    monkeypatch.setattr(os, "pwrite", filling)
    writer = H5Writer(tmp_path / "x.h5")
    writer.file.create_dataset("a", data=data, compression="gzip")
    writer.file.flush()  # the metadata HDF5 holds back is refused now
    assert writer.sink.error is not None
    assert np.array_equal(writer.file["a"][:], data)  # HDF5 reads what it kept in memory
    with pytest.raises(disk.DiskError, match=f"^no space left on device writing "
                                             f"{tmp_path / 'x.h5'} \\("):
        writer.close()
    monkeypatch.undo()
    with h5py.File(tmp_path / "y.h5", "w") as h5:  # HDF5 is none the worse
        h5["b"] = data
    assert np.array_equal(h5py.File(tmp_path / "y.h5")["b"][:], data)


def test_disk_errors_name_the_path_and_the_way_out_and_others_stay_bugs(tmp_path):
    path = tmp_path / "grasps.h5"

    def line(code: int, **options) -> str | None:
        error = disk_error(OSError(code, os.strerror(code)), path, **options)
        return None if error is None else str(error)

    assert line(errno.ENOSPC, needed=3_400_000).startswith(f"no space left on device writing "
                                                          f"{path} (")
    assert line(errno.ENOSPC, needed=3_400_000).endswith(
        f" free on {disk.mount_point(tmp_path)}, about 3.4 MB needed); free space and {RERUN}")
    assert line(errno.EDQUOT).startswith(f"disk quota exceeded writing {path} (")
    assert line(errno.EROFS) == (f"read-only file system: cannot write {path} "
                                 f"({disk.mount_point(tmp_path)} is mounted read-only); make "
                                 f"it writable or choose another folder, and {RERUN}")
    assert line(errno.ESTALE).startswith(f"stale file handle on {path} (a lost mount")
    assert line(errno.EIO).startswith(f"input/output error on {path} (a lost mount")
    assert line(errno.ENOENT, writing=True) is None  # the folder is there: a bug
    assert line(errno.EINVAL, writing=True) is None
    gone = tmp_path / "mount" / "grasps.h5"
    assert str(disk_error(OSError(errno.ENOENT, "gone"), gone, writing=True)).startswith(
        f"{gone.parent} disappeared writing {gone} (a lost mount or a failing disk?)")
    # A temporary file is named as the file it was to become.
    with pytest.raises(disk.DiskError, match=f"writing {path} "), writing(path):
        raise OSError(errno.ENOSPC, "No space left", str(tmp_path / ".grasps.h5.x1.tmp"))
    with pytest.raises(KeyError), writing(path):
        raise KeyError("not a disk's doing")


def test_main_prints_a_disk_error_no_writer_caught_and_keeps_the_traceback_of_others(
        monkeypatch, capsys):
    import pipeline.cli as cli

    def full(_args):
        raise OSError(errno.ENOSPC, "No space left on device", "/data/runs/x/summary.json")

    monkeypatch.setattr(cli, "cmd_objects", full)
    assert main(["objects"]) == 2
    assert _error(capsys).startswith("error: no space left on device writing "
                                     "/data/runs/x/summary.json (")

    def bug(_args):
        raise OSError(errno.EINVAL, "Invalid argument")

    monkeypatch.setattr(cli, "cmd_objects", bug)
    with pytest.raises(OSError, match="Invalid argument"):
        main(["objects"])
