"""generate's options beyond the paper: --prior, --init-from, --success-sigma, --fill. Recorded
in the manifest, resumed exactly, read back from older run folders as the defaults."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.core.runner import config_hash, stage_config
from pipeline.qd.generation import CHECKPOINT
from pipeline.qd.state import unpack
from tests.sim.grasps import GRASPS

pytestmark = pytest.mark.slow  # real (tiny) searches
BASE = ["generate", "--robot", "kuka_wsg50", "--object", "power_drill", "--batch-size", "5",
        "--initial-population", "5", "--executor", "serial"]


def _args(run_dir, budget, *extra) -> list[str]:
    return [*BASE, "--budget", str(budget), "--run-dir", str(run_dir), *extra]


def _outputs(run_dir) -> dict:
    folder = run_dir / "generate"
    return {name: (folder / name).read_text()
            for name in ("outcome_archive.csv", "success_archive.csv", "successes.csv",
                         "metrics.csv")}


def _grasp_table(path) -> str:
    frame = pd.DataFrame({"cell": [0], "success": [True]})
    for k, gene in enumerate(GRASPS[("kuka_wsg50", "power_drill")]):
        frame[f"gene_{k}"] = [gene]
    frame.to_csv(path, index=False)
    return str(path)


def test_a_seeded_search_resumes_bit_for_bit_and_its_seed_grasp_comes_first(
        tmp_path, capsys, monkeypatch):
    import pipeline.stages.generate as generate_stage

    seeds = _grasp_table(tmp_path / "seeds.csv")
    options = ("--prior", "object", "--init-from", seeds, "--success-sigma", "0.1",
               "--fill", "fresh")
    assert main(_args(tmp_path / "fresh", 10, *options)) == 0
    real = generate_stage.run_generation

    def killed(state, executor, budget, folder, **kw):
        real(state, executor, 5, folder, **{**kw, "checkpoint_every": 5})
        raise KeyboardInterrupt

    monkeypatch.setattr(generate_stage, "run_generation", killed)
    assert main(_args(tmp_path / "r", 10, *options)) == 130
    monkeypatch.setattr(generate_stage, "run_generation", real)
    capsys.readouterr()
    assert main(_args(tmp_path / "r", 10, *options)) == 0
    assert "resuming at 5/10 evaluations" in capsys.readouterr().out
    assert _outputs(tmp_path / "r") == _outputs(tmp_path / "fresh")
    manifest = json.loads((tmp_path / "r" / "generate" / "manifest.json").read_text())
    config = manifest["config"]
    assert config["prior"]["kind"] == "object" and config["init_from"]["genomes"] == 1
    assert config["params"]["success_sigma"] == 0.1 and config["params"]["fill"] == "fresh"
    assert manifest["outputs"]["summary"]["first_success_at"] == 1  # the seed grasp
    capsys.readouterr()
    assert main(_args(tmp_path / "r", 10, *options)) == 0
    assert "up to date" in capsys.readouterr().out
    with open(seeds, "a") as f:  # other seeds: another search, refused, not mixed
        f.write("1," + ",".join(["True"] + ["0.5"] * 18) + "\n")
    assert main(_args(tmp_path / "r", 10, *options)) == 2
    assert "init_from.sha256" in capsys.readouterr().err


def test_a_run_folder_from_before_the_options_reads_as_the_paper_defaults(tmp_path, capsys):
    run_dir = tmp_path / "r"
    paper = ("--protocol", "paper")  # older code only knew the paper's settings
    assert main(_args(run_dir, 5, *paper)) == 0
    path = run_dir / "generate" / "manifest.json"
    manifest = json.loads(path.read_text())
    for key in ("prior", "init_from"):
        manifest["config"].pop(key)
    for key in ("success_sigma", "fill", "approach_shares"):
        manifest["config"]["params"].pop(key)
    path.write_text(json.dumps(manifest))  # as older code wrote it
    capsys.readouterr()
    assert main(_args(run_dir, 5, *paper)) == 0
    assert "up to date" in capsys.readouterr().out
    # its checkpoint is keyed as older code keyed it, so it can still be extended
    tree = unpack((run_dir / "generate" / CHECKPOINT).read_bytes())
    search = {k: v for k, v in stage_config(manifest["config"]).items() if k != "robot_sha256"}
    assert tree["config_hash"] == config_hash(search)  # the robot's hash is in its upstream
    assert main(_args(run_dir, 10, "--extend", *paper)) == 0
    assert "extending the finished 5-evaluation run to 10" in capsys.readouterr().out
    assert main(_args(run_dir, 10, "--extend", *paper, "--prior", "object")) == 2
    assert "prior: \"uniform\" → " in capsys.readouterr().err


@pytest.mark.parametrize("flags, message", [
    (["--init-from", "/nowhere/run"], "--init-from /nowhere/run does not exist"),
    (["--method", "cma_es", "--prior", "object"], "--prior, --init-from and --success-sigma"),
    (["--success-sigma", "-1"], "--success-sigma must be a positive number"),
    (["--method", "me_rand", "--fill", "fresh"], "--fill fresh applies to"),
])
def test_bad_search_options_are_one_line_before_anything_runs(tmp_path, capsys, flags,
                                                              message):
    assert main(_args(tmp_path / "r", 10, *flags)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and message in err[0]
    assert not (tmp_path / "r" / "generate").exists()
