"""Export stage: which existing dataset folder it may replace without --force."""

from __future__ import annotations

import json

from stages.export import exported_from


def _generate_manifest(run_dir, **config):
    (run_dir / "generate").mkdir(parents=True, exist_ok=True)
    (run_dir / "generate" / "manifest.json").write_text(json.dumps({"config": config}))


def _dataset(destination, run_dir, **config):
    destination.mkdir(parents=True, exist_ok=True)
    (destination / "dataset_info.json").write_text(json.dumps(
        {"run_dir": str(run_dir.resolve()), "stages": {"generate": {"config": config}}}))


def test_only_an_earlier_export_of_the_same_growing_run_is_replaced(tmp_path):
    run_dir, destination = tmp_path / "run", tmp_path / "datasets" / "mug"
    _generate_manifest(run_dir, seed=0, budget=10000)
    destination.mkdir(parents=True)
    assert not exported_from(destination, run_dir)  # someone else's folder
    _dataset(destination, tmp_path / "elsewhere", seed=0, budget=5000)
    assert not exported_from(destination, run_dir)
    _dataset(destination, run_dir, seed=0, budget=5000)
    assert exported_from(destination, run_dir)  # the run grew (generate --extend)
    (tmp_path / "x").mkdir()
    assert exported_from(destination, tmp_path / "x" / ".." / "run")
    _dataset(destination, run_dir, seed=1, budget=5000)
    assert not exported_from(destination, run_dir)  # the run directory was reused for another
    _dataset(destination, run_dir, seed=0, budget=20000)
    assert not exported_from(destination, run_dir)  # a bigger dataset is never replaced quietly
    legacy = {"stages": {"generate": {"config": {"seed": 0, "budget": 5000}, "outputs": {
        "success_archive": str(run_dir / "generate" / "success_archive.csv")}}}}
    (destination / "dataset_info.json").write_text(json.dumps(legacy))
    assert exported_from(destination, run_dir)  # exported before run_dir was recorded
    (destination / "dataset_info.json").write_text("{ not json")
    assert not exported_from(destination, run_dir)


def test_make_dataset_with_extend_grows_the_dataset_in_place(tmp_path, capsys):
    from pipeline.cli import main

    def dataset(budget: int, *extra: str) -> int:
        return main(["dataset", "--robot", "kuka_wsg50", "--object", "power_drill",
                     "--budget", str(budget), "--batch-size", "10", "--initial-population", "10",
                     "--n-ed", "4", "--robustness-trials", "0", "--executor", "serial",
                     "--run-dir", str(tmp_path / "run"), "--dataset-dir",
                     str(tmp_path / "dataset"), *extra])

    assert dataset(10) == 0
    capsys.readouterr()
    assert dataset(20, "--extend") == 0
    out = capsys.readouterr().out
    assert "difficulty: up to date" in out  # nothing upstream of generate reruns
    # replay reruns only if the success archive changed; the card describes generate, so export
    # always does
    assert "export: its inputs changed" in out
    info = json.loads((tmp_path / "dataset" / "dataset_info.json").read_text())
    assert info["stages"]["generate"]["config"]["budget"] == 20
    assert info["stages"]["generate"]["outputs"]["summary"]["extended_from"] == [10]
