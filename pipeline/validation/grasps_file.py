"""The replay stage's grasps file (``replay/grasps.h5``) while it is made: chunk files committed
one by one with their progress, resumed after a crash or a full disk, merged at the end.

Each chunk of replayed grasps is a small HDF5 file of its own in ``.grasps.h5.chunks/``,
written under a temporary name and renamed when complete (``pipeline.util.h5writer``: a refused
write is an error, never a crash); the progress file (``pipeline.core.resume``) then records it.
A kill or a full disk while a chunk is written leaves the committed chunks as they were, and a
rerun goes on after the last one. ``grasps.h5`` is made at the end by copying the chunks'
groups, in order, into one new file: its bytes depend on its contents only, not on how often
replay was stopped.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np

from pipeline.core.resume import Progress
from pipeline.util.atomic import atomic_path
from pipeline.util.disk import RERUN, DiskError, check_free_space
from pipeline.util.h5writer import H5Writer
from pipeline.validation.poses import sample_poses, transfer_table
from pipeline.validation.validate import ReplayRecord, write_grasp

#: grasps replayed, groups written, keys dropped, grasps reproduced, [key, successes per pose],
#: chunk files committed, grasps reproduced from the search's own rollout
FRESH = {"done": 0, "kept": 0, "dropped": [], "reproduced": 0, "transfer": [], "chunks": 0,
         "reused": 0}


def chunk_path(folder: Path, index: int) -> Path:
    """The ``index``-th chunk file of ``folder``."""
    return Path(folder) / f"{index:05d}.h5"


def open_partial(folder: Path, progress: Progress, fresh: bool, log,
                 legacy: Path | None = None) -> dict:
    """The progress to go on from, its chunk files in ``folder``; or a fresh start (``fresh``,
    no progress of this config, a chunk missing, or the one partial file of older versions,
    ``legacy``, which is deleted)."""
    state = None if fresh else progress.load(log)
    if state is not None and "chunks" not in state:
        log("replay: the partial file of an older version is not resumed; starting over")
        state = None
    if state is not None:
        missing = [path for path in (chunk_path(folder, i) for i in range(state["chunks"]))
                   if not path.is_file()]
        if missing:
            log(f"replay: {missing[0]} is missing; starting over")
            state = None
    if state is None:
        progress.clear()  # before the files it describes are deleted
        shutil.rmtree(folder, ignore_errors=True)
        if legacy is not None:
            legacy.unlink(missing_ok=True)
        state = json.loads(json.dumps(FRESH))
    folder.mkdir(parents=True, exist_ok=True)
    committed = {chunk_path(folder, i).name for i in range(state["chunks"])}
    for path in folder.iterdir():  # written after the last commit, or a temporary file
        if path.name not in committed:
            path.unlink()
    return state


def append_chunk(folder: Path, records: list[ReplayRecord], state: dict) -> dict:
    """Write the reproduced grasps of ``records`` as the next chunk file; returns the new
    progress (the caller saves it: a crash before that leaves a chunk a resume deletes).

    Raises:
        DiskError: the disk refused the chunk (nothing of it is left).
    """
    kept, dropped = state["kept"], list(state["dropped"])
    reproduced, reused = state["reproduced"], state.get("reused", 0)
    transfer = list(state["transfer"])
    path = chunk_path(folder, state["chunks"])
    with atomic_path(path) as tmp, H5Writer(tmp, shown=path) as writer:
        h5 = writer.file
        for record in records:
            if not record.reproduced:
                dropped.append(record.key)
                continue
            kept += len(write_grasp(h5, f"grasp_{reproduced:05d}", record))
            reproduced += 1
            reused += record.reused
            if record.variants:
                transfer.append([record.key, [v.result.success for v in record.variants]])
            writer.check()  # at the first refused write, not after the whole chunk
    return {"done": state["done"] + len(records), "kept": kept, "dropped": dropped,
            "reproduced": reproduced, "transfer": transfer, "chunks": state["chunks"] + 1,
            "reused": reused}


def merge_chunks(folder: Path, state: dict, destination: Path, attrs: dict, config) -> dict:
    """Copy the groups of every committed chunk, in order, into a new file at ``destination``
    (atomically) with the file attributes ``attrs``; returns the summary (:func:`grasps_summary`).

    Raises:
        DiskError: not enough space for the copy (checked first: its size is the chunks'), or
            the disk refused a write.
    """
    chunks = [chunk_path(folder, i) for i in range(state["chunks"])]
    missing = [path for path in chunks if not path.is_file()]
    if missing:  # the folder went away under us (a lost mount) and came back empty
        raise DiskError(f"{missing[0]}, a committed chunk of replayed grasps, is gone (a lost "
                        f"mount?); check {folder}, then {RERUN} (replay starts over)")
    needed = sum(path.stat().st_size for path in chunks)
    check_free_space(destination, needed)
    with atomic_path(destination, needed) as tmp, H5Writer(tmp, shown=destination) as writer:
        h5 = writer.file
        for path in chunks:
            with h5py.File(path, "r") as chunk:
                for name in chunk:
                    chunk.copy(chunk[name], h5, name)
            writer.check()
        for key, value in attrs.items():
            h5.attrs[key] = value
        summary = grasps_summary(h5, state, config)
    return summary


def grasps_summary(h5: h5py.File, progress: dict, config) -> dict:
    """What replay reports of the finished file: reproduction, cells, robustness, poses."""
    groups = [h5[name] for name in h5 if "retargeted_from" not in h5[name].attrs]
    robust = [float(g.attrs["robustness"]) for g in groups
              if not np.isnan(g.attrs["robustness"])]
    candidates = progress["done"]
    summary = {"grasp_set": config.grasps, "candidates": candidates, "reproduced": len(groups),
               "cells": len({int(g.attrs["cell"]) for g in groups}),
               "reproduction_rate": len(groups) / candidates if candidates else None,
               "dropped": progress["dropped"],
               # reproduced without a second simulation: the search's own full-physics rollout
               "reused": progress.get("reused", 0),
               "mean_robustness": float(np.mean(robust)) if robust else None,
               "clean": int(sum(bool(g.attrs["clean"]) for g in groups)),
               "robustness": vars(config.robustness)}
    poses = config.poses
    if poses.count:
        rows = progress.get("transfer", [])
        summary["posed_demos"] = len(h5) - len(groups)
        summary["pose_transfer"] = {
            "count": poses.count, "seed": poses.seed, "region": vars(poses.region),
            **transfer_table([key for key, _ in rows], [row for _, row in rows],
                             sample_poses(poses.region, poses.count, poses.seed))}
    return summary


def summary_line(summary: dict) -> str:
    """The line replay logs of its summary."""
    rate, robust, reused = (summary["reproduction_rate"], summary["mean_robustness"],
                            summary["reused"])
    return (f"replay: {summary['reproduced']}/{summary['candidates']} grasps reproduced"
            + (f" ({rate:.1%})" if rate is not None else "")
            + (f", mean robustness {robust:.2f}" if robust is not None else "")
            + (f"; {reused} of them by the search's own rollout, not simulated again"
               if reused else ""))
