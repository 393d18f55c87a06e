"""Closed-loop evaluation of a trained LeRobot policy in ``qdgrasp/Grasp-v0``.

The checkpoint is checked and loaded through lerobot's own API by ``pipeline.env.policy_checkpoint``
(``PreTrainedConfig.from_pretrained``, ``get_policy_class(type).from_pretrained``,
``make_pre_post_processors`` with the normalisation saved beside the weights), observations reach it
through lerobot's ``preprocess_observation`` (the environment's features renamed to lerobot's gym
keys), and each episode runs with the object at a pose drawn from the episode's seed in ``region``:
the replay stage draws its training poses from another generator (``pipeline.validation.poses``),
and the report gives each evaluation pose's distance to the nearest training pose when a dataset is
named. Success is the environment's ``is_success``; the rate comes with a 95 % Wilson interval.
A policy trained on a robot's own LeRobot layout (the SO-101's export) is driven in its units and
at its fps by ``pipeline.env.layout_driver``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.env.layout_driver import LayoutDriver, layout_driver
from pipeline.env.policy_checkpoint import (
    LoadedPolicy,
    check_features,
    load_policy,
    trained_layout,
)
from pipeline.util.stats import wilson_interval
from pipeline.validation.poses import PoseRegion

MCAP_NAME, REPORT_NAME, POSES_NAME = "rollouts.mcap", "report.json", "poses.png"


@dataclass(frozen=True)
class PolicyEvalOptions:
    episodes: int = 20
    region: PoseRegion = PoseRegion()
    seed: int = 1_000  #: episode i resets with seed + i
    record: int = 3  #: rollouts written to the MCAP log
    device: str = "cpu"


def policy_cameras(config: Any) -> tuple[list[str], int | None]:
    """The cameras a policy looks through (its ``observation.images.<camera>`` inputs)."""
    prefix = "observation.images."
    cameras = [k[len(prefix):] for k in config.input_features if k.startswith(prefix)]
    size = config.input_features[prefix + cameras[0]].shape[-1] if cameras else None
    return cameras, size


def policy_batch(obs: dict[str, np.ndarray], task: str) -> dict:
    """The environment's observation as a batch of one for a LeRobot policy."""
    import torch
    from lerobot.envs.utils import preprocess_observation

    prefix = "observation.images."
    gym_keys = {"agent_pos": obs["observation.state"]}
    if "observation.environment_state" in obs:  # a robot's own layout has none
        gym_keys["environment_state"] = obs["observation.environment_state"]
    pixels = {k[len(prefix):]: v[None] for k, v in obs.items() if k.startswith(prefix)}
    if pixels:
        gym_keys["pixels"] = pixels
    batch = preprocess_observation({k: (v[None] if k != "pixels" else v)
                                    for k, v in gym_keys.items()})
    if "observation.ee_pose" in obs:  # not a gym key of lerobot's: the dataset's feature, as is
        batch["observation.ee_pose"] = torch.from_numpy(obs["observation.ee_pose"])[None]
    batch["task"] = [task]
    return batch


def rollout(env: Any, policy: Any, pre: Any, post: Any, seed: int,
            driver: LayoutDriver | None = None) -> dict:
    """One closed-loop episode from ``env.reset(seed=seed)``; its outcome. ``driver``: the
    policy acts in a robot's own layout, at its fps (``pipeline.env.layout_driver``)."""
    import torch

    def ask(observation: dict) -> np.ndarray:
        with torch.inference_mode():
            action = post(policy.select_action(pre(policy_batch(observation, env.task))))
        return action[0].cpu().numpy()

    policy.reset()
    obs, info = env.reset(seed=seed)
    pose, steps, returns, frames = info["pose"].tolist(), 0, 0.0, 0
    while True:
        if driver is None:
            action, frames = ask(obs), frames + 1
        else:  # every frame of the policy's that falls in this step, then the last one's command
            seen = driver.observation(obs)
            while frames < driver.frames_by(steps):
                asked, frames = ask(seen), frames + 1
            action = driver.action(asked)
        obs, reward, terminated, truncated, info = env.step(action)
        steps, returns = steps + 1, returns + reward
        if terminated or truncated:
            return {"seed": seed, "pose": pose, "success": bool(info["is_success"]),
                    "steps": steps, "policy_frames": frames, "return": returns,
                    "terminated": bool(terminated),
                    "invalid_reason": info["invalid_reason"] or None}


def training_poses(dataset: Path, object_name: str | None = None) -> np.ndarray:
    """(dx, dy, dyaw) of every train episode of an exported dataset (zeros: resting pose); of
    a merged dataset of several objects (``pipeline merge``), only those of ``object_name``."""
    import json

    import pandas as pd

    root = Path(dataset) / "lerobot"
    frame = pd.read_parquet(root / "episodes_qd.parquet")
    train = set(json.loads((root / "splits.json").read_text())["train"])
    frame = frame[frame["episode_index"].isin(train)]
    if object_name is not None and "object" in frame:  # another object's poses are not near
        frame = frame[frame["object"] == object_name]
    if "pose" not in frame:  # exported before pose-diverse demos: all at the resting pose
        return np.zeros((len(frame), 3))
    return np.array([list(p) for p in frame["pose"]], dtype=float).reshape(-1, 3)


