"""Replay takes a success's validation from the search's own rollout at the paper's physics
(``pipeline.core.search_records``) instead of simulating it again: the grasps file is the one a
second simulation writes, byte for byte, and a record that is not generate's is refused."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest

from pipeline.cli import main
from pipeline.core.rundir import RunDir
from pipeline.core.search_records import SearchRecords, prune, write_generation
from pipeline.objects.catalogue import file_sha256
from pipeline.util.errors import UserError
from tests.cli.test_kill_every_stage import _seed_table

pytestmark = pytest.mark.slow  # real physics: a search and two replays


def _flags(tmp_path_factory) -> list[str]:
    seeds = _seed_table(tmp_path_factory.mktemp("seeds") / "seed.csv")
    return ["--object", "power_drill", "--budget", "12", "--batch-size", "4",
            "--initial-population", "4", "--executor", "serial", "--init-from", str(seeds)]


@pytest.fixture(scope="module")
def searched(tmp_path_factory) -> tuple:
    """A fast-protocol search seeded with the committed drill grasp, so it has successes;
    (its run folder, the flags it ran with)."""
    flags = _flags(tmp_path_factory)
    run_dir = tmp_path_factory.mktemp("searched") / "run"
    assert main(["generate", *flags, "--run-dir", str(run_dir)]) == 0
    return run_dir, flags


def _replay(run_dir, flags) -> int:
    return main(["replay", *flags, "--robustness-trials", "1", "--run-dir", str(run_dir)])


def test_a_reused_rollout_writes_the_grasps_file_a_second_simulation_writes(searched, tmp_path):
    searched, flags = searched
    listed = json.loads(RunDir(searched).generate.manifest.read_text())["outputs"]["recorded"]
    assert listed  # the search kept its successes' rollouts
    simulated = tmp_path / "simulated"
    shutil.copytree(searched, simulated)
    manifest = RunDir(simulated).generate.manifest
    edited = json.loads(manifest.read_text())
    del edited["outputs"]["recorded"]  # as a run of older code: nothing kept
    manifest.write_text(json.dumps(edited))

    assert _replay(searched, flags) == 0 and _replay(simulated, flags) == 0
    reused, again = (json.loads(RunDir(r).replay.summary.read_text())
                     for r in (searched, simulated))
    assert reused["reproduced"] >= 1 and reused["reused"] == reused["reproduced"]
    assert again["reused"] == 0 and again["reproduced"] == reused["reproduced"]
    assert (file_sha256(RunDir(searched).replay.grasps)
            == file_sha256(RunDir(simulated).replay.grasps))
    with h5py.File(RunDir(searched).replay.grasps) as h5:
        assert all(len(h5[g]["joint_positions"]) > 100 for g in h5)  # whole rollouts


def test_an_edited_record_is_refused_in_one_line(searched, tmp_path, capsys):
    searched, flags = searched
    run_dir = tmp_path / "run"
    shutil.copytree(searched, run_dir)
    shutil.rmtree(RunDir(run_dir).replay.path, ignore_errors=True)
    record = sorted(RunDir(run_dir).generate.recorded.glob("*.npz"))[0]
    record.write_bytes(record.read_bytes()[:-10])
    capsys.readouterr()
    assert _replay(run_dir, flags) == 2
    assert "is not the file generate wrote" in capsys.readouterr().err


class _Result:
    def __init__(self, success: bool, value: float) -> None:
        self.success, self.value = success, value
        self.trajectory = {"x": np.full((3, 2), value)}

    def to_dict(self) -> dict:
        return {"success": self.success, "fitness": self.value, "descriptor": [self.value] * 3}


def test_records_keep_successes_only_and_a_resume_drops_what_its_checkpoint_has_not(tmp_path):
    folder = tmp_path / "recorded"
    write_generation(folder, 1, [_Result(False, 0.1), _Result(True, 0.2)])
    write_generation(folder, 3, [_Result(False, 0.3), _Result(False, 0.4)])  # no success
    write_generation(folder, 5, [_Result(True, 0.5), _Result(True, 0.6)])
    (folder / ".000000005.npz.abc.tmp").write_bytes(b"half")
    assert sorted(p.name for p in folder.iterdir()) == [
        ".000000005.npz.abc.tmp", "000000001.npz", "000000005.npz"]
    listed = {p.name: file_sha256(p) for p in folder.glob("*.npz")}
    records = SearchRecords(folder, listed)
    assert records.get(1) is None and records.get(4) is None
    result, trajectory = records.get(6)
    assert result["fitness"] == 0.6 and np.array_equal(trajectory["x"], np.full((3, 2), 0.6))
    assert records.get(2)[0]["descriptor"] == [0.2] * 3

    prune(folder, 4)  # the checkpoint holds evaluations 1-4: generation 5 is done again
    assert sorted(p.name for p in folder.iterdir()) == ["000000001.npz"]
    write_generation(folder, 5, [_Result(True, 0.5), _Result(True, 0.6)])
    assert file_sha256(folder / "000000005.npz") == listed["000000005.npz"]  # same bytes

    (folder / "000000005.npz").write_bytes(b"not ours")
    with pytest.raises(UserError, match="not the file generate wrote"):
        SearchRecords(folder, listed).get(5)
