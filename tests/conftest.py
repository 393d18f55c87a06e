"""Shared fixtures: offline asset mirror, a per-session asset cache, ingested objects."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

SHARED_ASSETS = Path(__file__).resolve().parents[2] / "shared" / "assets"


def pytest_configure(config):
    # Tests run offline against ../shared/assets unless the caller points elsewhere.
    if "QDGRASP_ASSETS" not in os.environ and SHARED_ASSETS.is_dir():
        os.environ["QDGRASP_ASSETS"] = str(SHARED_ASSETS)


@pytest.fixture(scope="session", autouse=True)
def _session_cache(tmp_path_factory):
    """A fresh asset cache for the whole session, so tests never depend on ~/.cache."""
    os.environ["QDGRASP_CACHE"] = str(tmp_path_factory.mktemp("qdgrasp-cache"))
    yield


@pytest.fixture(scope="session")
def ingested():
    """ingested(name, robot) → ObjectAsset, each object ingested once per session."""
    from pipeline.objects.assets import asset_from_manifest, ingest_object
    from pipeline.sim.robot_config import load_robot_config

    assets = {}

    def get(spec: str, robot: str = "kuka_wsg50"):
        if spec not in assets:
            manifest = ingest_object(spec, robot=load_robot_config(robot), log=lambda *a: None)
            assets[spec] = asset_from_manifest(manifest)
        return assets[spec]

    return get


@pytest.fixture(scope="session")
def make_run_dir():
    """make_run_dir(folder, genomes, robot="kuka_wsg50", obj="power_drill", closing=None) → a
    run directory whose ingest and generate stages are as if the search had found ``genomes``
    (one success-archive cell each, recorded in generate's manifest as the real stage would,
    with its closing rule when given)."""
    import json

    import pandas as pd

    from pipeline.core.rundir import RunDir
    from pipeline.objects.assets import ingest_object
    from pipeline.objects.catalogue import file_sha256
    from pipeline.sim.robot_config import load_robot_config

    def make(folder: Path, genomes, robot: str = "kuka_wsg50", obj: str = "power_drill",
             closing: str | None = None) -> Path:
        run = RunDir(Path(folder) / "run")
        run.ingest.path.mkdir(parents=True)
        run.generate.path.mkdir()
        manifest = ingest_object(obj, robot=load_robot_config(robot), log=lambda *a: None)
        run.ingest.object.write_text(json.dumps(manifest))
        frame = pd.DataFrame({"cell": list(range(len(genomes))), "success": True,
                              "fitness": 0.5})
        for k in range(len(genomes[0])):
            frame[f"gene_{k}"] = [g[k] for g in genomes]
        frame.to_csv(run.generate.success_archive, index=False)
        frame.insert(0, "evaluation", [10 * (k + 1) for k in range(len(genomes))])
        frame.to_csv(run.generate.successes, index=False)
        outputs = {"success_archive_sha256": file_sha256(run.generate.success_archive),
                   "success_cells": len(genomes),
                   "successes_sha256": file_sha256(run.generate.successes),
                   "successes": len(genomes)}
        config = {} if closing is None else {"closing": closing}
        run.generate.manifest.write_text(json.dumps({"config": config, "outputs": outputs}))
        return run.root

    return make


@pytest.fixture(scope="session")
def run_replay():
    """run_replay(run_dir, log=…, grasps="elites", poses=PoseOptions(…), robot="kuka_wsg50",
    obj="power_drill", **robustness options) → the replay stage's outputs, run in this process
    (serial executor)."""
    from pipeline.core.rundir import RunDir
    from pipeline.core.stage import Execution, StageContext
    from pipeline.stages.replay import Replay, ReplayConfig
    from pipeline.validation.validate import RobustnessOptions

    def run(run_dir: Path, log=lambda *a: None, grasps: str = "elites", poses=None,
            robot: str = "kuka_wsg50", obj: str = "power_drill", **options) -> dict:
        from pipeline.validation.poses import PoseOptions

        config = ReplayConfig(robot, obj, RobustnessOptions(**options),
                              grasps, Execution("serial"), poses or PoseOptions())
        RunDir(run_dir).replay.path.mkdir(exist_ok=True)
        return Replay().run(config, StageContext(RunDir(run_dir), log=log))

    return run


@pytest.fixture(scope="session")
def plant_archive():
    """plant_archive(run_dir, frame) → write ``frame`` as generate's success archive and as its
    list of successes (evaluations 1, 2, …), recorded in generate's manifest, as if the search
    had found those grasps (short test searches find none)."""
    import json

    from pipeline.core.rundir import RunDir
    from pipeline.objects.catalogue import file_sha256

    def plant(run_dir: Path, frame) -> None:
        files = RunDir(run_dir).generate
        frame.to_csv(files.success_archive, index=False)
        frame.insert(0, "evaluation", list(range(1, len(frame) + 1)))
        frame.to_csv(files.successes, index=False)
        manifest = json.loads(files.manifest.read_text())
        manifest["outputs"].update(success_archive_sha256=file_sha256(files.success_archive),
                                   success_cells=len(frame),
                                   successes_sha256=file_sha256(files.successes),
                                   successes=len(frame))
        files.manifest.write_text(json.dumps(manifest))

    return plant
