"""The picture of ``python -m pipeline robot-check``: the robot at rest over the table, and its
open hand up close, rendered with pybullet's TinyRenderer (CPU, no display).

Why: a base on the wrong side of the table, a workspace box that misses the object, a hand
mounted backwards or fingers that are not where the ``grasp:`` block says are seen at a glance
and hard to read from numbers. The first view frames the base, the arm, the hand, the object
position (a red sphere on the table) and the workspace box (green lines, drawn over the image
from the camera's own matrices); the second looks at the grasp centre (a red cross) across the
closing axis, so the fingers' gap is in the image plane.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from pipeline.sim.bullet import pb
from pipeline.sim.reach_grid import approach_axis, grasp_centre

SIZE = 480  #: pixels, each view
FOV = 50.0  #: degrees
HAND_DISTANCE = 0.45  #: m from the grasp centre to the close-up's camera
RED, GREEN, WHITE = (220, 30, 30), (40, 200, 60), (255, 255, 255)


def _matrices(eye: np.ndarray, target: np.ndarray, up: np.ndarray, far: float,
              client: int) -> tuple[list, list, np.ndarray]:
    """(view, projection, the 4×4 product mapping world points to clip space)."""
    view = pb.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist(), physicsClientId=client)
    projection = pb.computeProjectionMatrixFOV(FOV, 1.0, 0.02, far, physicsClientId=client)
    # pybullet's matrices are column-major, OpenGL's layout.
    to_clip = np.array(projection).reshape(4, 4).T @ np.array(view).reshape(4, 4).T
    return view, projection, to_clip


def project(to_clip: np.ndarray, points: np.ndarray) -> list[tuple[float, float] | None]:
    """Pixel (column, row) of each world point, None for a point behind the camera."""
    out = []
    for p in np.atleast_2d(points):
        clip = to_clip @ np.append(p, 1.0)
        if clip[3] <= 1e-9:
            out.append(None)
            continue
        x, y = clip[0] / clip[3], clip[1] / clip[3]
        out.append(((x + 1.0) * 0.5 * SIZE, (1.0 - y) * 0.5 * SIZE))
    return out


def _shoot(client: int, view: list, projection: list) -> np.ndarray:
    rgba = pb.getCameraImage(SIZE, SIZE, view, projection, renderer=pb.ER_TINY_RENDERER,
                             physicsClientId=client)[2]
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (SIZE, SIZE, 4))[:, :, :3].copy()


def _box_edges(low: np.ndarray, high: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    corners = [np.array([(low, high)[i >> k & 1][k] for k in range(3)]) for i in range(8)]
    return [(corners[i], corners[i | 1 << k]) for i in range(8) for k in range(3)
            if not i >> k & 1]


def _caption(draw, text: str) -> None:
    draw.rectangle([0, 0, SIZE, 18], fill=(0, 0, 0))
    draw.text((6, 4), text, fill=WHITE)


def _clearest(client: int, centre: np.ndarray, directions: list[np.ndarray]) -> np.ndarray:
    """The direction from ``centre`` whose camera sees it with the least in between: of rays
    from each candidate eye to the centre, the one whose first hit is nearest the centre.
    (An eye behind an arm link renders that link; TinyRenderer also fails with the eye inside
    a mesh.)"""
    eyes = [(centre + HAND_DISTANCE * d).tolist() for d in directions]
    hits = pb.rayTestBatch(eyes, [centre.tolist()] * len(eyes), physicsClientId=client)
    clear = [1.0 if h[0] < 0 else h[2] for h in hits]
    return directions[int(np.argmax(clear))]


def _ik_pose(bench) -> tuple[np.ndarray, np.ndarray]:
    robot, c = bench.robot, bench.client
    state = pb.getLinkState(robot.body, robot.ik_link, computeForwardKinematics=True,
                            physicsClientId=c)
    return np.array(state[4]), np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)


def _overview(bench, marker: np.ndarray) -> np.ndarray:
    """Base, arm, hand, object position and workspace box, from in front and to the side."""
    from PIL import Image, ImageDraw

    cfg, c, body = bench.robot_config, bench.client, bench.robot.body
    ws = cfg.workspace
    links = range(-1, pb.getNumJoints(body, physicsClientId=c))
    robot = [corner for link in links for corner in pb.getAABB(body, link, physicsClientId=c)]
    points = np.array([*robot, marker, *[e for edge in _box_edges(ws.low, ws.high) for e in edge]])
    target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    radius = max(np.linalg.norm(points - target, axis=1).max(), 0.3)
    distance = 1.15 * radius / np.tan(np.radians(FOV / 2))
    towards = marker[:2] - np.asarray(cfg.base_position[:2])
    heading = np.arctan2(towards[1], towards[0]) if np.linalg.norm(towards) > 1e-6 else 0.0
    side, pitch = heading + np.radians(40.0), np.radians(30.0)
    eye = target + distance * np.array([np.cos(side) * np.cos(pitch),
                                        np.sin(side) * np.cos(pitch), np.sin(pitch)])
    view, projection, to_clip = _matrices(eye, target, np.array([0.0, 0.0, 1.0]),
                                          distance + 2 * radius + 1.0, c)
    image = Image.fromarray(_shoot(c, view, projection))
    draw = ImageDraw.Draw(image)
    for a, b in _box_edges(ws.low, ws.high):
        ends = project(to_clip, np.array([a, b]))
        if None not in ends:
            draw.line([ends[0], ends[1]], fill=GREEN, width=2)
    centre = project(to_clip, marker)[0]
    if centre is not None:
        draw.ellipse([centre[0] - 7, centre[1] - 7, centre[0] + 7, centre[1] + 7], outline=RED,
                     width=2)
    _caption(draw, f"{cfg.name}  |  at rest  |  red: object position  |  green: workspace box")
    return np.asarray(image)


def _hand(bench) -> np.ndarray:
    """The open hand at its grasp centre, seen across its closing axis."""
    from PIL import Image, ImageDraw

    cfg, c = bench.robot_config, bench.client
    position, rotation = _ik_pose(bench)
    centre = position + rotation @ grasp_centre(cfg)
    approach = rotation @ approach_axis(cfg)
    across = (np.cross(approach, rotation @ np.asarray(cfg.grasp.closing_axis, float))
              if cfg.grasp is not None else np.cross(approach, [0.0, 0.0, 1.0]))
    if np.linalg.norm(across) < 1e-6:  # no closing axis, approach vertical: any side
        across = np.array([1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    lifted = [across + 0.6 * np.array([0.0, 0.0, 1.0]), -across + 0.6 * np.array([0.0, 0.0, 1.0])]
    across = _clearest(c, centre, [across, -across, *(d / np.linalg.norm(d) for d in lifted)])
    up = np.array([0.0, 0.0, 1.0]) if abs(across[2]) < 0.9 else approach
    view, projection, to_clip = _matrices(centre + HAND_DISTANCE * across, centre, up, 3.0, c)
    image = Image.fromarray(_shoot(c, view, projection))
    draw = ImageDraw.Draw(image)
    point = project(to_clip, centre)[0]
    if point is not None:
        u, v = point
        draw.line([(u - 8, v), (u + 8, v)], fill=RED, width=2)
        draw.line([(u, v - 8), (u, v + 8)], fill=RED, width=2)
    _caption(draw, "hand open  |  red cross: grasp centre")
    return np.asarray(image)


def render_views(bench) -> np.ndarray:
    """(SIZE, 2·SIZE, 3) uint8: the overview beside the hand's close-up, the robot at its rest
    pose (arm initial, hand open). Adds a visual-only marker to ``bench``'s scene: call it
    after the physics measurements."""
    from pipeline.sim.robots import reset_robot_state

    cfg, c = bench.robot_config, bench.client
    reset_robot_state(bench.robot, c)
    marker = np.array([*cfg.object_position, cfg.table_top_z + 0.015])
    sphere = pb.createVisualShape(pb.GEOM_SPHERE, radius=0.015, rgbaColor=[0.86, 0.12, 0.12, 1],
                                  physicsClientId=c)
    pb.createMultiBody(0, -1, sphere, marker.tolist(), physicsClientId=c)
    return np.concatenate([_overview(bench, marker), _hand(bench)], axis=1)


def write_png(path: Path, image: np.ndarray) -> None:
    """``image`` as a PNG at ``path``, atomically."""
    from PIL import Image

    from pipeline.util.atomic import write_bytes

    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    write_bytes(Path(path), buffer.getvalue())
