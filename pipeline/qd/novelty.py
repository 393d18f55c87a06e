"""Novelty in the behaviour (touch-point) space, on pyribs' ``ProximityArchive``.

Novelty is the mean distance to the k nearest neighbours (k = 15, paper §4.3.3). NS-family
methods keep an unbounded novelty archive; the paper adds 40 randomly chosen offspring to it per
generation, so the archive's own novelty threshold is 0 (every offered point is stored) and
the choice of what to offer is the method's.
"""

from __future__ import annotations

import numpy as np
from ribs.archives import ProximityArchive
from scipy.spatial import KDTree

K_NEIGHBOURS = 15
#: Descriptor given to non-eligible evaluations by the methods that need one (paper §4.2:
#: "set to an arbitrary fixed value b = (0, 0, 0)"). It lies inside the workspace box.
SENTINEL = np.zeros(3)


def with_sentinel(descriptors: np.ndarray, eligible: np.ndarray) -> np.ndarray:
    """Descriptors with non-eligible rows replaced by ``SENTINEL``."""
    return np.where(np.asarray(eligible)[:, None], descriptors, SENTINEL)


def novelty_archive(solution_dim: int, k_neighbors: int = K_NEIGHBOURS, *,
                    local_competition: bool = False, seed: int | None = None
                    ) -> ProximityArchive:
    """An empty unbounded archive that stores every point it is offered."""
    return ProximityArchive(solution_dim=solution_dim, measure_dim=3, k_neighbors=k_neighbors,
                            novelty_threshold=0.0, local_competition=local_competition,
                            seed=seed)


def novelty_among(points: np.ndarray, k: int = K_NEIGHBOURS) -> np.ndarray:
    """Novelty of each point relative to the *other* points of the set (self excluded).

    Used for MAP-Elites variants that rank the archive's elites by novelty.
    """
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return np.zeros(len(points))
    k = min(k, len(points) - 1)
    distances, _ = KDTree(points).query(points, k=k + 1)
    return distances[:, 1:].mean(axis=1)
