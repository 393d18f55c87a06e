"""Meshes generated for tests (deterministic files, written under a tmp folder)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh


def box(folder: Path, extents=(0.05, 0.05, 0.12), name: str = "box.stl") -> Path:
    path = Path(folder) / name
    trimesh.creation.box(extents=extents).export(path)
    return path


def cylinder(folder: Path, radius=0.03, height=0.12, name: str = "cylinder.stl") -> Path:
    path = Path(folder) / name
    trimesh.creation.cylinder(radius=radius, height=height, sections=32).export(path)
    return path


def write_obj(path: Path, vertices, faces) -> Path:
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def open_box(folder: Path) -> Path:
    """A box with its top face missing: not watertight."""
    mesh = trimesh.creation.box(extents=(0.06, 0.06, 0.08))
    keep = mesh.face_normals[:, 2] < 0.9
    return write_obj(Path(folder) / "open_box.obj", mesh.vertices, mesh.faces[keep])


def nan_mesh(folder: Path) -> Path:
    mesh = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    vertices = np.array(mesh.vertices)
    vertices[0, 0] = np.nan
    return write_obj(Path(folder) / "nan.obj", vertices, mesh.faces)


def flat_mesh(folder: Path) -> Path:
    """Two triangles in a plane: zero volume."""
    vertices = [(0, 0, 0), (0.1, 0, 0), (0.1, 0.1, 0), (0, 0.1, 0)]
    return write_obj(Path(folder) / "flat.obj", vertices, [(0, 1, 2), (0, 2, 3)])


def torus(folder: Path, sections: int = 48, name: str = "torus.stl") -> Path:
    """A 13 cm ring (tube radius 1.5 cm): watertight, genus 1, about 62 % of its hull."""
    mesh = trimesh.creation.torus(major_radius=0.05, minor_radius=0.015,
                                  major_sections=sections, minor_sections=sections // 2)
    path = Path(folder) / name
    mesh.export(path)
    return path
