"""The dataset card: README.md text and its plots, from the run directory's artifacts."""

from __future__ import annotations

from pathlib import Path

from pipeline.rundir import RunDir

PLOTS = ("coverage.png", "success_heatmap.png", "touch_points.png", "trajectories.png")


def write_plots(run: RunDir, staging: Path) -> None:
    """The card's PNGs from the generate and replay artifacts of ``run``."""
    import pandas as pd

    from pipeline import plots
    from pipeline.qd.archives import GRID_DIMS

    generate = run.generate
    plots.coverage_curves(pd.read_csv(generate.metrics), staging / PLOTS[0])
    plots.success_heatmap(pd.read_csv(generate.success_archive), GRID_DIMS, staging / PLOTS[1])
    plots.touch_points(pd.read_csv(generate.outcome_archive), staging / PLOTS[2])
    plots.trajectories(run.replay.grasps, staging / PLOTS[3])


def card_text(info: dict, manifest: dict) -> str:
    """The dataset card (README.md): contents, provenance, metrics, loading, licences."""
    stages = info["stages"]
    gen = (stages.get("generate") or {}).get("outputs", {}).get("summary", {})
    rep = (stages.get("replay") or {}).get("outputs", {})
    diff = (stages.get("difficulty") or {}).get("outputs", {})
    lines = [
        f"# Grasp demonstrations: {info['robot']} × {info['object']}",
        "",
        "Diverse successful grasps found by Quality-Diversity search (qd-grasp) in pybullet, "
        "each re-simulated from its genome and kept only if it grasps again.",
        "",
        "## Contents",
        f"- `lerobot/`: LeRobot v3.0 dataset `{info['lerobot_repo_id']}`, one episode per grasp "
        "at 24 fps: `observation.state` (joint positions), `observation.ee_pose`, "
        "`observation.object_pose`, `action` (7 arm joint targets + gripper command). "
        "Per-episode genome, fitness, cell, robustness and descriptor in "
        "`lerobot/episodes_qd.parquet`; the train/valid split in `lerobot/splits.json`.",
        f"- `grasps_robomimic.hdf5`: {info['demos']} demos in the robomimic layout "
        "(`data/demo_<i>`, `mask/train`, `mask/valid`); per demo the genome, fitness, "
        "behaviour descriptor, archive cell and robustness are attributes.",
        f"- `grasps.mcap`: the same episodes one after another ({info['mcap_messages']} "
        "messages, JSON with Foxglove schemas: `/tf` foxglove.FrameTransforms for every link "
        "and the object, `/object/pose` foxglove.PoseInFrame, `/scene` foxglove.SceneUpdate "
        "(table, object mesh), `/joint_states`, `/events`). Open it in Foxglove.",
        f"- Camera images: {', '.join(info['cameras']) or 'none (replay --cameras front,wrist)'}.",
        "- Clean grasps only (object barely moved before the gripper closed): "
        f"{'yes' if info['clean_only'] else 'no'}; {rep.get('clean', '?')} of "
        f"{rep.get('reproduced', '?')} reproduced grasps are clean.",
        "",
        "## Plots",
        *[f"![{name[:-4]}]({name})" for name in PLOTS],
        "",
        "## How it was made",
        f"- Method {gen.get('method', '?')}, {gen.get('evaluations', '?')} evaluations, seed "
        f"{gen.get('seed', '?')}: {gen.get('successes', '?')} successes, cvg(A_s) = "
        f"{gen.get('cvg_success', float('nan')):.4f}, cvg(A_o) = "
        f"{gen.get('cvg_outcome', float('nan')):.4f}.",
        f"- Replay: {rep.get('reproduced', '?')} of {rep.get('elites', '?')} elites reproduced; "
        f"mean robustness {_number(rep.get('mean_robustness'), '.2f')} (share of "
        f"{rep.get('robustness', {}).get('trials', '?')} perturbed re-runs that still grasp).",
        f"- Difficulty ({diff.get('n_ed', '?')} uniform random genomes): "
        f"η_o = {_ratio(diff, 'eta_o')}, η_s = {_ratio(diff, 'eta_s')} (95 % Wilson intervals).",
        f"- Code {info['code_version']}; packages: "
        + ", ".join(f"{k} {v}" for k, v in sorted(info["packages"].items())) + ".",
        "",
        "## Loading",
        "```python",
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset",
        f"ds = LeRobotDataset('{info['lerobot_repo_id']}', root='lerobot')",
        "# or, as PyTorch (observation, action) frames with the split:",
        "from pipeline.formats.loaders import LeRobotFrames, RobomimicFrames",
        f"train = LeRobotFrames('lerobot', '{info['lerobot_repo_id']}', split='train')",
        "valid = RobomimicFrames('grasps_robomimic.hdf5', split='valid', seq_len=10)",
        "import h5py",
        "with h5py.File('grasps_robomimic.hdf5') as f:",
        "    train = [n.decode() for n in f['mask/train']]",
        "    actions = f[f'data/{train[0]}/actions'][:]",
        "```",
        "",
        "## Licences and credits",
        f"- Object: {manifest['source']['licence']} — YCB Object and Model Set "
        "(Calli et al., 2015) where it comes from YCB.",
        "- Robot models: Bullet pybullet_data (zlib), example-robot-data (BSD).",
        "",
    ]
    return "\n".join(lines)


def _number(value, spec: str) -> str:
    return format(value, spec) if isinstance(value, int | float) else "?"


def _ratio(difficulty: dict, key: str) -> str:
    value, interval = difficulty.get(key), difficulty.get(f"{key}_ci95")
    if not isinstance(value, int | float):
        return "?"
    text = f"{value:.2%}"
    return text + (f" [{interval[0]:.2%}, {interval[1]:.2%}]" if interval else "")
