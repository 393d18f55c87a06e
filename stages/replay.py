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
from pipeline.replay import ReplayRecord, ReplayTask, RobustnessOptions
from pipeline.runner import config_hash, upstream_sha256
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


PARTIAL = f".{OUTPUT}.partial"  #: grasps so far; a rerun of the same config resumes from it


def _progress(h5: h5py.File) -> dict:
    """Elites replayed, grasps kept, cells dropped: one attribute, so it changes in one write."""
    return json.loads(h5.attrs["progress"])


def _open_partial(path: Path, digest: str, fresh: bool, log) -> h5py.File:
    """The partial file to go on with, or a new one (``fresh``, another config, or unreadable
    after a crash in mid-write)."""
    if path.exists() and not fresh:
        try:
            h5 = h5py.File(path, "a")
        except OSError as exc:
            if "lock" in str(exc).lower():
                raise UserError(f"another replay is writing {path}; wait for it or stop "
                                f"it") from None
            h5 = None
            log("replay: the partial file from an interrupted run is unreadable; starting over")
        if h5 is not None:
            if h5.attrs.get("config_hash") == digest and "progress" in h5.attrs:
                for name in list(h5)[_progress(h5)["kept"]:]:
                    del h5[name]  # written after the last committed chunk
                return h5
            h5.close()
            log("replay: the partial file is of another config or object; starting over")
    path.unlink(missing_ok=True)
    h5 = h5py.File(path, "w")
    h5.attrs["config_hash"] = digest
    h5.attrs["progress"] = json.dumps({"done": 0, "kept": 0, "dropped_cells": []})
    return h5


def _append(h5: h5py.File, records: list[ReplayRecord]) -> None:
    progress = _progress(h5)
    kept, dropped = progress["kept"], progress["dropped_cells"]
    for record in records:
        if not record.reproduced:
            dropped.append(record.cell)
            continue
        group = h5.create_group(f"grasp_{kept:05d}")
        kept += 1
        group.attrs["cell"] = record.cell
        group.attrs["genome"] = record.genome
        group.attrs["fitness"] = record.result["fitness"]
        group.attrs["descriptor"] = np.asarray(record.result["descriptor"], float)
        group.attrs["robustness"] = np.nan if record.robustness is None else record.robustness
        group.attrs["clean"] = record.clean
        group.attrs["result"] = json.dumps(record.result)
        for key, values in record.trajectory.items():
            group.create_dataset(key, data=values, compression="gzip")
    # The progress last, in one write: a crash before it leaves groups that a resume deletes.
    h5.attrs["progress"] = json.dumps({"done": progress["done"] + len(records), "kept": kept,
                                       "dropped_cells": dropped})
    h5.flush()


def _summary(h5: h5py.File, options: RobustnessOptions) -> dict:
    groups = [h5[name] for name in h5]
    robust = [float(g.attrs["robustness"]) for g in groups
              if not np.isnan(g.attrs["robustness"])]
    progress = _progress(h5)
    elites = progress["done"]
    return {"elites": elites, "reproduced": len(groups),
            "reproduction_rate": len(groups) / elites if elites else None,
            "dropped_cells": progress["dropped_cells"],
            "mean_robustness": float(np.mean(robust)) if robust else None,
            "clean": int(sum(bool(g.attrs["clean"]) for g in groups)),
            "robustness": vars(options)}


def run(args: argparse.Namespace, folder: Path, log) -> dict:
    options = _options(args)
    manifest = ingested_object(folder)
    elites = _elites(folder)
    genes = elites[[c for c in elites.columns if c.startswith("gene_")]].to_numpy()
    items = list(zip(elites["cell"].astype(int).tolist(), genes, strict=True))
    partial = folder / PARTIAL
    # The upstream stages too: a partial file made on another object must not be resumed.
    digest = config_hash({**config(args), "upstream": upstream_sha256(folder.parent, REQUIRES)})
    h5 = _open_partial(partial, digest, getattr(args, "force", False), log)
    try:
        done = _progress(h5)["done"]
        if done:
            log(f"replay: resuming at {done}/{len(items)} elites")
        executor = make_executor(args.executor, ReplayTask(args.robot, manifest, options),
                                 args.workers, args.scheduler)
        try:
            with tqdm(total=len(items), initial=done, unit="grasp", desc="replay",
                      dynamic_ncols=True) as bar:
                for start in range(done, len(items), CHUNK):
                    chunk = executor.map(items[start:start + CHUNK])
                    _append(h5, chunk)  # written, then forgotten: memory stays one chunk
                    bar.update(len(chunk))
        finally:
            executor.close()
        h5.attrs["robot"], h5.attrs["object"] = args.robot, manifest["name"]
        h5.attrs["cameras"] = ",".join(options.cameras)
        summary = _summary(h5, options)
    finally:
        h5.close()
    os.replace(partial, folder / OUTPUT)
    write_json(folder / "summary.json", summary)
    rate, robust = summary["reproduction_rate"], summary["mean_robustness"]
    log(f"replay: {summary['reproduced']}/{summary['elites']} grasps reproduced"
        + (f" ({rate:.1%})" if rate is not None else "")
        + (f", mean robustness {robust:.2f}" if robust is not None else ""))
    if rate is not None and rate < 0.99:
        log("replay: WARNING reproduction below 99 % — evaluation is meant to be deterministic")
    return {"grasps": str(folder / OUTPUT), **summary}
