"""Ingestion as a run asks for it: the object and its options (``IngestConfig``) → the cached,
simulation-ready asset (``pipeline.objects.assets``), with nothing left behind by a build that
failed; the manifest it wrote read back, checked; and the identity of the asset's contents,
what every downstream stage was made from."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from pipeline.objects.assets import ingest_object
from pipeline.objects.mesh import DecompositionParams
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.disk import writing
from pipeline.util.errors import UserError
from pipeline.util.paths import cache_dir

# What the asset is made of (the cache key's fields) and where it came to rest: not timings or
# paths, which change when a deleted cache is rebuilt.
IDENTITY_FIELDS = ("format", "source", "scale", "mass", "density", "decomposition",
                   "resting_pose")


@dataclass(frozen=True)
class IngestConfig:
    robot: str
    object: str  #: catalogue name or mesh file
    scale: float = 1.0
    mass: float | None = None
    density: float | None = None
    vhacd_resolution: int = DecompositionParams.resolution
    #: search even when the robot's hand cannot hold the object (not a setting: it changes
    #: nothing ingest writes)
    force_search: bool = False


def ingest(config: IngestConfig, *, force: bool = False, log=print) -> dict:
    """The object as ``config`` describes it (cached; ``force`` rebuilds it); its manifest.

    Raises:
        DiskError: the asset cache's disk refused a write (names the file, else the cache).
    """
    objects = cache_dir() / "objects"
    try:
        # The mesh writers (trimesh, V-HACD) name no file when a write fails: name the cache.
        with writing(objects):
            return ingest_object(config.object, scale=config.scale, mass=config.mass,
                                 density=config.density,
                                 decomposition=DecompositionParams(
                                     resolution=config.vhacd_resolution),
                                 robot=load_robot_config(config.robot), force=force, log=log)
    except BaseException:
        # A build happens in <asset>.partial-<our pid>: a failed one (a full disk) must not
        # stay behind, taking the space a rerun needs.
        for staging in objects.glob(f"*.partial-{os.getpid()}"):
            shutil.rmtree(staging, ignore_errors=True)
        raise


def ingested_object(path: Path) -> dict:
    """The manifest ingest wrote at ``path`` (a run's ``run.ingest.object``).

    Raises:
        UserError: ingest has not run there, or the file is damaged.
    """
    if not path.exists():
        raise UserError(f"no ingested object in {path.parent}; run the ingest stage first")
    try:
        manifest = json.loads(path.read_text())
        manifest["urdf"]  # noqa: B018 - what every reader needs
    except (ValueError, KeyError, TypeError):
        raise UserError(f"{path} is damaged; pass --force ingest to ingest the object "
                        f"again") from None
    return manifest


def asset_identity(manifest: dict) -> str:
    """Hash of an ingested object's contents (``IDENTITY_FIELDS``; of its source, only the
    mesh's hash and YCB id).

    Raises:
        AttributeError: ``manifest`` or its source is no mapping.
    """
    fields = {k: manifest.get(k) for k in IDENTITY_FIELDS}
    fields["source"] = {k: (fields["source"] or {}).get(k) for k in ("sha256", "ycb_id")}
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()
