"""Stage 1, ingest: object → cached simulation-ready asset, resting pose, manifest."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from pipeline.core.rundir import RunDir
from pipeline.core.stage import Stage, StageContext
from pipeline.objects.assets import FORMAT
from pipeline.objects.catalogue import file_sha256
from pipeline.objects.ingestion import IngestConfig, asset_identity, ingest
from pipeline.seeding.graspability import assess
from pipeline.sim.robot_check import robot_identity
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.atomic import write_json
from pipeline.util.errors import NOTHING_SEARCHED, UserError

VHACD_RESOLUTION = (10_000, 64_000_000)  #: V-HACD's voxel resolution range


class Ingest(Stage):
    name = "ingest"
    help = "turn a catalogue object or a mesh file into a simulation-ready asset"

    def add_arguments(self, parser: argparse.ArgumentParser, search: bool = True) -> None:
        """The object's flags; ``search``: also --force-search (not for ``evaluate``)."""
        group = parser.add_argument_group("ingest")
        group.add_argument("--scale", type=float, default=IngestConfig.scale,
                           help="multiply mesh coordinates by this (e.g. 0.001 for a mesh in mm)")
        group.add_argument("--mass", type=float, default=None,
                           help="object mass in kg (default: catalogue mass, else from "
                                "--density)")
        group.add_argument("--density", type=float, default=None,
                           help="density in kg/m^3 when the mass is unknown (default 600)")
        group.add_argument("--vhacd-resolution", type=int,
                           default=IngestConfig.vhacd_resolution,
                           help="V-HACD voxel resolution (default %(default)s; 1000000 "
                                "reproduces the paper's decompositions, slower to ingest and "
                                "to simulate)")
        if not search:
            return
        group.add_argument("--force-search", action="store_true",
                           help="go on to search even when the object is too heavy, too wide "
                                "or out of reach for the robot's hand (ingest refuses it "
                                "otherwise, before any search, with the measured numbers)")

    def configure(self, args: argparse.Namespace) -> IngestConfig:
        for flag, value in (("--scale", args.scale), ("--mass", args.mass),
                            ("--density", args.density)):
            if value is not None and not (math.isfinite(value) and value > 0):
                unit = {"--mass": " of kg", "--density": " of kg/m^3"}.get(flag, "")
                raise UserError(f"{flag} must be a positive number{unit}, got {value}")
        low, high = VHACD_RESOLUTION
        if not low <= args.vhacd_resolution <= high:
            raise UserError(f"--vhacd-resolution must be between {low:,} and {high:,} (V-HACD's "
                            f"range), got {args.vhacd_resolution:,}")
        return IngestConfig(args.robot, args.object, args.scale, args.mass, args.density,
                            args.vhacd_resolution, getattr(args, "force_search", False))

    def settings(self, config: IngestConfig, run: RunDir) -> dict:
        source = Path(config.object)
        spec = str(source.resolve()) if source.exists() else config.object
        ours = {"object": spec, "robot": config.robot, "scale": config.scale,
                "mass": config.mass, "density": config.density,
                "vhacd_resolution": config.vhacd_resolution, "format": FORMAT,
                **robot_identity(config.robot)}
        if source.is_file():  # a user's mesh: edited in place, it is another object
            ours["mesh_sha256"] = file_sha256(source)
        return ours

    def outputs(self, config: IngestConfig, run: RunDir) -> list[Path]:
        """What a finished ingest left: its object.json and the cached URDF that names."""
        path = run.ingest.object
        try:
            return [path, Path(json.loads(path.read_text())["urdf"])]
        except FileNotFoundError:
            return [path]
        except (ValueError, KeyError, TypeError):  # damaged: ingest again
            return [path, Path(f"{path} (damaged)")]

    def identity(self, run: RunDir) -> str | None:
        """Hash of the ingested object's contents (what downstream stages were made from)."""
        try:
            return asset_identity(json.loads(run.ingest.object.read_text()))
        except (OSError, ValueError, AttributeError):
            return None

    def run(self, config: IngestConfig, context: StageContext) -> dict:
        manifest = ingest(config, force=context.forced(self.name), log=context.log)
        reason, caveat = assess(manifest, load_robot_config(config.robot))
        if caveat is not None:
            context.log(f"ingest: WARNING {caveat}")
        if reason is not None and not config.force_search:
            raise UserError(f"{reason}; {NOTHING_SEARCHED} (--force-search searches anyway)")
        if reason is not None:
            context.log(f"ingest: {reason}; searching anyway (--force-search)")
        path = context.run.ingest.object
        write_json(path, manifest)
        return {"object": str(path), "name": manifest["name"],
                "hulls": manifest["decomposition"]["hulls"], "mass": manifest["mass"],
                "few_pinches": caveat}  # a sweep's row repeats it for an object of few grasps
