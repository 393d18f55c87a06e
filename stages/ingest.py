"""Stage 1, ingest: object → cached simulation-ready asset, resting pose, manifest."""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from pipeline.atomic import write_json
from pipeline.catalogue import file_sha256
from pipeline.mesh import DecompositionParams
from pipeline.objects import FORMAT, ingest_object
from pipeline.sim.robot_config import load_robot_config

NAME = "ingest"
HELP = "turn a catalogue object or a mesh file into a simulation-ready asset"
OUTPUT = "object.json"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("ingest")
    group.add_argument("--scale", type=float, default=1.0,
                       help="multiply mesh coordinates by this (e.g. 0.001 for a mesh in mm)")
    group.add_argument("--mass", type=float, default=None,
                       help="object mass in kg (default: catalogue mass, else from --density)")
    group.add_argument("--density", type=float, default=None,
                       help="density in kg/m^3 when the mass is unknown (default 600)")
    group.add_argument("--vhacd-resolution", type=int, default=DecompositionParams.resolution,
                       help="V-HACD voxel resolution (default %(default)s; 1000000 reproduces "
                            "the paper's decompositions, slower to ingest and to simulate)")


def config(args: argparse.Namespace) -> dict:
    source = Path(args.object)
    spec = str(source.resolve()) if source.exists() else args.object
    ours = {"object": spec, "robot": args.robot, "scale": args.scale, "mass": args.mass,
            "density": args.density, "vhacd_resolution": args.vhacd_resolution,
            "format": FORMAT}
    if source.is_file():  # a user's mesh: edited in place, it is another object
        ours["mesh_sha256"] = file_sha256(source)
    return ours


def outputs(args: argparse.Namespace, folder: Path) -> list[Path]:
    """What a finished ingest left: its object.json and the cached URDF that names."""
    path = folder / OUTPUT
    if not path.exists():
        return [path]
    return [path, Path(json.loads(path.read_text())["urdf"])]


# What the asset is made of (the cache key's fields) and where it came to rest: not timings or
# paths, which change when a deleted cache is rebuilt.
IDENTITY_FIELDS = ("format", "source", "scale", "mass", "density", "decomposition",
                   "resting_pose")


def identity(run_dir: Path) -> str | None:
    """Hash of the ingested object's contents (what downstream stages were made from)."""
    path = Path(run_dir) / NAME / OUTPUT
    if not path.exists():
        return None
    manifest = json.loads(path.read_text())
    fields = {k: manifest.get(k) for k in IDENTITY_FIELDS}
    fields["source"] = {k: (fields["source"] or {}).get(k) for k in ("sha256", "ycb_id")}
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


def ingest(args: argparse.Namespace, log) -> dict:
    """The object as these flags describe it (cached); its manifest."""
    return ingest_object(args.object, scale=args.scale, mass=args.mass, density=args.density,
                         decomposition=DecompositionParams(resolution=args.vhacd_resolution),
                         robot=load_robot_config(args.robot),
                         force=getattr(args, "force", False), log=log)


def run(args: argparse.Namespace, folder: Path, log) -> dict:
    manifest = ingest(args, log)
    write_json(folder / OUTPUT, manifest)
    return {"object": str(folder / OUTPUT), "name": manifest["name"],
            "hulls": manifest["decomposition"]["hulls"], "mass": manifest["mass"]}
