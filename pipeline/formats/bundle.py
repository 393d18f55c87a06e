"""All dataset formats from one replay artifact: robomimic HDF5, MCAP, LeRobot.

One freshly reset scene gives the initial observation (frame 0 of every episode) and the joint
limits that normalise the robomimic actions, then renders the card's grasp gallery and writes
the self-contained ``scene/`` folder; one progress bar covers the three writers. A large
export writes its LeRobot copy in a second process meanwhile, from a scene of its own
(``SIDE_FROM``): the two halves cost about the same, so the export takes about half the time.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from pipeline.core.runner import config_hash
from pipeline.formats.episodes import (
    Episode,
    grasp_order,
    initial_observation,
    read_replay,
    replay_cameras,
)
from pipeline.formats.hdf5 import action_limits, env_args, write_robomimic
from pipeline.formats.lerobot import OBSERVATIONS, features, write_lerobot
from pipeline.formats.mcap import write_mcap
from pipeline.formats.quiet import quiet_third_party
from pipeline.formats.robot_layout import joint_map, write_robot_layout
from pipeline.formats.scene_folder import SCENE_DIR, write_scene
from pipeline.util.disk import writing
from pipeline.util.progress import progress
from pipeline.util.side_process import SideProcess

HDF5_NAME, MCAP_NAME, LEROBOT_NAME = "grasps_robomimic.hdf5", "grasps.mcap", "lerobot"
DECOMPOSITION_PNG = "decomposition.png"
#: Exports of at least this many grasps write the LeRobot copy in a second process beside
#: robomimic, MCAP and the pictures (420 drill episodes: 38 CPU-s against 54). A smaller one
#: does not pay for the process's start (importing lerobot, building a scene: about 4 s).
SIDE_FROM = 50
#: Raise it whenever what export writes changes in a way the LeRobot feature table does not
#: show (a value's meaning or units, a recorded key, a file's encoding), so that a dataset an
#: older version exported is written again rather than reused as up to date. 2: the environment
#: state gained the object's size.
LAYOUT_VERSION = 2


def layout_sha256() -> str:
    """The layout this code exports, as the export stage's settings record it: a dataset
    written in another layout is stale, like one written from other grasps."""
    return config_hash({"version": LAYOUT_VERSION, "observations": OBSERVATIONS,
                        "features": features(["joint"], arm_joints=1)})


@dataclass(frozen=True)
class Source:
    """Where the episodes come from and which of them to export."""

    grasps: Path  #: the replay stage's ``grasps.h5``
    robot: str
    manifest: dict  #: the ingested object's manifest
    clean_only: bool = False
    valid_fraction: float = 0.1
    seed: int = 0


def _ticking(episodes: Iterable[Episode], tick: Callable[[], object]) -> Iterator[Episode]:
    for episode in episodes:
        yield episode
        tick()


@contextlib.contextmanager
def _scene(source: Source) -> Iterator[tuple]:
    """(robot config, freshly reset world, its initial observation, cameras, image size)."""
    from pipeline.objects.assets import asset_from_manifest
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    cameras, image_size = replay_cameras(source.grasps)
    cfg = load_robot_config(source.robot)
    with World(cfg, asset_from_manifest(source.manifest)) as world, quiet_third_party():
        yield cfg, world, initial_observation(world, cameras, image_size), cameras, image_size


def _episodes(source: Source, initial: dict, tick: Callable[[], object]) -> Iterator[Episode]:
    return _ticking(read_replay(source.grasps, initial, clean_only=source.clean_only,
                                valid_fraction=source.valid_fraction, seed=source.seed), tick)


def _lerobot_copy(folder: Path, source: Source, repo_id: str,
                  tick: Callable[[], object]) -> dict | None:
    """The LeRobot copy, from a scene of its own (in the side process, or here)."""
    with _scene(source) as (cfg, world, initial, cameras, image_size):
        name = source.manifest["name"]
        # LeRobot's writers (pyarrow, PIL) name no file when the disk refuses a write.
        with writing(folder / LEROBOT_NAME):
            return _write_lerobot(folder / LEROBOT_NAME, _episodes(source, initial, tick),
                                  world, repo_id=repo_id, robot_type=cfg.name,
                                  task=f"grasp the {name.replace('_', ' ')} and lift it",
                                  cameras=cameras, image_size=image_size)


def side_by_default(n: int) -> bool:
    """Whether an export of ``n`` grasps writes its LeRobot copy in a second process: from
    ``SIDE_FROM`` grasps on two cores or more, and never inside a daemonic process (a
    multiprocessing pool's worker), which may not start one."""
    return n >= SIDE_FROM and (os.cpu_count() or 1) > 1 and not mp.current_process().daemon


def write_formats(folder: Path, source: Source, env_kwargs: dict,
                  side: bool | None = None) -> dict:
    """Write the three formats into ``folder``; returns what the card and the info file say.

    ``env_kwargs`` are the scene settings recorded in the HDF5 ``env_args``. ``side``: write
    the LeRobot copy in a second process while this one writes the rest (None: for exports of
    ``SIDE_FROM`` grasps or more, on a machine with two cores or more).
    """
    from pipeline.sim.bullet import pb

    order = grasp_order(source.grasps, source.clean_only, source.valid_fraction, source.seed)
    n = len(order)
    name = source.manifest["name"]
    if side is None:
        side = side_by_default(n)
    with (_scene(source) as (cfg, world, initial, cameras, image_size),
          progress(total=3 * n, unit="episode", desc="export", dynamic_ncols=True) as bar,
          contextlib.ExitStack() as stack):
        # The YAML's name, not --robot: that may be a path (a user's robot), no repo id or env id.
        repo_id = f"qd-grasp/{cfg.name}_{name}"
        lerobot = (stack.enter_context(SideProcess(_lerobot_copy, folder, source, repo_id))
                   if side else None)

        def tick() -> None:
            bar.update(1 + (lerobot.ticks() if lerobot else 0))

        demos = write_robomimic(folder / HDF5_NAME, _episodes(source, initial, tick),
                                env_args(cfg.name, name,
                                         {**env_kwargs, "scene": f"{SCENE_DIR}/scene.json"}),
                                action_limits(world))
        messages = write_mcap(folder / MCAP_NAME, _episodes(source, initial, tick), world,
                              Path(source.manifest["urdf"]).with_name("visual.obj"))
        robot, c = world.robot, world.client
        ee_link = pb.getJointInfo(robot.body, robot.ik_link, physicsClientId=c)[12].decode()
        if lerobot is None:
            layout = _lerobot_copy(folder, source, repo_id, lambda: bar.update(1))
        pictures = _pictures(folder, world, source, [name for name, _ in order])
        with writing(folder / SCENE_DIR):
            write_scene(folder, world, source.manifest)
        if lerobot is not None:
            layout = lerobot.result(bar.update)
    return {"demos": demos, "valid_demos": sum(part == "valid" for _, part in order),
            "mcap_messages": messages, "cameras": cameras, "lerobot_repo_id": repo_id,
            "ee_link": ee_link, "arm_joints": len(robot.arm_joints), "pictures": pictures,
            "scene": SCENE_DIR,
            # Keys dataset_info.json (and so the card) gains: only where the layout is not ours.
            **({"layout_info": {"lerobot_layout": layout}} if layout else {})}


def _write_lerobot(root: Path, episodes: Iterable[Episode], world, *, repo_id: str,
                   robot_type: str, task: str, cameras: list[str],
                   image_size: int | None) -> dict | None:
    """The LeRobot dataset: the robot's own layout where its YAML has a ``lerobot:`` block
    (returns what the card says of it), ours otherwise (returns None)."""
    from pipeline.sim.bullet import pb
    from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL

    robot, c = world.robot, world.client
    control_fps = round(SIM_HZ / SIM_STEPS_PER_CONTROL)
    block = robot.config.lerobot
    if block is None:
        joint_names = [pb.getJointInfo(robot.body, j, physicsClientId=c)[1].decode()
                       for j in robot.movable_joints]
        write_lerobot(root, episodes, repo_id=repo_id, fps=control_fps, robot_type=robot_type,
                      task=task, joint_names=joint_names, arm_joints=len(robot.arm_joints),
                      cameras=cameras, image_size=image_size)
        return None
    write_robot_layout(root, episodes, repo_id=repo_id, task=task, block=block,
                       joints=joint_map(robot, block), source_fps=control_fps,
                       cameras=cameras, image_size=image_size)
    return {"robot_type": block.robot_type, "fps": block.fps,
            "names": [*block.arm_features, block.gripper_feature], "arm_unit": block.arm_unit,
            "gripper_scale": block.gripper_scale, "control_fps": control_fps}


def _pictures(folder: Path, world, source: Source, names: list[str]) -> list[str]:
    """The card's pictures of the scene: grasp gallery and the object's decomposition."""
    from pipeline.card import plots
    from pipeline.card.gallery import write_gallery

    urdf = Path(source.manifest["urdf"])
    plots.decomposition(urdf.with_name("visual.obj"), urdf.with_name("collision.obj"),
                        folder / DECOMPOSITION_PNG)
    return [*write_gallery(folder, world, source.grasps, names), DECOMPOSITION_PNG]
