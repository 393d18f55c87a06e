"""The ``merge`` command: per-object datasets (or a sweep's) merged into one dataset of many
objects (``pipeline.formats.merge``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.util.errors import UserError

MERGE_HELP = """\
Merge per-object qd-grasp datasets of one robot into one dataset folder:

  lerobot/                 one LeRobot v3.0 dataset (lerobot's aggregate_datasets); each
                           episode's task names its object, lerobot/episodes_qd.parquet has an
                           object column
  grasps_robomimic.hdf5    every demo, renumbered; mask/train, mask/valid (, mask/heldout)
  README.md                the card: a table per object, the splits, provenance
  dataset_info.json, export_files.json

Splits: train and valid are each dataset's own split of its grasps; --heldout-objects moves
every episode of the objects it names to a third split, heldout (objects never trained on).
lerobot/splits.json lists each split's episode indices (lerobot-train --dataset.episodes).
MCAP, scene folders and plots stay in the per-object datasets.

The datasets must be finished exports of one robot, in one LeRobot layout, with the same
cameras and image size, one per object; anything else is refused in one line naming the two
that differ. Datasets without episodes are left out. The dataset is written in a staging folder
and moved into place: an interrupted merge leaves nothing that looks complete. Rerunning the
same merge replaces the earlier one; any other qd-grasp dataset at --out needs --force, and
only the files qd-grasp wrote there are replaced (yours stay). A folder that is not a qd-grasp
dataset is never written into.

  python -m pipeline merge --datasets runs/sweep/wsg50 --out datasets/kuka_wsg50/all
  python -m pipeline merge --datasets datasets/kuka_wsg50/mug,datasets/kuka_wsg50/banana \\
      --out datasets/kuka_wsg50/mug_banana --heldout-objects banana
"""


def add_merge_parser(sub) -> None:
    """Add the ``merge`` command."""
    merge = sub.add_parser("merge", help="merge per-object datasets into one dataset of many "
                                         "objects (LeRobot, robomimic, card)",
                           description=MERGE_HELP,
                           formatter_class=argparse.RawDescriptionHelpFormatter,
                           epilog="Exit status: 0 when the dataset was written, 2 for bad input "
                                  "(nothing written).")
    merge.add_argument("--datasets", required=True, metavar="DIR[,DIR]",
                       help="comma-separated dataset folders, or a sweep's --out folder (every "
                            "object it finished with grasps: OUT/datasets/<object>)")
    merge.add_argument("--out", required=True, type=Path, metavar="DIR",
                       help="the merged dataset's folder (new, empty, or an earlier merge)")
    merge.add_argument("--heldout-objects", default="", metavar="OBJ[,OBJ]",
                       help="objects whose every episode goes to the heldout split, by the "
                            "name their datasets record (mug, power_drill, …)")
    merge.add_argument("--force", action="store_true",
                       help="replace another qd-grasp dataset at --out (only its files)")


def dataset_folders(spec: str) -> list[Path]:
    """The dataset folders ``--datasets`` names: a sweep folder stands for its finished
    objects' datasets, in its order.

    Raises:
        UserError: a folder that does not exist, or a sweep with no finished dataset.
    """
    from pipeline.cli.sweep_object import FINISHED
    from pipeline.cli.sweep_report import SWEEP_JSON, previous_rows

    folders: list[Path] = []
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        path = Path(item)
        if not path.is_dir():
            raise UserError(f"--datasets {item}: no such folder")
        if (path / SWEEP_JSON).is_file():
            rows = previous_rows(path).values()
            found = [Path(r["dataset_dir"]) for r in rows
                     if r.get("status") == FINISHED and r.get("validated_grasps")]
            if not found:
                raise UserError(f"--datasets {item}: the sweep finished no object with grasps "
                                f"yet (see {path / 'README.md'})")
            folders += found
        else:
            folders.append(path)
    if not folders:
        raise UserError("--datasets names no folder")
    return folders


def cmd_merge(args: argparse.Namespace) -> None:
    """Merge the datasets and say what the merged one holds."""
    from pipeline.formats.merge import merge

    heldout = [o.strip() for o in args.heldout_objects.split(",") if o.strip()]
    info = merge(dataset_folders(args.datasets), args.out, heldout, forced=args.force)
    print(f"merge: {info['demos']} episodes of {len(info['objects'])} objects → {args.out} "
          f"(train {info['train_demos']}, valid {info['valid_demos']}, heldout "
          f"{info['heldout_demos']})"
          + (f"; left out, no episodes: {', '.join(info['skipped'])}" if info["skipped"] else ""))
