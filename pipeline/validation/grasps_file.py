"""The replay stage's grasps file (``replay/grasps.h5``) while it is written: a partial file
committed chunk by chunk with its progress, resumed after a crash, and summarised at the end."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from pipeline.core.resume import Progress
from pipeline.util.errors import UserError
from pipeline.validation.poses import sample_poses, transfer_table
from pipeline.validation.validate import ReplayRecord, write_grasp

#: grasps replayed, groups written, keys dropped, grasps reproduced, [key, successes per pose]
FRESH = {"done": 0, "kept": 0, "dropped": [], "reproduced": 0, "transfer": []}


def open_partial(path: Path, progress: Progress, fresh: bool, log) -> tuple[h5py.File, dict]:
    """The partial file to go on with and its progress, or a new one (``fresh``, no progress of
    this config, or a file unreadable after a crash in mid-write)."""
    state = None if fresh else progress.load(log)
    if state is not None and path.exists():
        try:
            h5 = h5py.File(path, "a")
        except OSError as exc:
            if "lock" in str(exc).lower():
                raise UserError(f"another replay is writing {path}; wait for it or stop "
                                f"it") from None
            log("replay: the partial file from an interrupted run is unreadable; starting over")
        else:
            for name in list(h5)[state["kept"]:]:
                del h5[name]  # written after the last committed chunk
            return h5, state
    progress.clear()  # before the file it describes is replaced
    path.unlink(missing_ok=True)
    return h5py.File(path, "w"), json.loads(json.dumps(FRESH))


def append_records(h5: h5py.File, records: list[ReplayRecord], state: dict) -> dict:
    """Write the reproduced grasps of ``records`` into ``h5``; returns the new progress (the
    caller saves it once the file is flushed: a crash before that leaves groups that a resume
    deletes)."""
    kept, dropped = state["kept"], list(state["dropped"])
    reproduced = state.get("reproduced", kept)  # progress files of before pose variants
    transfer = list(state.get("transfer", []))
    for record in records:
        if not record.reproduced:
            dropped.append(record.key)
            continue
        kept += len(write_grasp(h5, f"grasp_{reproduced:05d}", record))
        reproduced += 1
        if record.variants:
            transfer.append([record.key, [v.result.success for v in record.variants]])
    h5.flush()
    return {"done": state["done"] + len(records), "kept": kept, "dropped": dropped,
            "reproduced": reproduced, "transfer": transfer}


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


