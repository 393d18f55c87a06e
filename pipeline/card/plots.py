"""Dataset-card plots (PNG): coverage curves, A_s heatmap, touch points, trajectories."""

from __future__ import annotations

from pathlib import Path

import h5py
import matplotlib
import numpy as np
import pandas as pd

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402

from pipeline.util.atomic import write_bytes  # noqa: E402


def save_png(figure, path: Path) -> None:
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(figure)
    write_bytes(path, buffer.getvalue())


def coverage_curves(metrics: pd.DataFrame, path: Path) -> None:
    figure, axis = plt.subplots(figsize=(6, 3.5))
    axis.plot(metrics["evaluations"], metrics["cvg_outcome"], label="cvg(A_o)")
    axis.plot(metrics["evaluations"], metrics["cvg_success"], label="cvg(A_s)")
    axis.set_xlabel("evaluations")
    axis.set_ylabel("coverage (share of 15,000 cells)")
    axis.legend()
    axis.grid(alpha=0.3)
    save_png(figure, path)


def success_heatmap(success: pd.DataFrame, dims: tuple[int, int, int], path: Path) -> None:
    """Successful cells seen from above: how many z-cells of each (x, y) column hold a success."""
    counts = np.zeros(dims[:2])
    for cell in success["cell"].astype(int):
        x, y, _ = np.unravel_index(cell, dims)
        counts[x, y] += 1
    figure, axis = plt.subplots(figsize=(5, 4))
    image = axis.imshow(counts.T, origin="lower", cmap="viridis")
    axis.set_xlabel("x cell")
    axis.set_ylabel("y cell")
    axis.set_title(f"A_s: {len(success)} cells")
    figure.colorbar(image, ax=axis, label="successful z-cells")
    save_png(figure, path)


def touch_points(outcome: pd.DataFrame, path: Path) -> None:
    figure = plt.figure(figsize=(5.5, 4.5))
    axis = figure.add_subplot(projection="3d")
    xyz = [outcome[f"descriptor_{k}"].to_numpy(dtype=float) for k in "xyz"]
    points = axis.scatter(*xyz, c=outcome["fitness"].to_numpy(dtype=float), cmap="plasma", s=6,
                          vmin=0.0, vmax=1.0)
    axis.set_xlabel("x")
    axis.set_ylabel("y")
    axis.set_zlabel("z")
    axis.set_title("first-touch points (A_o), colour = fitness")
    figure.colorbar(points, ax=axis, shrink=0.7)
    save_png(figure, path)


def trajectories(grasps_h5: Path, path: Path, most: int = 8) -> None:
    figure = plt.figure(figsize=(5.5, 4.5))
    axis = figure.add_subplot(projection="3d")
    with h5py.File(grasps_h5, "r") as h5:
        for name in sorted(h5)[:most]:
            ee = np.asarray(h5[name]["ee_pose"])[:, :3]
            axis.plot(ee[:, 0], ee[:, 1], ee[:, 2], linewidth=1)
    axis.set_title("end-effector trajectories")
    save_png(figure, path)


def decomposition(visual_obj: Path, collision_obj: Path, path: Path,
                  most_faces: int = 30000) -> None:
    """The object's visual mesh beside its collision hulls (one colour per hull)."""
    import trimesh
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    mesh = trimesh.load(visual_obj, force="mesh")
    hulls = trimesh.load(collision_obj, force="mesh").split(only_watertight=False)
    figure = plt.figure(figsize=(8, 4))
    step = max(1, len(mesh.faces) // most_faces)  # every k-th face: enough to see the shape
    parts = [("visual mesh", [(mesh.vertices[mesh.faces[::step]], "tab:orange")]),
             (f"collision: {len(hulls)} convex hulls",
              [(h.vertices[h.faces], plt.cm.tab20(k % 20)) for k, h in enumerate(hulls)])]
    low, high = mesh.bounds
    for k, (title, polys) in enumerate(parts):
        axis = figure.add_subplot(1, 2, k + 1, projection="3d")
        for triangles, colour in polys:
            axis.add_collection3d(Poly3DCollection(triangles, facecolors=colour, alpha=0.9,
                                                   shade=True, edgecolor="none"))
        centre, half = (low + high) / 2, (high - low).max() / 2
        for setter, c in zip((axis.set_xlim, axis.set_ylim, axis.set_zlim), centre, strict=True):
            setter(c - half, c + half)
        axis.set_title(title)
        axis.set_axis_off()
    save_png(figure, path)


def pose_distribution(transfer: dict, path: Path,
                      colour: str = "transfer rate (share of grasps)") -> None:
    """The object poses of the pose-diverse demos, seen from above: each pose's offset from the
    resting position (arrow: its yaw), coloured by the share of grasps that transferred there
    (or by what ``colour`` names: a policy's success there, 1 or 0)."""
    poses = transfer["per_pose"]
    dx = np.array([p["dx"] for p in poses]) * 100
    dy = np.array([p["dy"] for p in poses]) * 100
    yaw = np.array([p["dyaw"] for p in poses])
    rate = np.array([np.nan if p["rate"] is None else p["rate"] for p in poses])
    figure, axis = plt.subplots(figsize=(5, 4.2))
    axis.quiver(dx, dy, np.cos(yaw), np.sin(yaw), color="0.6", width=0.004, scale=25)
    points = axis.scatter(dx, dy, c=rate, cmap="viridis", vmin=0, vmax=1, s=40, zorder=3)
    axis.scatter([0], [0], marker="+", color="k", s=80, label="resting pose")
    figure.colorbar(points, label=colour)
    region = transfer["region"]
    axis.add_patch(plt.Rectangle((region["dx"][0] * 100, region["dy"][0] * 100),
                                 (region["dx"][1] - region["dx"][0]) * 100,
                                 (region["dy"][1] - region["dy"][0]) * 100, fill=False,
                                 linestyle="--", color="0.4", label="pose region"))
    axis.set_xlabel("dx (cm)")
    axis.set_ylabel("dy (cm)")
    axis.set_aspect("equal", adjustable="datalim")
    axis.set_title(f"{len(poses)} object poses, yaw {region['dyaw'][0]:.2f}…"
                   f"{region['dyaw'][1]:.2f} rad (arrows)")
    axis.legend(loc="upper right", fontsize=8)
    save_png(figure, path)
