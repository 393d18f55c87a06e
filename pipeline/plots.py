"""Dataset-card plots (PNG): coverage curves, A_s heatmap, touch points, trajectories."""

from __future__ import annotations

from pathlib import Path

import h5py
import matplotlib
import numpy as np
import pandas as pd

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402

from pipeline.atomic import write_bytes  # noqa: E402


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
