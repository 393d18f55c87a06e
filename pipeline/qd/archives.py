"""The paper's grid over the workspace and its per-cell rule, as pyribs ``GridArchive``s.

Per cell a success beats a failure and two successes compare fitness. With fitness in [0, 1],
the archive objective ``success + fitness`` encodes exactly that rule; pyribs replaces an elite
only on a strictly larger objective, so a later failure never evicts an earlier one.
"""

from __future__ import annotations

import numpy as np
from ribs.archives import GridArchive

from pipeline.sim.robot_config import RobotConfig

GRID_DIMS = (24, 25, 25)  #: 1 cm³-ish cells over the workspace box (paper §4.3.3)
EXTRA_FIELDS = {"success": ((), np.bool_), "fitness": ((), np.float64)}


def grid_archive(cfg: RobotConfig, seed: int | None = None, **options) -> GridArchive:
    """An empty 24 × 25 × 25 grid over the robot's workspace box.

    ``options`` go to ``GridArchive``, e.g. ``learning_rate`` and ``threshold_min`` for the
    CMA-MAE family's soft thresholds.
    """
    ranges = list(zip(cfg.workspace.low.tolist(), cfg.workspace.high.tolist(), strict=True))
    return GridArchive(solution_dim=cfg.genome_size, dims=list(GRID_DIMS), ranges=ranges,
                       seed=seed, extra_fields=EXTRA_FIELDS, **options)


def archive_objective(success: np.ndarray, fitness: np.ndarray) -> np.ndarray:
    """The per-cell objective ``success + fitness`` (see the module doc)."""
    return np.asarray(success, dtype=float) + np.asarray(fitness, dtype=float)


def n_cells(archive: GridArchive) -> int:
    """How many cells ``archive``'s grid has (filled or not)."""
    return int(np.prod(archive.dims))


def success_elites(archive: GridArchive) -> dict:
    """The elites of A_s: cells of ``archive`` that hold a success."""
    data = archive.data()
    keep = np.asarray(data["success"], dtype=bool)
    return {key: np.asarray(value)[keep] for key, value in data.items()}
