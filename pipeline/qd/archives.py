"""The paper's grid over the workspace and its per-cell rule, as pyribs ``GridArchive``s.

Per cell a success beats a failure and two successes compare fitness. With fitness in [0, 1],
the archive objective ``success + fitness`` encodes exactly that rule; pyribs replaces an elite
only on a strictly larger objective, so a later failure never evicts an earlier one.
"""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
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


def archive_csv(data: dict, genome_size: int, first: dict | None = None,
                sort: bool = True) -> str:
    """An archive's rows as CSV: ``first`` columns, cell, success, fitness, descriptor, genes
    (full precision, so a reader gets the very genomes back); sorted by cell unless not
    ``sort``."""
    frame = pd.DataFrame({**(first or {}), "cell": data["index"], "success": data["success"],
                          "fitness": data["fitness"]})
    for k, name in enumerate("xyz"):
        frame[f"descriptor_{name}"] = data["measures"][:, k]
    for k in range(genome_size):
        frame[f"gene_{k}"] = data["solution"][:, k]
    buffer = io.StringIO()
    (frame.sort_values("cell") if sort else frame).to_csv(buffer, index=False,
                                                          float_format="%.17g")
    return buffer.getvalue()


def successes_csv(tracker, genome_size: int) -> str:
    """Every successful evaluation in the order found, with its cell (not only the elites)."""
    found = tracker.found_arrays()
    cells = (tracker.outcome.index_of(found["descriptors"]) if len(found["at"])
             else np.zeros(0, np.int64))
    data = {"index": cells, "success": np.ones(len(cells), bool), "fitness": found["fitness"],
            "measures": found["descriptors"], "solution": found["genomes"]}
    return archive_csv(data, genome_size, first={"evaluation": found["at"]}, sort=False)
