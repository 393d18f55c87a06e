"""HDF5 in the robomimic layout, as robomimic's own ``SequenceDataset`` and BC read it.

``data`` (attrs ``total``, ``env_args`` JSON with ``type``, ``env_name``, ``env_kwargs``;
``action_offset``, ``action_scale``), ``data/demo_<i>`` (attr ``num_samples``; ``actions`` in
[-1, 1], ``rewards``, ``dones``, ``states``, ``obs/<key>`` and ``next_obs/<key>``, every key
``(T, D)`` with ``D ≥ 1``, images ``(T, H, W, 3)`` uint8; genome, fitness, descriptor,
robustness as attributes) and the filter keys ``mask/train`` and ``mask/valid`` (demo names;
a merged dataset's ``mask/heldout`` too, :func:`merge_robomimic`).

Actions are normalised per dimension: ``actions = (raw - action_offset) / action_scale``, so
``raw = actions * action_scale + action_offset`` (:func:`raw_actions`). The bounds are the arm's
joint limits and the gripper command's [0, 1], widened to the data where a target lies outside.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import h5py
import numpy as np

from pipeline.formats.episodes import Episode
from pipeline.util.atomic import atomic_path
from pipeline.util.h5writer import H5Writer

#: robomimic's ``EnvType.GYM_TYPE``, its generic simulator type. No gym environment is
#: registered under ``env_name``: robomimic's rollouts need ``experiment.rollout.enabled=False``.
ENV_TYPE = 2
NORMALIZATION = "actions = (raw - action_offset) / action_scale"


def env_args(robot: str, object_name: str, env_kwargs: dict) -> dict:
    """``data.attrs["env_args"]`` as robomimic's ``get_env_metadata_from_dataset`` reads it."""
    return {"type": ENV_TYPE, "env_name": f"QDGrasp-{robot}-{object_name}-v0",
            "env_version": "qd-grasp", "env_kwargs": env_kwargs}


def action_limits(world) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the action dimensions: arm joint limits and the gripper's [0, 1]."""
    robot = world.robot
    index = [robot.movable_joints.index(j) for j in robot.arm_joints]
    low = [robot.ik_lower[i] for i in index] + [0.0]
    high = [robot.ik_upper[i] for i in index] + [1.0]
    return np.asarray(low, dtype=float), np.asarray(high, dtype=float)


def raw_actions(path: Path, demo: str) -> np.ndarray:
    """The un-normalised actions (joint targets in rad, gripper 0/1) of ``data/<demo>``."""
    with h5py.File(path, "r") as h5:
        return _raw(h5["data"], h5["data"][demo]["actions"][:])


def _raw(data: h5py.Group, actions: np.ndarray) -> np.ndarray:
    """Normalised ``actions`` of a file's ``data`` group back in rad and 0/1."""
    return actions * data.attrs["action_scale"] + data.attrs["action_offset"]


def _write_demo(data: h5py.Group, name: str, episode: Episode) -> None:
    demo = data.create_group(name)
    demo.attrs["num_samples"] = len(episode)
    for key in ("actions", "rewards", "dones", "states"):
        demo.create_dataset(key, data=getattr(episode, key), compression="gzip")
    for group, values in (("obs", episode.obs), ("next_obs", episode.next_obs)):
        for key, array in values.items():
            demo.create_dataset(f"{group}/{key}", data=array, compression="gzip")
    for key, value in episode.attrs.items():
        demo.attrs[key] = np.nan if value is None else value
    demo.attrs["source_grasp"] = episode.name


def normalize_actions(data: h5py.Group, names: list[str], limits) -> None:
    """Scale every demo's actions into [-1, 1] and record how (attrs on ``data``)."""
    width = data[names[0]]["actions"].shape[1] if names else 1
    low = np.full(width, np.inf) if limits is None else np.array(limits[0], dtype=float)
    high = np.full(width, -np.inf) if limits is None else np.array(limits[1], dtype=float)
    for name in names:
        actions = data[name]["actions"][:]
        low, high = np.minimum(low, actions.min(0)), np.maximum(high, actions.max(0))
    if not names and limits is None:
        low, high = np.zeros(width), np.zeros(width)
    offset = (high + low) / 2
    scale = np.where(high > low, (high - low) / 2, 1.0)
    for name in names:
        actions = data[name]["actions"]
        scaled = np.clip((actions[:] - offset) / scale, -1.0, 1.0)  # clip: rounding only
        actions[...] = scaled.astype(np.float32)
    data.attrs["action_offset"], data.attrs["action_scale"] = offset, scale
    data.attrs["action_normalization"] = NORMALIZATION


