"""The card's grasp gallery: the best grasps at the moment of the lift, and an animation.

Images come from pybullet's TinyRenderer (as the replay's cameras, ``pipeline.sim.cameras``)
through one fixed camera: the scene is posed from the recorded joint positions and object pose
of each control step (no physics runs), so a picture shows exactly what the demo recorded.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import h5py
import numpy as np

from pipeline.util.atomic import write_bytes

GALLERY_PNG, GALLERY_GIF = "gallery.png", "gallery.gif"
LIFT_HEIGHT = 0.02  #: m above the resting height: the moment of the lift (as MCAP's event)
#: The fixed gallery camera: looks at a point ``lift`` m above the object's resting position.
CAMERA = {"distance": 0.6, "yaw": 135.0, "pitch": -15.0, "fov": 50.0, "lift": 0.12}


def _pose(world, joints: np.ndarray, obj: np.ndarray) -> None:
    from pipeline.sim.bullet import pb

    robot, c = world.robot, world.client
    for j, q in zip(robot.movable_joints, joints, strict=True):
        pb.resetJointState(robot.body, j, float(q), physicsClientId=c)
    pb.resetBasePositionAndOrientation(world.object, obj[:3].tolist(), obj[3:].tolist(),
                                       physicsClientId=c)


def lift_step(object_pose: np.ndarray, gripper_closed: np.ndarray, rest_z: float) -> int:
    """First step with the gripper closed and the object lifted (else the last step)."""
    lifted = (gripper_closed.reshape(-1) > 0.5) & (object_pose[:, 2] > rest_z + LIFT_HEIGHT)
    return int(np.argmax(lifted)) if lifted.any() else len(object_pose) - 1


def varied_grasps(grasps_h5: Path, count: int, among: list[str] | None = None) -> list[str]:
    """Names of ``count`` grasps (of ``among``, default all) that show the variety found: the
    fittest of each success cell, spread over the behaviour space (farthest-point order of
    their descriptors from the fittest grasp), then the fittest of the rest if there are fewer
    cells than ``count``. The 16 fittest alone showed one cell in 5 tiles of the drill's card.
    Ties go by name: the same file gives the same gallery."""
    with h5py.File(grasps_h5, "r") as h5:
        names = list(h5) if among is None else among
        attrs = {n: (float(h5[n].attrs["fitness"]), int(h5[n].attrs["cell"]),
                     np.asarray(h5[n].attrs["descriptor"], float)) for n in names}
    fittest = sorted(attrs, key=lambda n: (-attrs[n][0], n))
    per_cell: dict[int, str] = {}
    for name in fittest:
        per_cell.setdefault(attrs[name][1], name)
    heads = list(per_cell.values())  # fittest first
    chosen = heads[:1]
    if heads:
        points = np.stack([attrs[n][2] for n in heads])
        nearest = np.linalg.norm(points - points[0], axis=1)
        while len(chosen) < min(count, len(heads)):
            k = int(np.argmax(nearest))  # the first of equals: the fitter, by name
            chosen.append(heads[k])
            nearest = np.minimum(nearest, np.linalg.norm(points - points[k], axis=1))
    rest = [n for n in fittest if n not in set(chosen)]
    return (chosen + rest)[:count]


def render(world, size: int) -> np.ndarray:
    """RGB (size × size × 3) from the gallery's fixed camera: three-quarter view of the object's
    resting place from the front, framed for the lift (the replay's ``front`` camera crops it)."""
    from pipeline.sim.bullet import pb

    c = world.client
    target = (world.object_rest_position + [0.0, 0.0, CAMERA["lift"]]).tolist()
    view = pb.computeViewMatrixFromYawPitchRoll(target, CAMERA["distance"], CAMERA["yaw"],
                                                CAMERA["pitch"], 0, 2, physicsClientId=c)
    projection = pb.computeProjectionMatrixFOV(CAMERA["fov"], 1.0, 0.05, 4.0, physicsClientId=c)
    rgba = pb.getCameraImage(size, size, view, projection, renderer=pb.ER_TINY_RENDERER,
                             physicsClientId=c)[2]
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (size, size, 4))[:, :, :3]


def _render(world, group: h5py.Group, step: int, size: int) -> np.ndarray:
    _pose(world, group["joint_positions"][step], group["object_pose"][step])
    return render(world, size)


def _tile(images: list[np.ndarray], columns: int) -> np.ndarray:
    rows = math.ceil(len(images) / columns)
    h, w, _ = images[0].shape
    sheet = np.full((rows * h, columns * w, 3), 255, dtype=np.uint8)
    for k, image in enumerate(images):
        r, c = divmod(k, columns)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = image
    return sheet


def _labelled(image: np.ndarray, text: str):
    from PIL import Image, ImageDraw

    picture = Image.fromarray(image)
    ImageDraw.Draw(picture).text((3, 2), text, fill=(0, 0, 0))
    return np.asarray(picture)


def write_gallery(folder: Path, world, grasps_h5: Path, among: list[str] | None = None, *,
                  best: int = 16, animated: int = 4, size: int = 160, gif_size: int = 128,
                  every: int = 4) -> list[str]:
    """``gallery.png`` (``best`` grasps of ``among`` at their lift, tiled: ``varied_grasps``,
    one per cell, spread over the behaviour space) and ``gallery.gif`` (the first
    ``animated`` of them side by side, every ``every``-th control step);
    returns the names of the files written (none without grasps)."""
    from PIL import Image

    from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL

    names = varied_grasps(grasps_h5, best, among)
    if not names:
        return []
    world.reset()
    rest_z = float(world.object_rest_position[2])
    with h5py.File(grasps_h5, "r") as h5:
        stills = []
        for name in names:
            group = h5[name]
            step = lift_step(group["object_pose"][:], group["gripper_closed"][:], rest_z)
            label = f"cell {group.attrs['cell']}  fitness {group.attrs['fitness']:.2f}"
            stills.append(_labelled(_render(world, group, step, size), label))
        groups = [h5[name] for name in names[:animated]]
        length = max(len(g["joint_positions"]) for g in groups)
        frames = [_tile([_render(world, g, min(t, len(g["joint_positions"]) - 1), gif_size)
                         for g in groups], columns=min(2, len(groups)))
                  for t in range(0, length, every)]
    columns = min(4, len(stills))
    buffer = io.BytesIO()
    Image.fromarray(_tile(stills, columns)).save(buffer, format="png")
    write_bytes(folder / GALLERY_PNG, buffer.getvalue())
    buffer = io.BytesIO()
    first, *rest = [Image.fromarray(f) for f in frames]
    first.save(buffer, format="gif", save_all=True, append_images=rest, loop=0,
               duration=round(1000 * every * SIM_STEPS_PER_CONTROL / SIM_HZ))
    write_bytes(folder / GALLERY_GIF, buffer.getvalue())
    return [GALLERY_PNG, GALLERY_GIF]
