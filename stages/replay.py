"""Stage 4, replay: re-simulate every success-archive elite, keep those that reproduce, record
their trajectories and score their robustness under perturbations."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
from tqdm import tqdm

from pipeline.atomic import write_json
from pipeline.catalogue import file_sha256
from pipeline.errors import UserError
from pipeline.executors import make_executor
from pipeline.replay import ReplayTask, RobustnessOptions
from pipeline.sim.cameras import check_cameras
from stages.common import add_executor_arguments, ingested_object

NAME = "replay"
HELP = "re-simulate the success archive, keep grasps that reproduce, score their robustness"
REQUIRES = ("ingest", "generate")
OUTPUT = "grasps.h5"
CHUNK = 20


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("replay")
    group.add_argument("--robustness-trials", type=int, default=RobustnessOptions.trials,
                       help="perturbed re-runs per grasp (default %(default)s; 0 disables)")
    group.add_argument("--cameras", default="",
                       help="record RGB images from these cameras, e.g. front,wrist "
                            "(TinyRenderer; default none)")
    group.add_argument("--image-size", type=int, default=128,
                       help="image width and height in pixels (default %(default)s)")
    add_executor_arguments(parser)


def config(args: argparse.Namespace) -> dict:
    """The stage's settings; raises UserError for bad ones (checked before any stage runs)."""
    archive = Path(args.run_dir) / "generate" / "success_archive.csv"
    return {"robot": args.robot, "object": args.object, "robustness": vars(_options(args)),
            "success_archive_sha256": file_sha256(archive) if archive.exists() else None}


def _options(args: argparse.Namespace) -> RobustnessOptions:
    if args.robustness_trials < 0:
        raise UserError(f"--robustness-trials must be ≥ 0, got {args.robustness_trials}")
    names = tuple(n for n in getattr(args, "cameras", "").split(",") if n)
    try:
        cameras = check_cameras(names)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    size = getattr(args, "image_size", 128)
    if not 16 <= size <= 1024:
        raise UserError(f"--image-size must be between 16 and 1024, got {size}")
    return RobustnessOptions(trials=args.robustness_trials, cameras=cameras, image_size=size)


def _elites(folder: Path) -> pd.DataFrame:
    path = folder.parent / "generate" / "success_archive.csv"
    if not path.exists():
        raise UserError(f"no success archive at {path}; run the generate stage first")
    return pd.read_csv(path)


def outputs(args: argparse.Namespace, folder: Path) -> list[Path]:
    return [folder / OUTPUT, folder / "summary.json"]


def run(args: argparse.Namespace, folder: Path, log) -> dict:
    options = _options(args)
    manifest = ingested_object(folder)
    elites = _elites(folder)
    genes = elites[[c for c in elites.columns if c.startswith("gene_")]].to_numpy()
    items = list(zip(elites["cell"].astype(int).tolist(), genes, strict=True))
    executor = make_executor(args.executor, ReplayTask(args.robot, manifest, options),
                             args.workers, args.scheduler)
    records = []
    try:
        with tqdm(total=len(items), unit="grasp", desc="replay", dynamic_ncols=True) as bar:
            for start in range(0, len(items), CHUNK):
                records += executor.map(items[start:start + CHUNK])
                bar.update(min(CHUNK, len(items) - start))
    finally:
        executor.close()
    kept = [r for r in records if r.reproduced]
    tmp = folder / f".{OUTPUT}.{os.getpid()}.tmp"
    with h5py.File(tmp, "w") as h5:
        h5.attrs["robot"], h5.attrs["object"] = args.robot, manifest["name"]
        for i, record in enumerate(kept):
            group = h5.create_group(f"grasp_{i:05d}")
            group.attrs["cell"] = record.cell
            group.attrs["genome"] = record.genome
            group.attrs["fitness"] = record.result["fitness"]
            group.attrs["descriptor"] = np.asarray(record.result["descriptor"], float)
            group.attrs["robustness"] = np.nan if record.robustness is None else record.robustness
            group.attrs["clean"] = record.clean
            group.attrs["result"] = json.dumps(record.result)
            for key, values in record.trajectory.items():
                group.create_dataset(key, data=values, compression="gzip")
        h5.attrs["cameras"] = ",".join(options.cameras)
    os.replace(tmp, folder / OUTPUT)
    robust = [r.robustness for r in kept if r.robustness is not None]
    summary = {"elites": len(records), "reproduced": len(kept),
               "reproduction_rate": len(kept) / len(records) if records else None,
               "dropped_cells": [r.cell for r in records if not r.reproduced],
               "mean_robustness": float(np.mean(robust)) if robust else None,
               "clean": sum(r.clean for r in kept), "robustness": vars(options)}
    write_json(folder / "summary.json", summary)
    rate = summary["reproduction_rate"]
    log(f"replay: {len(kept)}/{len(records)} grasps reproduced"
        + (f" ({rate:.1%})" if rate is not None else "")
        + (f", mean robustness {summary['mean_robustness']:.2f}" if robust else ""))
    if rate is not None and rate < 0.99:
        log("replay: WARNING reproduction below 99 % — evaluation is meant to be deterministic")
    return {"grasps": str(folder / OUTPUT), **summary}