def write_robomimic(path: Path, episodes: Iterable[Episode], env_meta: dict,
                    action_bounds: tuple[np.ndarray, np.ndarray] | None = None) -> int:
    """Write the episodes to ``path`` (atomically); returns the number of demos.

    ``env_meta`` is :func:`env_args`' dict; ``action_bounds`` (:func:`action_limits`) fixes the
    normalisation, else it spans the data. The masks come from each episode's ``split``.
    """
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists; refusing to overwrite a dataset")
    masks: dict[str, list[str]] = {"train": [], "valid": []}
    names: list[str] = []
    total = 0
    # H5Writer: a full disk is one line naming the file, never a crash inside HDF5.
    with atomic_path(path) as tmp, H5Writer(tmp, shown=path) as writer:
        h5 = writer.file
        data = h5.create_group("data")
        for i, episode in enumerate(episodes):
            name = f"demo_{i}"
            _write_demo(data, name, episode)
            names.append(name)
            masks[episode.split].append(name)
            total += len(episode)
            writer.check()  # at the first refused write, not after the last demo
        normalize_actions(data, names, action_bounds)
        data.attrs["total"] = total
        data.attrs["env_args"] = json.dumps(env_meta)
        for key, members in masks.items():
            h5.create_dataset(f"mask/{key}", data=np.array(members, dtype="S"))
    return len(names)


def _bounds(sources: list[Path]) -> tuple[np.ndarray, np.ndarray]:
    """The union of the sources' action bounds (each ``offset ± scale``)."""
    spans = []
    for source in sources:
        with h5py.File(source, "r") as h5:
            offset, scale = h5["data"].attrs["action_offset"], h5["data"].attrs["action_scale"]
            spans.append((offset - scale, offset + scale))
    return (np.min([low for low, _ in spans], axis=0), np.max([high for _, high in spans], axis=0))


def merge_robomimic(path: Path, demos: list[tuple[Path, str, str, dict]], env_meta: dict) -> int:
    """One robomimic file at ``path`` (atomically) of other files' demos; returns their number.

    ``demos``: (source file, its demo name, the merged split, attributes to add), in merged
    order: they become ``demo_0`` … ``demo_<n-1>``, with the masks of every split named. The
    sources' actions are normalised each over its own bounds: they are rescaled over the union
    of those bounds, so one ``action_offset``/``action_scale`` holds for the whole file.
    """
    path = Path(path)
    sources = sorted({source for source, *_ in demos})
    bounds = _bounds(sources)
    masks: dict[str, list[str]] = {"train": [], "valid": []}
    names, total, opened = [], 0, {}
    with atomic_path(path) as tmp, H5Writer(tmp, shown=path) as writer:
        data = writer.file.create_group("data")
        try:
            for i, (source, demo, part, attrs) in enumerate(demos):
                src = opened.setdefault(source, h5py.File(source, "r"))
                name = f"demo_{i}"
                src.copy(src["data"][demo], data, name)
                actions = data[name]["actions"]
                actions[...] = _raw(src["data"], actions[:]).astype(np.float32)
                data[name].attrs.update(attrs)
                names.append(name)
                masks.setdefault(part, []).append(name)
                total += int(data[name].attrs["num_samples"])
                writer.check()
        finally:
            for h5 in opened.values():
                h5.close()
        normalize_actions(data, names, bounds)
        data.attrs["total"] = total
        data.attrs["env_args"] = json.dumps(env_meta)
        for key, members in masks.items():
            writer.file.create_dataset(f"mask/{key}", data=np.array(members, dtype="S"))
    return len(names)
