"""Mesh checks, convex decomposition, mass properties and URDF writing for one object."""

from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import trimesh

from pipeline.objects.geometry import capped_hull, hull_volume, is_convex_solid
from pipeline.util.disk import writing
from pipeline.util.errors import UserError

MIN_EXTENT_M = 0.01
MAX_EXTENT_M = 1.0


@dataclass(frozen=True)
class DecompositionParams:
    """``pybullet.vhacd`` parameters. Defaults: resolution 1e5 instead of V-HACD's 1e6.

    SPEC §10: 1e6 reproduces the reference decompositions (mug 54 hulls, 14-17 s) but every hull
    costs simulation time; 1e5 is 5-20× faster to compute with similar contact behaviour.
    """

    resolution: int = 100_000
    concavity: float = 0.0025
    max_vertices_per_hull: int = 64
    depth: int = 20


@dataclass(frozen=True)
class MassProperties:
    mass: float
    com: np.ndarray  #: centre of mass in the raw (scaled) mesh frame, metres
    inertia: np.ndarray  #: 3×3 inertia tensor about the COM, kg·m²
    volume: float  #: volume of the union of hulls (overlaps counted twice), m³


def load_mesh(path: Path, scale: float = 1.0) -> tuple[trimesh.Trimesh, list[str]]:
    """Load and sanity-check a mesh; returns it scaled to metres and a list of notes.

    Raises:
        UserError: unreadable file, empty mesh, non-finite vertices, zero volume, absurd size.
    """
    if not (np.isfinite(scale) and scale > 0):
        raise UserError(f"--scale must be a positive number, got {scale}")
    check_format(Path(path))
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        raise UserError(f"cannot read mesh {path}: {exc}".splitlines()[0]) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.vertices) == 0 or len(mesh.faces) == 0:
        raise UserError(f"{path}: the mesh is empty (no triangles)")
    vertices = np.asarray(mesh.vertices, dtype=float)
    if not np.isfinite(vertices).all():
        raise UserError(f"{path}: the mesh has NaN or infinite vertex coordinates")
    mesh = trimesh.Trimesh(vertices * scale, mesh.faces, process=True)
    extents = mesh.extents
    # Relative test, so a tiny but solid mesh gets the size message (with --scale) instead.
    if extents.min() < 1e-6 * extents.max() or hull_volume(mesh) < 1e-9 * extents.max() ** 3:
        raise UserError(f"{path}: the mesh has zero volume (it is flat or degenerate)")
    largest = float(extents.max())
    if largest < MIN_EXTENT_M or largest > MAX_EXTENT_M:
        suggestion = 10.0 ** round(np.log10(0.2 / largest))  # brings it to about 20 cm
        raise UserError(
            f"{path}: largest extent is {largest:.4g} m, outside [{MIN_EXTENT_M}, "
            f"{MAX_EXTENT_M}] m; if the file uses other units pass --scale "
            f"(e.g. --scale {suggestion:g})")
    notes = []
    if not mesh.is_watertight:
        notes.append("mesh is not watertight: mass properties come from the convex decomposition")
    return mesh, notes


def check_format(path: Path) -> None:
    """Refuse a file whose contents are not of the format its suffix names (binary formats by
    their magic or size, ASCII STL by its keywords), so that a text file called ``.stl`` is
    reported as such rather than as an empty mesh.

    Raises:
        UserError: an empty file, or one that is not an STL/PLY/GLB/OFF file.
    """
    suffix = path.suffix.lower()
    try:
        size = path.stat().st_size
        with open(path, "rb") as handle:
            head = handle.read(4096)
    except OSError as exc:
        raise UserError(f"cannot read mesh {path}: {exc.strerror or exc}") from None
    if size == 0:
        raise UserError(f"{path}: the file is empty")
    if suffix == ".stl":
        binary = size >= 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little")
        ascii_stl = head.lstrip().lower().startswith(b"solid") and (
            b"facet" in head.lower() or b"endsolid" in head.lower())
        ok, kind = binary or ascii_stl, "an STL file (neither binary nor ASCII STL)"
    elif suffix == ".ply":
        ok, kind = head.startswith(b"ply"), "a PLY file (no 'ply' header)"
    elif suffix == ".glb":
        ok, kind = head.startswith(b"glTF"), "a GLB file (no 'glTF' header)"
    elif suffix == ".off":
        first = head.lstrip().split(maxsplit=1)[:1]
        ok, kind = bool(first) and first[0].endswith(b"OFF"), "an OFF file (no 'OFF' header)"
    else:
        return
    if not ok:
        raise UserError(f"{path}: not {kind}")


@contextlib.contextmanager
def _quiet_stdout(log_path: Path):
    """V-HACD prints progress on the C-level stdout; send it to a log file instead."""
    with open(log_path, "ab") as log:
        saved = os.dup(1)
        try:
            os.dup2(log.fileno(), 1)
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


