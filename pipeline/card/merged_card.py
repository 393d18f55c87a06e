"""The card (README.md) of a dataset of many objects (``pipeline.formats.merge``), from its
``dataset_info.json``: a table per object, the splits, loading, provenance."""

from __future__ import annotations

from pipeline.card.text import train_command


def merged_card(info: dict) -> str:
    """The merged dataset's README.md."""
    objects = info["objects"]
    lines = [
        f"# Grasp demonstrations: {info['robot']} × {len(objects)} objects",
        "",
        "The per-object qd-grasp datasets listed under Provenance, merged into one: diverse "
        "successful grasps found by Quality-Diversity search in pybullet, each re-simulated "
        "from its genome and kept only if it grasps again. Each episode's LeRobot `task` names "
        "its object (\"grasp the mug and lift it\").",
        "",
        "## Objects",
        "| object | episodes | train | valid | heldout | validated grasps | mean robustness |",
        "|---|---|---|---|---|---|---|",
        *[f"| {r['object']} | {r['episodes']} | {r['train']} | {r['valid']} | {r['heldout']} "
          f"| {_n(r.get('grasps'))} | {_f(r.get('mean_robustness'))} |" for r in objects],
        f"| **all** | {info['demos']} | {info['train_demos']} | {info['valid_demos']} "
        f"| {info['heldout_demos']} | | |",
        "",
        *_splits(info),
        *_contents(info),
        *_loading(info),
        *_provenance(info),
    ]
    return "\n".join(lines)


def _splits(info: dict) -> list[str]:
    held = info["heldout_objects"]
    return [
        "## Splits",
        "- `train`: the train episodes of every object not held out.",
        "- `valid`: the valid episodes of those objects (other grasps of objects seen in "
        "training), as each per-object dataset split them.",
        "- `heldout`: every episode of the held-out objects, "
        + (", ".join(f"`{o}`" for o in held) if held else "none here (`merge "
                                                          "--heldout-objects`)")
        + ": objects never seen in training.",
        "",
        "Episodes come train, then valid, then heldout: `lerobot/meta/info.json` `splits` holds "
        "their ranges, `lerobot/splits.json` their indices; the robomimic file has the same "
        "split as filter keys `mask/train`, `mask/valid`" + (", `mask/heldout`" if held else "")
        + ". `lerobot/episodes_qd.parquet` names each episode's `object`, its split, and where "
        "it came from (`source_episode_index`, `source_split` in its object's dataset).",
        "",
    ]


def _contents(info: dict) -> list[str]:
    return [
        "## Contents",
        f"- `lerobot/`: LeRobot v3.0 dataset `{info['lerobot_repo_id']}`"
        + (f" in LeRobot's own `{info['lerobot_layout']['robot_type']}` layout"
           if info.get("lerobot_layout") else "")
        + ", the features of the per-object datasets (their cards describe them), merged by "
        "lerobot's own `aggregate_datasets`.",
        f"- `grasps_robomimic.hdf5`: {info['demos']} demos `data/demo_<i>`, in the LeRobot "
        "episodes' order (demo i is episode i); each demo's `object` and `source_demo` are "
        "attributes. `actions` are scaled into [-1, 1] over one range for the whole file: "
        "`raw = actions * data.attrs['action_scale'] + data.attrs['action_offset']`. "
        "`env_args` names the robot and `multi-object`; `env_kwargs.objects` holds each "
        "object's scene settings.",
        "- Not merged: MCAP (each object's `grasps.mcap` is in its own dataset), the scene "
        "folders, galleries and plots (likewise).",
        f"- Camera images: {', '.join(info['cameras']) or 'none'}.",
        "",
    ]


def _loading(info: dict) -> list[str]:
    repo = info["lerobot_repo_id"]
    return [
        "## Loading",
        "```python",
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset",
        f"ds = LeRobotDataset('{repo}', root='lerobot')",
        "import pandas as pd",
        "objects = pd.read_parquet('lerobot/episodes_qd.parquet')[['episode_index', 'object']]",
        "```",
        "Train a LeRobot policy on the train split; robomimic takes `--dataset "
        "grasps_robomimic.hdf5` with `train.hdf5_filter_key=train` and "
        "`train.hdf5_validation_filter_key=valid` (or `heldout`):",
        "```",
        train_command(repo, f"{info['robot']}_multi_object_act"),
        "```",
        "",
    ]


def _provenance(info: dict) -> list[str]:
    return [
        "## Provenance",
        "Merged by `python -m pipeline merge` (code "
        f"{info.get('code_version', '?')}) from these datasets (each with the sha256 of its "
        "`export_files.json`, which lists every file of it with its hash); the licences and "
        "the way each was made are in their own cards:",
        *[f"- `{s['object']}`: `{s['dataset']}` (`{s['export_files_sha256']}`)"
          for s in info["sources"]],
        *([f"- left out, no episodes: {', '.join(f'`{s}`' for s in info['skipped'])}"]
          if info.get("skipped") else []),
        "",
    ]


def _n(value) -> str:
    return "—" if value is None else str(value)


def _f(value) -> str:
    return "—" if value is None else f"{value:.2f}"
