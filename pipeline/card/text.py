"""The dataset card: README.md text and its plots, from the run directory's artifacts."""

from __future__ import annotations

from pathlib import Path

from pipeline.core.rundir import RunDir

PLOTS = ("coverage.png", "success_heatmap.png", "touch_points.png", "trajectories.png")
POSE_PLOT = "pose_distribution.png"  #: only when replay made pose-diverse demos


def write_plots(run: RunDir, staging: Path) -> None:
    """The card's PNGs from the generate and replay artifacts of ``run``."""
    import json

    import pandas as pd

    from pipeline.card import plots
    from pipeline.qd.archives import GRID_DIMS

    generate = run.generate
    plots.coverage_curves(pd.read_csv(generate.metrics), staging / PLOTS[0])
    plots.success_heatmap(pd.read_csv(generate.success_archive), GRID_DIMS, staging / PLOTS[1])
    plots.touch_points(pd.read_csv(generate.outcome_archive), staging / PLOTS[2])
    plots.trajectories(run.replay.grasps, staging / PLOTS[3])
    summary = json.loads(run.replay.summary.read_text()) if run.replay.summary.exists() else {}
    if summary.get("pose_transfer"):
        plots.pose_distribution(summary["pose_transfer"], staging / POSE_PLOT)


def card_text(info: dict, manifest: dict) -> str:
    """The dataset card (README.md): contents, provenance, metrics, loading, licences."""
    stages = info["stages"]
    gen = (stages.get("generate") or {}).get("outputs", {}).get("summary", {})
    rep = (stages.get("replay") or {}).get("outputs", {})
    diff = (stages.get("difficulty") or {}).get("outputs", {})
    search = (stages.get("generate") or {}).get("config", {})
    lines = [
        f"# Grasp demonstrations: {info['robot']} × {info['object']}",
        "",
        "Diverse successful grasps found by Quality-Diversity search (qd-grasp) in pybullet, "
        "each re-simulated from its genome and kept only if it grasps again.",
        "",
        *_contents(info, rep),
        *_timing(search.get("closing") or "touch"),
        *_gallery(info.get("pictures", [])),
        *_poses(rep),
        "## Plots",
        *[f"![{name[:-4]}]({name})" for name in PLOTS],
        "",
        *_how_it_was_made(info, gen, rep, diff, search),
        *_rebuild(),
        *_loading(info),
        *_licences(manifest),
    ]
    return "\n".join(lines)


def _contents(info: dict, rep: dict) -> list[str]:
    """What the folder holds, format by format."""
    return [
        "## Contents",
        _layout(info) if info.get("lerobot_layout") else
        f"- `lerobot/`: LeRobot v3.0 dataset `{info['lerobot_repo_id']}`, one episode per grasp "
        "at 24 fps: `observation.state` (joint positions, arm then hand), "
        "`observation.environment_state` (object pose: centre-of-mass position and xyzw "
        "quaternion; then the object's size along its own axes, m), "
        f"`observation.ee_pose` (world pose of `{info.get('ee_link', '?')}`, the "
        "arm's flange frame, not the tool centre point), "
        f"`action` ({info.get('arm_joints', 'the')} arm joint targets in rad "
        "+ gripper command 0 open / 1 closed), `next.reward` (1 where the grasp holds after "
        "the action), `next.done` (last frame)"
        + (", `observation.images.<camera>`" if info["cameras"] else "") + ". "
        "Per-episode genome, fitness, cell, robustness and descriptor in "
        "`lerobot/episodes_qd.parquet`. Split: train episodes first, then valid; "
        "`meta/info.json` `splits` holds their ranges, `lerobot/splits.json` their indices.",
        f"- `grasps_robomimic.hdf5`: {info['demos']} demos in the robomimic layout "
        "(`data/demo_<i>`: `obs/<key>` and `next_obs/<key>` each (T, D), `actions`, "
        "`rewards`, `dones`, `states`; `mask/train`, `mask/valid`, the same split as LeRobot's); "
        "per demo the genome, fitness, behaviour descriptor, archive cell and robustness are "
        "attributes. `actions` are scaled into [-1, 1]: `raw = actions * "
        "data.attrs['action_scale'] + data.attrs['action_offset']` (bounds: the arm's joint "
        "limits and the gripper's [0, 1]). `env_args` has robomimic's `type` 2 (its generic "
        "gym type; no gym environment is registered, so run robomimic with rollouts off), "
        "`env_name` and the scene settings in `env_kwargs`.",
        f"- `grasps.mcap`: the same episodes one after another ({info['mcap_messages']} "
        "messages in Foxglove's own protobuf types, descriptors embedded: `/tf` "
        "foxglove.FrameTransforms for every link and the object, `/object/pose` "
        "foxglove.PoseInFrame, `/scene` foxglove.SceneUpdate (table, object mesh), "
        "`/joint_states` foxglove.JointStates; `/events` qdgrasp.GraspEvent, JSON). Open it in "
        "Foxglove.",
        f"- Camera images: {', '.join(info['cameras']) or 'none (replay --cameras front,wrist)'}.",
        "- Clean grasps only (object barely moved before the gripper closed): "
        f"{'yes' if info['clean_only'] else 'no'}; {rep.get('clean', '?')} of "
        f"{rep.get('reproduced', '?')} reproduced grasps are clean.",
        "",
    ]


