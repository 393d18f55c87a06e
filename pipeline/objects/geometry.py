"""Geometry that stays bounded on huge meshes: convexity from the shape, capped hulls,
simplification by vertex clustering, the separate bodies a mesh holds.

Convexity is decided from the geometry, never from the tessellation: trimesh's ``is_convex``
is a local test (every pair of adjacent faces bends outwards, within a tolerance), and a fine
enough mesh of a torus passes it (2M faces: its hole became one 501,000-vertex hull). A mesh is
convex here when it is a closed surface of genus 0 (watertight, Euler number 2) that fills its
convex hull (volume ratio ≥ ``CONVEX_VOLUME_RATIO``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

CONVEX_VOLUME_RATIO = 0.999  #: mesh volume / hull volume from which a closed mesh is convex
HULL_SAMPLE = 200_000  #: vertices the hull is computed from at most (qhull's time grows fast)
#: share of the pieces' hull volume from which a connected piece of a mesh is a body: a YCB
#: scan's stray fragments (a few triangles, no volume) are far below it
BODY_VOLUME_SHARE = 0.01
BODY_SAMPLE = 20_000  #: points a piece's hull is computed from at most, for its share
BODY_GAP = 1e-3  #: boxes closer than this share of the mesh's largest extent overlap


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
    return _points_hull_volume(mesh.vertices)


def _points_hull_volume(points: np.ndarray) -> float:
    try:
        return float(ConvexHull(_sample(points)).volume)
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


@dataclass(frozen=True)
class Body:
    """One of the separate bodies a mesh holds."""

    low: np.ndarray  #: corner of its bounding box, m
    high: np.ndarray  #: the opposite corner, m
    share: float  #: of the mesh's hull volume (the sum over its connected pieces)

    @property
    def extents(self) -> np.ndarray:
        return self.high - self.low


def _pieces(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """The vertex coordinates of each connected piece (triangles joined by shared vertices),
    in linear time (a graph of the vertices, not trimesh's face adjacency)."""
    faces = np.asarray(mesh.faces)
    count = len(mesh.vertices)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    graph = coo_matrix((np.ones(len(edges), dtype=np.int8), (edges[:, 0], edges[:, 1])),
                       shape=(count, count))
    labels = connected_components(graph, directed=False)[1]
    used = np.zeros(count, dtype=bool)
    used[faces.ravel()] = True
    vertices, labels = np.asarray(mesh.vertices, dtype=float)[used], labels[used]
    order = np.argsort(labels, kind="stable")
    return [vertices[group] for group in
            np.split(order, np.flatnonzero(np.diff(labels[order])) + 1)]


def _piece_hull_volume(points: np.ndarray) -> float:
    """A piece's hull volume from at most ``BODY_SAMPLE`` of its points: a share against
    ``BODY_VOLUME_SHARE`` needs no more."""
    step = int(np.ceil(len(points) / BODY_SAMPLE))
    return _points_hull_volume(points[::step])


def separate_bodies(mesh: trimesh.Trimesh) -> list[Body]:
    """The bodies of ``mesh`` that matter, largest first: its connected pieces whose convex
    hulls hold at least ``BODY_VOLUME_SHARE`` of the pieces' total, those whose bounding boxes
    overlap counted as one (a handle modelled as its own shell through a mug's wall is part of
    the mug). Bounded on huge meshes: a piece's hull is computed only while its box could
    still hold that share (a box holds its hull), from a sample of its points."""
    pieces = sorted(_pieces(mesh), key=lambda p: -float(np.prod(np.ptp(p, axis=0))))
    if len(pieces) == 1:
        return [Body(pieces[0].min(axis=0), pieces[0].max(axis=0), 1.0)]
    found, largest = [], 0.0
    for points in pieces:
        if np.prod(np.ptp(points, axis=0)) < BODY_VOLUME_SHARE * largest:
            break
        volume = _piece_hull_volume(points)
        largest = max(largest, volume)
        found.append((points.min(axis=0), points.max(axis=0), volume))
    total = sum(v for *_, v in found) or 1.0
    bodies = [Body(low, high, v / total) for low, high, v in found
              if v >= BODY_VOLUME_SHARE * total]
    return sorted(_merge_overlapping(bodies, BODY_GAP * float(mesh.extents.max())),
                  key=lambda b: -b.share)


def _merge_overlapping(bodies: list[Body], gap: float) -> list[Body]:
    """``bodies`` with every two whose boxes overlap (or lie within ``gap``) made one."""
    merged = list(bodies)
    joined = True
    while joined:
        joined = False
        for i in range(len(merged)):
            for j in range(i + 1, len(merged)):
                a, b = merged[i], merged[j]
                if np.all(a.low <= b.high + gap) and np.all(b.low <= a.high + gap):
                    merged[i] = Body(np.minimum(a.low, b.low), np.maximum(a.high, b.high),
                                     a.share + b.share)
                    del merged[j]
                    joined = True
                    break
            if joined:
                break
    return merged