def decompose(mesh: trimesh.Trimesh, params: DecompositionParams, log_path: Path,
              light: trimesh.Trimesh | None = None) -> list[trimesh.Trimesh]:
    """Convex decomposition with ``pybullet.vhacd``; returns the hulls in the mesh frame, each
    of at most ``params.max_vertices_per_hull`` vertices.

    A convex mesh (decided from its geometry: ``pipeline.objects.geometry.is_convex_solid``) is
    its own decomposition: V-HACD's voxelisation would only inflate it. ``light``: a simplified copy
    of a huge ``mesh`` (``pipeline.objects.geometry.simplified``) for V-HACD to work on.

    Raises:
        UserError: V-HACD failed or produced nothing.
    """
    cap = params.max_vertices_per_hull
    if is_convex_solid(mesh):
        return [capped_hull(mesh.vertices, cap)]
    from pipeline.sim.bullet import pb as pybullet

    with tempfile.TemporaryDirectory(prefix="qdgrasp-vhacd-") as tmp:
        source, target = Path(tmp) / "in.obj", Path(tmp) / "out.obj"
        with writing(source):  # trimesh names no file when the temporary folder is full
            (mesh if light is None else light).export(source)
        with _quiet_stdout(log_path):
            pybullet.vhacd(str(source), str(target), str(log_path), resolution=params.resolution,
                           concavity=params.concavity,
                           maxNumVerticesPerCH=params.max_vertices_per_hull, depth=params.depth)
        if not target.exists():
            raise UserError("convex decomposition failed (V-HACD wrote nothing); see vhacd.log")
        hulls = read_obj_groups(target)
    if not hulls:
        raise UserError("convex decomposition produced no hulls")
    return [h if len(h.vertices) <= cap else capped_hull(h.vertices, cap) for h in hulls]


def read_obj_groups(path: Path) -> list[trimesh.Trimesh]:
    """Read an OBJ whose ``o`` groups are separate hulls (pybullet loads it the same way)."""
    vertices: list[list[float]] = []
    groups: list[list[list[int]]] = []
    for line in Path(path).read_text().splitlines():
        if line.startswith("o ") or (line.startswith("f ") and not groups):
            groups.append([])
        if line.startswith("v "):
            vertices.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            groups[-1].append([int(tok.split("/")[0]) - 1 for tok in line.split()[1:4]])
    all_vertices = np.asarray(vertices)
    hulls = []
    for faces in groups:
        if faces:
            hull = trimesh.Trimesh(all_vertices, np.asarray(faces), process=True)
            hull.remove_unreferenced_vertices()
            hulls.append(trimesh.convex.convex_hull(hull))
    return hulls


def write_obj_groups(path: Path, hulls: list[trimesh.Trimesh]) -> None:
    """Write ``hulls`` as one OBJ with an ``o`` group per hull (atomically)."""
    lines, offset = [], 1
    for i, hull in enumerate(hulls):
        lines.append(f"o hull_{i}")
        lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in hull.vertices]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in hull.faces]
        offset += len(hull.vertices)
    from pipeline.util.atomic import write_text

    write_text(path, "\n".join(lines) + "\n")


def mass_properties(mesh: trimesh.Trimesh, hulls: list[trimesh.Trimesh], mass: float | None,
                    density: float) -> MassProperties:
    """Mass, COM and inertia: from the mesh when it is watertight, else from the hulls' union.

    SPEC §10: on the non-watertight YCB meshes the union of hulls is within 1 mm (COM) and 5 %
    (inertia) of a voxel fill, whereas trimesh's volume of the raw mesh is wrong and pybullet's
    defaults (bounding-box inertia, COM at the mesh origin) keep the bowl from ever settling.
    """
    solid = mesh if mesh.is_watertight and mesh.volume > 0 else trimesh.util.concatenate(hulls)
    volume = float(solid.volume) if solid is mesh else float(sum(h.volume for h in hulls))
    if volume <= 0:
        raise UserError("the object's convex decomposition has zero volume")
    total_mass = float(mass) if mass is not None else density * volume
    if not (np.isfinite(total_mass) and total_mass > 0):
        raise UserError(f"mass must be positive, got {total_mass}")
    solid.density = total_mass / volume
    props = solid.mass_properties
    return MassProperties(total_mass, np.asarray(props.center_mass),
                          np.asarray(props.inertia), volume)


def urdf_text(name: str, props: MassProperties, visual: str, collision: str) -> str:
    """URDF for a mesh already centred on its COM (so the base frame is the COM frame); names
    are XML-escaped (a mesh file may be called ``a "b" & <c>.stl``)."""
    i = props.inertia
    name, visual, collision = quoteattr(name), quoteattr(visual), quoteattr(collision)
    return f"""<?xml version="1.0"?>
<robot name={name}>
  <link name="object">
    <contact>
      <lateral_friction value="0.5"/>
      <spinning_friction value="0.01"/>
      <rolling_friction value="0.001"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="{props.mass:.6f}"/>
      <inertia ixx="{i[0, 0]:.9g}" ixy="{i[0, 1]:.9g}" ixz="{i[0, 2]:.9g}"
               iyy="{i[1, 1]:.9g}" iyz="{i[1, 2]:.9g}" izz="{i[2, 2]:.9g}"/>
    </inertial>
    <visual>
      <geometry><mesh filename={visual}/></geometry>
      <material name="object"><color rgba="0.8 0.5 0.2 1"/></material>
    </visual>
    <collision>
      <geometry><mesh filename={collision}/></geometry>
    </collision>
  </link>
</robot>
"""


def params_dict(params: DecompositionParams) -> dict:
    """The decomposition's settings as the manifest records them."""
    return {"method": "pybullet.vhacd", **asdict(params)}
