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
    from pipeline.objects import asset_from_manifest, ingest_object
    from pipeline.sim.robot_config import load_robot_config

    assets = {}

    def get(spec: str, robot: str = "kuka_wsg50"):
        if spec not in assets:
            manifest = ingest_object(spec, robot=load_robot_config(robot), log=lambda *a: None)
            assets[spec] = asset_from_manifest(manifest)
        return assets[spec]

    return get
