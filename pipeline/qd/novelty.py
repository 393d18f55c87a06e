"""Novelty in the behaviour (touch-point) space; the novelty archive is pyribs'
``ProximityArchive``.

Novelty is the mean distance to the k nearest neighbours (k = 15, paper §4.3.3) among the
archive and the current pool, the individual itself excluded (Lehman & Stanley). NS-family
methods keep an unbounded archive and add a fixed number of children to it per generation
(paper: 40; which ones is the method's choice, see ``population``), so the archive's own novelty
threshold is 0 (every offered point is stored). pyribs' ``compute_novelty`` measures against the
archive alone, so an archived survivor would count itself as a neighbour at distance 0; hence
``pool_novelty`` below, on the archive's stored measures.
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


def novelty_archive(solution_dim: int, k_neighbors: int = K_NEIGHBOURS,
                    seed: int | None = None) -> ProximityArchive:
    """An empty unbounded archive that stores every point it is offered."""
    return ProximityArchive(solution_dim=solution_dim, measure_dim=3, k_neighbors=k_neighbors,
                            novelty_threshold=0.0, seed=seed)


def pool_novelty(points: np.ndarray, archived: np.ndarray, archive: ProximityArchive,
                 k: int = K_NEIGHBOURS, *, objective: np.ndarray | None = None,
                 local_k: int = 0):
    """Novelty of each pool row against archive ∪ pool, itself excluded.

    Args:
        points: (n, 3) behaviours of the pool (parents and children).
        archived: (n,) rows already in ``archive``: their archived copy stands for them, so
            no one is counted twice.
        archive: the novelty archive (its ``objective`` field feeds local competition).
        k: neighbours for novelty.
        objective: when given, also return NSLC's local competition: how many of the
            ``local_k`` nearest neighbours have a lower objective.
    """
    points = np.asarray(points, dtype=float)
    archived = np.asarray(archived, dtype=bool)
    stored = archive.data(["measures", "objective"])
    reference = np.concatenate([stored["measures"].reshape(-1, 3), points[~archived]])
    available = len(reference) - 1  # neighbours besides the row itself
    if available <= 0 or len(points) == 0:
        zeros = np.zeros(len(points))
        return zeros if objective is None else (zeros, zeros.astype(int))
    wanted = min(max(k, local_k), available)
    distances, neighbours = KDTree(reference).query(points, k=wanted + 1)
    distances, neighbours = distances[:, 1:], neighbours[:, 1:]  # the first is the row itself
    novelty = distances[:, : min(k, available)].mean(axis=1)
    if objective is None:
        return novelty
    objective = np.asarray(objective, dtype=float)
    reference_objective = np.concatenate([stored["objective"], objective[~archived]])
    nearest = neighbours[:, : min(local_k, available)]
    local = np.sum(reference_objective[nearest] < objective[:, None], axis=1)
    return novelty, local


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


def novelty_against(points: np.ndarray, reference: np.ndarray,
                    k: int = K_NEIGHBOURS) -> np.ndarray:
    """Mean distance of each point to its ``k`` nearest rows of ``reference`` (a point that is
    itself in ``reference`` counts its own copy, as SERENE's novelty does)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    reference = np.asarray(reference, dtype=float).reshape(-1, 3)
    if len(reference) == 0 or len(points) == 0:
        return np.zeros(len(points))
    k = min(k, len(reference))
    distances, _ = KDTree(reference).query(points, k=k)
    return np.asarray(distances, dtype=float).reshape(len(points), k).mean(axis=1)