def _layout(info: dict) -> str:
    """The LeRobot dataset in the robot's own layout (its YAML's ``lerobot:`` block)."""
    layout = info["lerobot_layout"]
    gripper = ("0 closed … 100 open" if layout["gripper_scale"] == "percent"
               else "the joint's own value")
    return (f"- `lerobot/`: LeRobot v3.0 dataset `{info['lerobot_repo_id']}` in LeRobot's own "
            f"layout for `{layout['robot_type']}` (what lerobot-record writes, so it merges with "
            "real recordings), one episode per grasp at "
            f"{layout['fps']} fps"
            + (f" (resampled from the {layout['control_fps']} Hz control rate: joint positions "
               "interpolated in time, commands held)" if layout["fps"] != layout["control_fps"]
               else "") + ": `observation.state` and "
            f"`action` named {', '.join(f'`{n}`' for n in layout['names'])} (arm in "
            f"{layout['arm_unit']}, gripper {gripper})"
            + (", `observation.images.<camera>` as videos" if info["cameras"] else "") + ". "
            + ("" if info["cameras"] else
               "No camera was recorded, and this layout has no object pose (lerobot-record "
               "writes none): a policy trained on it cannot see where the object is (ACT "
               "refuses it); `replay --cameras front` records one. ")
            + "Per-episode genome, fitness, cell, robustness and descriptor in "
            "`lerobot/episodes_qd.parquet`. Split: train episodes first, then valid; "
            "`meta/info.json` `splits` holds their ranges, `lerobot/splits.json` their indices.")


def _timing(closing: str) -> list[str]:
    """How observations, actions and rewards line up in time, under the search's ``closing``
    rule (``pipeline.sim.fidelity.CLOSINGS``)."""
    closes = ("The palmar reflex closes the gripper at the control step after the first touch"
              if closing == "touch" else
              "The gripper closes at the control step after the first touch (the palmar "
              "reflex) or, untouched, when the plan reaches its second waypoint (two thirds "
              "of the episode)")
    return [
        "## Timing of observations and actions",
        "Frame t holds the observation *before* action t, that action, and the reward and done "
        "flag it earned; frame 0 is the freshly reset scene. robomimic's `next_obs` is the "
        "observation after the action (the next frame's observation; for the last frame the "
        "final state). One frame is one control step (10 simulation steps at 240 Hz); the "
        f"gripper command is the one given at the start of the step. {closes}, so every motor "
        "command falls on a control step and the actions, replayed open-loop from the reset "
        "scene, reproduce the demonstration exactly.",
        "",
    ]


def _how_it_was_made(info: dict, gen: dict, rep: dict, diff: dict,
                     search: dict) -> list[str]:
    """Search, replay and difficulty figures, and the code and packages that made them."""
    prior = search.get("prior") or "uniform"  # the settings of generate's manifest
    prior = prior.get("kind", "?") if isinstance(prior, dict) else prior
    closes = "touch" if (search.get("closing") or "touch") == "touch" else "touch or waypoint 2"
    fidelity = search.get("fidelity") or {"name": "full", "solver_iterations": 50}
    return [
        "## How it was made",
        f"- Search: {prior} prior, the hand closing on {closes}, {fidelity.get('name')} "
        f"fidelity ({fidelity.get('solver_iterations')} solver iterations); every grasp "
        f"validated at full fidelity.",
        f"- Method {gen.get('method', '?')}, {gen.get('evaluations', '?')} evaluations, seed "
        f"{gen.get('seed', '?')}: {gen.get('successes', '?')} successes, cvg(A_s) = "
        f"{gen.get('cvg_success', float('nan')):.4f}, cvg(A_o) = "
        f"{gen.get('cvg_outcome', float('nan')):.4f}.",
        f"- Replay: {rep.get('reproduced', '?')} of {rep.get('candidates', '?')} "
        f"{'elites' if rep.get('grasp_set') == 'elites' else 'distinct successes'} reproduced, in "
        f"{rep.get('cells', '?')} distinct cells of the success archive; "
        f"mean robustness {_number(rep.get('mean_robustness'), '.2f')} (share of "
        f"{rep.get('robustness', {}).get('trials', '?')} perturbed re-runs that still grasp).",
        f"- Difficulty ({diff.get('n_ed', '?')} uniform random genomes): "
        f"η_o = {_ratio(diff, 'eta_o')}, η_s = {_ratio(diff, 'eta_s')} (95 % Wilson intervals).",
        f"- Code {info['code_version']}; packages: "
        + ", ".join(f"{k} {v}" for k, v in sorted(info["packages"].items())) + ".",
        "",
    ]


