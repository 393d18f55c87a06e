"""One dataset of many objects: per-object dataset folders merged into one dataset folder.

The sources are finished exports of one robot in one LeRobot layout (their ``export_files.json``
checked: a damaged source is refused, not half-merged). The merged folder holds ``lerobot/``
(lerobot's own ``split_dataset`` and ``aggregate_datasets``; each episode keeps its object's
task, ``episodes_qd.parquet`` gains an ``object`` column), ``grasps_robomimic.hdf5`` (every demo,
renumbered, its object an attribute), a card with a table per object, ``dataset_info.json`` and
``export_files.json``. MCAP is not merged: each source keeps its own ``grasps.mcap``.

Splits: ``train`` and ``valid`` are each source's own split of its grasps; the objects named in
``heldout_objects`` go, every episode of them, to a third split ``heldout`` (objects the policy
never saw in training). Episodes come train (every object), then valid, then heldout, so each
split is one range, as ``meta/info.json``'s ``"start:end"`` splits say.

The folder is built in a staging folder and its files moved into place as export's are
(``pipeline.formats.destination``): without ``forced`` only an earlier merge of the same sources
is replaced; with it any qd-grasp dataset, and only the files qd-grasp wrote there.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from pipeline.core import compat
from pipeline.formats import dataset_folder, destination
from pipeline.formats.bundle import HDF5_NAME, LEROBOT_NAME
from pipeline.formats.episodes import HELDOUT, PARTS
from pipeline.formats.hdf5 import env_args, merge_robomimic
from pipeline.formats.lerobot import SPLITS, merge_lerobot
from pipeline.objects.catalogue import file_sha256
from pipeline.sim.robot_config import robot_name
from pipeline.util.atomic import write_json, write_text
from pipeline.util.errors import UserError
from pipeline.util.provenance import provenance

KIND = "multi-object"  #: ``dataset_info.json``'s ``kind`` of a merged dataset


@dataclass(frozen=True)
class Member:
    """One source dataset folder as the merge reads it."""

    folder: Path
    info: dict  #: its ``dataset_info.json``
    splits: dict[str, list[int]]  #: its ``lerobot/splits.json``

    @property
    def object(self) -> str:
        return self.info["object"]

    @property
    def robot(self) -> str:
        return robot_name(self.info["robot"])  # a user's robot is named by its YAML's path

    @property
    def layout(self) -> str:
        own = self.info.get("lerobot_layout")
        return f"LeRobot's {own['robot_type']} layout" if own else "qd-grasp's LeRobot layout"

    def lerobot_info(self) -> dict:
        return json.loads((self.folder / LEROBOT_NAME / "meta" / "info.json").read_text())


def read_member(folder: Path) -> Member:
    """The finished per-object dataset at ``folder``.

    Raises:
        UserError: not a finished dataset (or one whose files changed), or a merged one.
    """
    folder = Path(folder).resolve()
    problems = dataset_folder.damage(folder)
    if problems:
        raise UserError(f"{folder} is not a finished qd-grasp dataset: {problems[0]}")
    info = json.loads((folder / dataset_folder.INFO_NAME).read_text())
    if info.get("kind") == KIND:
        raise UserError(f"{folder} is a merged dataset; merge the per-object datasets it was "
                        f"made of ({', '.join(s['dataset'] for s in info['sources'])})")
    splits = json.loads((folder / LEROBOT_NAME / SPLITS).read_text())
    return Member(folder, info, splits)


def check_members(members: list[Member]) -> None:
    """One robot, one LeRobot layout, the same features and one dataset per object.

    Raises:
        UserError: one line naming the two datasets that differ.
    """
    first = members[0]
    for other in members[1:]:
        for what, why in (("robot", "a merged dataset holds one robot"),
                          ("layout", "LeRobot merges only datasets of one layout")):
            if getattr(first, what) != getattr(other, what):
                raise UserError(f"cannot merge {first.folder} ({getattr(first, what)}) with "
                                f"{other.folder} ({getattr(other, what)}): {why}")
        mine, theirs = first.lerobot_info(), other.lerobot_info()
        differ = sorted(k for k in {**mine["features"], **theirs["features"]}
                        if mine["features"].get(k) != theirs["features"].get(k))
        if differ or mine["fps"] != theirs["fps"]:
            raise UserError(f"cannot merge {first.folder} with {other.folder}: their LeRobot "
                            f"features differ ({', '.join(differ) or 'fps'}); export both with "
                            f"the same --cameras and --image-size")
    seen: dict[str, Path] = {}
    for member in members:
        if member.object in seen:
            raise UserError(f"two datasets of {member.object}: {seen[member.object]} and "
                            f"{member.folder}; merge one dataset per object")
        seen[member.object] = member.folder


def plan(members: list[Member], heldout: list[str]) -> list[tuple[Member, list[int], str]]:
    """(member, its episode indices, merged split) in merged order: train, valid, heldout.

    Raises:
        UserError: a held-out object no source holds, or every object held out.
    """
    objects = [m.object for m in members]
    unknown = sorted(set(heldout) - set(objects))
    if unknown:
        raise UserError(f"--heldout-objects {', '.join(unknown)}: no dataset of that object "
                        f"(the datasets hold {', '.join(objects)})")
    seen = [m for m in members if m.object not in heldout]
    if not seen:
        raise UserError("--heldout-objects names every object: nothing is left to train on")
    segments = [(m, sorted(m.splits.get(part, [])), part) for part in PARTS[:2] for m in seen]
    segments += [(m, sorted(i for p in PARTS[:2] for i in m.splits.get(p, [])), HELDOUT)
                 for m in members if m.object in heldout]
    return [s for s in segments if s[1]]


def _earlier_merge(folder: Path, members: list[Member]) -> bool:
    try:
        info = json.loads((folder / dataset_folder.INFO_NAME).read_text())
        return info.get("kind") == KIND and sorted(s["dataset"] for s in info["sources"]) \
            == sorted(str(m.folder) for m in members)
    except (OSError, ValueError, KeyError, TypeError):
        return False


def _check_out(out: Path, shown: Path, members: list[Member], forced: bool) -> None:
    """Where the merge may write (under the destination's lock).

    Raises:
        UserError: a file, someone else's folder, a source, or (without ``forced``) another
            dataset than an earlier merge of these sources.
    """
    for member in members:
        if out == member.folder or member.folder in out.parents:
            raise UserError(f"--out {shown} is inside the dataset {member.folder} it merges")
    dataset_folder.check_replaceable(out, "--out")
    if dataset_folder.is_dataset(out) and not forced and not _earlier_merge(out, members):
        raise UserError(f"{shown} holds another qd-grasp dataset, not an earlier merge of these "
                        f"datasets; pass --force to replace it (only the files qd-grasp wrote "
                        f"there)")


def merge(folders: Sequence[Path], out: Path, heldout: Sequence[str] = (),
          forced: bool = False) -> dict:
    """Merge the datasets at ``folders`` into one dataset folder at ``out``; returns its
    ``dataset_info.json``. Sources without episodes are left out (and listed as skipped).

    Raises:
        UserError: a source that is not a finished dataset, sources that cannot be merged
            (robots, layouts, features, two of one object), a bad held-out object, or an
            ``out`` the merge may not write.
    """
    members = [read_member(folder) for folder in folders]
    skipped = [str(m.folder) for m in members if not m.info.get("demos")]
    members = [m for m in members if m.info.get("demos")]
    if not members:
        raise UserError("no dataset to merge holds an episode" if skipped
                        else "no dataset to merge")
    check_members(members)
    segments = plan(members, list(heldout))
    target = Path(out).resolve()
    with destination.staged(target, Path(out),
                            lambda: _check_out(target, Path(out), members, forced)) as staging:
        info = _write(staging, members, segments, list(heldout), skipped)
    return info


def _write(staging: Path, members: list[Member], segments, heldout: list[str],
           skipped: list[str]) -> dict:
    """Every merged file, the info and the card into ``staging``; returns the info."""
    from pipeline.card.merged_card import merged_card

    first = members[0]
    repo_id = f"qd-grasp/{first.robot}_multi_object"
    scratch = staging / ".split"  # lerobot's cut-out segments: removed before the seal
    parts = merge_lerobot(staging / LEROBOT_NAME,
                          [(m.folder / LEROBOT_NAME, m.object, ep, part)
                           for m, ep, part in segments], repo_id=repo_id, scratch=scratch)
    shutil.rmtree(scratch, ignore_errors=True)
    kwargs = {m.object: _env_kwargs(m.folder / HDF5_NAME) for m in members}
    merge_robomimic(staging / HDF5_NAME,
                    [(m.folder / HDF5_NAME, f"demo_{e}", part,
                      {"object": m.object, "source_demo": f"demo_{e}"})
                     for m, ep, part in segments for e in ep],
                    env_args(first.robot, KIND, {"objects": kwargs}))
    info = {"kind": KIND, "robot": first.robot,
            "objects": [_row(m, segments) for m in members], "heldout_objects": heldout,
            "demos": len(parts), **{f"{p}_demos": parts.count(p) for p in PARTS},
            "cameras": first.info.get("cameras", []), "formats": ["lerobot-v3.0",
                                                                  "hdf5-robomimic"],
            "lerobot_repo_id": repo_id,
            **({"lerobot_layout": first.info["lerobot_layout"]}
               if first.info.get("lerobot_layout") else {}),
            "sources": [{"dataset": str(m.folder), "object": m.object,
                         "export_files_sha256": file_sha256(m.folder / dataset_folder.LIST_NAME)}
                        for m in members],
            "skipped": skipped, "producer": compat.PRODUCER, **provenance()}
    write_json(staging / dataset_folder.INFO_NAME, info)
    write_text(staging / "README.md", merged_card(info))
    return info


def _env_kwargs(path: Path) -> dict:
    import h5py

    with h5py.File(path, "r") as h5:
        return json.loads(h5["data"].attrs["env_args"]).get("env_kwargs", {})


def _row(member: Member, segments) -> dict:
    """The card's row of one object: episodes per split, grasps and robustness as recorded."""
    replay = ((member.info.get("stages") or {}).get("replay") or {}).get("outputs") or {}
    counts = {part: sum(len(ep) for m, ep, p in segments if m is member and p == part)
              for part in PARTS}
    return {"object": member.object, "episodes": sum(counts.values()), **counts,
            "grasps": replay.get("reproduced"), "mean_robustness": replay.get("mean_robustness")}
