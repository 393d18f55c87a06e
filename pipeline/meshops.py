"""Geometry that stays bounded on huge meshes: convexity from the shape, capped hulls,
simplification by vertex clustering.

Convexity is decided from the geometry, never from the tessellation: trimesh's ``is_convex``
is a local test (every pair of adjacent faces bends outwards, within a tolerance), and a fine
enough mesh of a torus passes it (2M faces: its hole became one 501,000-vertex hull). A mesh is
convex here when it is a closed surface of genus 0 (watertight, Euler number 2) that fills its
convex hull (volume ratio ≥ ``CONVEX_VOLUME_RATIO``).
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

CONVEX_VOLUME_RATIO = 0.999  #: mesh volume / hull volume from which a closed mesh is convex
HULL_SAMPLE = 200_000  #: vertices the hull is computed from at most (qhull's time grows fast)


def _sample(points: np.ndarray) -> np.ndarray:
    """At most ``HULL_SAMPLE`` evenly strided rows of ``points`` (a subset's hull lies inside
    the full one)."""
    points = np.asarray(points, dtype=float)
    if len(points) > HULL_SAMPLE:
        points = points[:: int(np.ceil(len(points) / HULL_SAMPLE))]
    return points


def hull_volume(mesh: trimesh.Trimesh) -> float:
    """Volume of the convex hull of the mesh's vertices (of at most ``HULL_SAMPLE`` of them);
    0 for a flat or degenerate point set."""
    try:
        return float(ConvexHull(_sample(mesh.vertices)).volume)
    except (QhullError, ValueError):
        return 0.0


def is_convex_solid(mesh: trimesh.Trimesh) -> bool:
    """Whether ``mesh`` is a closed genus-0 surface that fills its convex hull (module doc)."""
    if not mesh.is_watertight or mesh.euler_number != 2:
        return False
    hull = hull_volume(mesh)
    return hull > 0 and abs(float(mesh.volume)) >= CONVEX_VOLUME_RATIO * hull


def capped_hull(points: np.ndarray, max_vertices: int) -> trimesh.Trimesh:
    """The convex hull of ``points`` (of at most ``HULL_SAMPLE`` of them) with at most
    ``max_vertices`` vertices: beyond that, the hull of ``max_vertices`` of its vertices chosen
    farthest first (deterministic).

    Raises:
        scipy.spatial.QhullError: flat or degenerate points.
    """
    points = np.asarray(points, dtype=float)
    if len(points) <= HULL_SAMPLE:
        hull = trimesh.convex.convex_hull(points)
        if len(hull.vertices) <= max_vertices:
            return hull
        vertices = np.asarray(hull.vertices)
    else:
        points = _sample(points)
        vertices = points[ConvexHull(points).vertices]
    chosen = [int(np.argmax(np.linalg.norm(vertices - vertices.mean(axis=0), axis=1)))]
    distance = np.linalg.norm(vertices - vertices[chosen[0]], axis=1)
    for _ in range(max_vertices - 1):
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(vertices - vertices[chosen[-1]], axis=1))
    return trimesh.convex.convex_hull(vertices[chosen])


def simplified(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """``mesh`` itself when it has at most ``max_faces`` faces, else a copy with at most that
    many, by vertex clustering on a uniform grid (linear time; the grid is made coarser until
    the faces fit). Shapes finer than a grid cell are lost, which V-HACD's own voxel grid (far
    coarser) would lose anyway; the result need not be watertight.
    """
    faces = np.asarray(mesh.faces)
    if len(faces) <= max_faces:
        return mesh
    vertices = np.asarray(mesh.vertices, dtype=float)
    # About two faces per occupied cell of the surface: a cell of sqrt(2 area / max_faces).
    cell = float(np.sqrt(2.0 * mesh.area / max_faces))
    while True:
        cells = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
        dims = cells.max(axis=0) + 1
        keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
        _, cluster = np.unique(keys, return_inverse=True)
        new_faces = cluster.reshape(-1)[faces]
        keep = ((new_faces[:, 0] != new_faces[:, 1]) & (new_faces[:, 1] != new_faces[:, 2])
                & (new_faces[:, 0] != new_faces[:, 2]))
        new_faces = new_faces[keep][_first_of_each(np.sort(new_faces[keep], axis=1))]
        if len(new_faces) <= max_faces:
            break
        cell *= np.sqrt(2.0)
    cluster = cluster.reshape(-1)
    counts = np.bincount(cluster)
    centres = np.stack([np.bincount(cluster, weights=vertices[:, k]) / counts
                        for k in range(3)], axis=1)
    return trimesh.Trimesh(centres, new_faces, process=True)


def _first_of_each(rows: np.ndarray) -> np.ndarray:
    """Indices of the first occurrence of each distinct row of ``rows`` (n, 3), in order."""
    order = np.lexsort(rows.T[::-1])
    ordered = rows[order]
    new = np.ones(len(rows), dtype=bool)
    new[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    # the first occurrence: lexsort is stable, so the smallest index leads each group
    return np.sort(order[new])