def _rebuild() -> list[str]:
    """The self-contained scene and its plain-pybullet replay."""
    return [
        "## Rebuild the scene and replay the demos",
        "`scene/` is self-contained: the object's URDF, visual mesh and collision hulls "
        "(`scene/object/`), the robot's model file as simulated with the meshes it uses "
        "(`scene/robot/`, from pybullet_data and example-robot-data), and `scene/scene.json` "
        "with every setting the physics depends on (time step, solver iterations, gravity, "
        "floor, table and its friction, object pose and friction, robot base, each "
        "`changeDynamics` call, disabled collision pairs, motor forces and velocity limits, "
        "hand targets, control rate). `scene/replay.py` (only pybullet, numpy and h5py) "
        "rebuilds the scene from them and plays demos open-loop:",
        "```",
        "python scene/replay.py --demo demo_0 demo_1   # all demos without --demo; --gui to watch",
        "```",
        "",
    ]


def _loading(info: dict) -> list[str]:
    """Loading with LeRobot, our loaders and h5py; training a policy."""
    return [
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
        "    scale, offset = f['data'].attrs['action_scale'], f['data'].attrs['action_offset']",
        "    actions = f[f'data/{train[0]}/actions'][:] * scale + offset  # rad, gripper 0/1",
        "```",
        "Train a LeRobot policy on the train split (ACT or diffusion, CPU or GPU); its "
        "outputs go outside this folder, which holds only what export wrote and what you put "
        "here yourself (a new export replaces only its own files, listed in "
        "`export_files.json`):",
        "```",
        train_command(info["lerobot_repo_id"], f"{info['robot']}_{info['object']}_act"),
        "```",
        "",
    ]


def train_command(repo_id: str, output: str) -> str:
    """The card's lerobot-train command on the dataset's train split (``lerobot/``)."""
    return (f"HF_HUB_OFFLINE=1 lerobot-train --dataset.repo_id={repo_id} "
            "--dataset.root=lerobot --dataset.episodes=\"$(python -c 'import json; "
            "print(json.load(open(\"lerobot/splits.json\"))[\"train\"])')\" "
            "--policy.type=act --policy.device=cpu --policy.push_to_hub=false "
            f"--output_dir=../outputs/{output} --steps=20000")


def _licences(manifest: dict) -> list[str]:
    """Where the object and the robot models come from."""
    return [
        "## Licences and credits",
        f"- Object: {manifest['source']['licence']} — YCB Object and Model Set "
        "(Calli et al., 2015) where it comes from YCB.",
        "- Robot models: Bullet pybullet_data (zlib), example-robot-data (BSD).",
        "",
    ]


def _gallery(pictures: list[str]) -> list[str]:
    """The card's gallery section: the best grasps at their lift, an animation, the object."""
    if not pictures:
        return []
    captions = {"gallery.png": "The variety found: the fittest grasp of each of up to 16 "
                               "success cells spread over the behaviour space, at the moment "
                               "of the lift (fixed camera; archive cell and fitness on each)",
                "gallery.gif": "Four of them, whole episodes, real time",
                "decomposition.png": "The object: visual mesh and the convex hulls it collides "
                                     "with"}
    lines = ["## Gallery"]
    for name in pictures:
        lines += [f"{captions.get(name, name)}:", "", f"![{name[:-4]}]({name})", ""]
    return lines


def _poses(replay: dict) -> list[str]:
    """The card's section on pose-diverse demos, when replay made them."""
    transfer = replay.get("pose_transfer")
    if not transfer:
        return []
    low, high = transfer["transfer_ci95"]
    region = transfer["region"]
    return ["## Object poses",
            f"Besides the search's grasps (object at its resting pose), each reproduced grasp "
            f"was re-targeted to {transfer['count']} object poses (uniform: dx "
            f"{region['dx'][0]:+.3f}…{region['dx'][1]:+.3f} m, dy {region['dy'][0]:+.3f}…"
            f"{region['dy'][1]:+.3f} m, yaw {region['dyaw'][0]:+.2f}…{region['dyaw'][1]:+.2f} "
            "rad; seed " f"{transfer['seed']}): its waypoints moved with the object, re-encoded "
            "as a genome and simulated there; only the ones that grasp are kept "
            f"({replay.get('posed_demos', '?')} demos). Transfer rate "
            f"{_number(transfer['transfer_rate'], '.1%')} of {transfer['attempts']} attempts "
            f"(95 % Wilson [{low:.1%}, {high:.1%}]). Each episode's starting pose is `pose` "
            "(dx, dy, dyaw) in `lerobot/episodes_qd.parquet` and in the HDF5 demo attributes; "
            "`retargeted_from` names the grasp it came from.", "",
            f"![pose distribution]({POSE_PLOT})", ""]


def _number(value, spec: str) -> str:
    return format(value, spec) if isinstance(value, int | float) else "?"


def _ratio(difficulty: dict, key: str) -> str:
    value, interval = difficulty.get(key), difficulty.get(f"{key}_ci95")
    if not isinstance(value, int | float):
        return "?"
    text = f"{value:.2%}"
    return text + (f" [{interval[0]:.2%}, {interval[1]:.2%}]" if interval else "")