def nearest(pose: list[float], seen: np.ndarray) -> dict:
    """The training pose nearest to ``pose`` in position, and how far it is."""
    if not len(seen):
        return {"distance_m": None, "dyaw_rad": None}
    distances = np.hypot(seen[:, 0] - pose[0], seen[:, 1] - pose[1])
    i = int(np.argmin(distances))
    return {"distance_m": float(distances[i]), "dyaw_rad": float(abs(seen[i, 2] - pose[2]))}


def evaluate_policy(checkpoint: Path | LoadedPolicy, robot: str, manifest: dict,
                    options: PolicyEvalOptions, out: Path, dataset: Path | None = None,
                    log: Callable[[str], None] = print) -> dict:
    """Roll the policy out on ``options.episodes`` held-out poses; writes ``report.json``, the
    first ``options.record`` rollouts as ``rollouts.mcap`` and ``poses.png`` (each pose seen
    from above, coloured by the outcome) into ``out``; returns the report. ``checkpoint``: a
    folder, or the policy ``load_policy`` loaded from one (checked before anything ran).

    Raises:
        UserError: the checkpoint is bad, or its features are not the environment's.
    """
    import gymnasium as gym

    import pipeline.env  # noqa: F401 - registers qdgrasp/Grasp-v0
    from pipeline.util.atomic import write_json

    loaded = (checkpoint if isinstance(checkpoint, LoadedPolicy)
              else load_policy(Path(checkpoint), options.device))
    path, policy, pre, post, config = (loaded.path, loaded.policy, loaded.pre, loaded.post,
                                       loaded.config)
    cameras, size = policy_cameras(config)
    env = gym.make(pipeline.env.ENV_ID, robot=robot, manifest=manifest, cameras=cameras,
                   image_size=size or 128, pose_region=options.region).unwrapped
    seen = (training_poses(dataset, manifest["name"]) if dataset is not None
            else np.zeros((0, 3)))
    episodes, recorded = [], []
    try:
        block, driver = _checked_layout(loaded, env, robot, cameras, size, log)  # before a step
        for i in range(options.episodes):
            outcome = rollout(env, policy, pre, post, options.seed + i, driver)
            outcome["nearest_training_pose"] = nearest(outcome["pose"], seen)
            episodes.append(outcome)
            log(f"policy-eval: episode {i + 1}/{options.episodes} "
                f"{'success' if outcome['success'] else 'failure'} after {outcome['steps']} steps")
            if i < options.record:
                recorded.append((i, outcome, env.trajectory()))
        out.mkdir(parents=True, exist_ok=True)
        if recorded:
            _write_rollouts(out / MCAP_NAME, env, recorded)
    finally:
        env.close()
    k, n = sum(e["success"] for e in episodes), len(episodes)
    report = {"policy": str(path), "policy_type": config.type, "robot": robot,
              "object": manifest["name"], "episodes": n, "successes": k,
              "success_rate": k / n if n else None, "success_ci95": list(wilson_interval(k, n)),
              "region": vars(options.region), "seeds": [options.seed, options.seed + n - 1],
              "cameras": cameras, "mcap": MCAP_NAME if recorded else None,
              "layout": ({"robot_type": block.robot_type, "fps": block.fps}
                         if block is not None else "qd-grasp"),
              "per_episode": episodes}
    if episodes:
        from pipeline.card.plots import pose_distribution

        outcomes = [{"dx": e["pose"][0], "dy": e["pose"][1], "dyaw": e["pose"][2],
                     "rate": float(e["success"])} for e in episodes]
        pose_distribution({"per_pose": outcomes, "region": vars(options.region)},
                          out / POSES_NAME, colour="policy success (1) or failure (0)")
    write_json(out / REPORT_NAME, report)  # last: a report means the evaluation is complete
    return report


def _checked_layout(loaded: LoadedPolicy, env, robot: str, cameras: list[str],
                    size: int | None, log: Callable[[str], None]):
    """(the robot's LeRobot block, its driver) when the policy was trained in that layout,
    else (None, None); its features checked against the layout it is driven in.

    Raises:
        UserError: an input or action shape that differs.
    """
    from pipeline.env.grasp import CONTROL_HZ

    block = trained_layout(loaded, env.world.robot.config)
    if block is None:
        check_features(loaded, env.observation_space, env.action_space, robot)
        return None, None
    driver = layout_driver(env.world.robot, block, CONTROL_HZ)
    check_features(loaded, *driver.spaces(cameras, size), robot)
    gripper = "0-100" if block.gripper_scale == "percent" else "as its joint"
    log(f"policy-eval: in {robot}'s own LeRobot layout ({block.robot_type}, {block.arm_unit}, "
        f"gripper {gripper}, {block.fps} fps)")
    return block, driver


def _write_rollouts(path: Path, env, recorded: list) -> None:
    from pipeline.formats.episodes import trajectory_episode
    from pipeline.formats.mcap import write_mcap

    path.unlink(missing_ok=True)  # a rerun's log replaces the last one's
    episodes = [trajectory_episode(f"rollout_{i}", data,
                                   {"cell": -1, "fitness": float(outcome["success"])})
                for i, outcome, data in recorded]
    write_mcap(path, episodes, env.world, Path(env.manifest["urdf"]).with_name("visual.obj"))
