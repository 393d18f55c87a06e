"""A list of objects from one argument (``sweep --objects LIST``): catalogue names, ``all``, mesh
files, a folder or a glob of meshes, or a YAML file.

``LIST`` is comma-separated; each item is ``all`` (the whole catalogue, one entry per YCB object,
by its short name), a catalogue name or YCB id, a mesh file, a folder (every mesh file in it), a
glob (``meshes/*.stl``) or a ``.yaml``/``.yml`` file. The YAML holds a list (or ``objects:``
with a list) whose items are a name or path (relative to the YAML's folder), or a mapping with
``object:`` and per-object ``dataset`` flags (``{object: cup.stl, scale: 0.001, mass: 0.2}``:
each key becomes ``--key value``, ``true`` a bare flag). Every name is resolved before anything
runs, so an unknown one is one error line (with the catalogue's close matches).
"""

from __future__ import annotations

import glob
from dataclasses import dataclass
from pathlib import Path

import yaml

from pipeline.objects.catalogue import MESH_SUFFIXES, catalogue_names, resolve
from pipeline.util.errors import UserError

YAML_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class ObjectEntry:
    """One object of a list: its folder name, what ``--object`` gets, and its own flags."""

    name: str  #: run and dataset folders are named after it (the catalogue's short name, or
    #: the mesh file's stem)
    spec: str  #: a catalogue name, or a mesh file's absolute path
    flags: tuple[str, ...] = ()  #: extra ``dataset`` flags for this object alone


def object_list(text: str) -> list[ObjectEntry]:
    """The objects ``text`` names, in order, each once.

    Raises:
        UserError: an unknown name, a missing file, an empty folder, glob or YAML, a bad YAML
            item, or two different objects that would share a folder name.
    """
    items = [item.strip() for item in text.split(",") if item.strip()]
    if not items:
        raise UserError("--objects is empty; give catalogue names, all, a folder, a glob or a "
                        "YAML file")
    entries = [entry for item in items for entry in _expand(item)]
    return _unique(entries)


def catalogue_entries() -> list[ObjectEntry]:
    """``all``: one entry per catalogue object, by its short name, in YCB order."""
    short = _short_names()
    return [ObjectEntry(short[ycb_id], short[ycb_id]) for ycb_id in sorted(short)]


def _short_names() -> dict[str, str]:
    """YCB id → the catalogue's short name for it (``025_mug`` → ``mug``)."""
    return {ycb_id: name for name, ycb_id in catalogue_names().items() if name != ycb_id}


def _expand(item: str, base: Path | None = None,
            flags: tuple[str, ...] = ()) -> list[ObjectEntry]:
    if item == "all":
        return [ObjectEntry(e.name, e.spec, flags) for e in catalogue_entries()]
    path = Path(item).expanduser()
    if base is not None and not path.is_absolute() and (base / path).exists():
        path = base / path
    if path.suffix.lower() in YAML_SUFFIXES:
        return _from_yaml(path)
    if path.is_dir():
        meshes = sorted(p for p in path.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
        if not meshes:
            raise UserError(f"{item}: no mesh files ({', '.join(MESH_SUFFIXES)}) in this folder")
        return [_entry(str(p), flags) for p in meshes]
    if glob.has_magic(item):
        pattern = str(base / item) if base is not None and not path.is_absolute() else item
        meshes = sorted(p for p in glob.glob(pattern) if Path(p).suffix.lower() in MESH_SUFFIXES)
        if not meshes:
            raise UserError(f"{item}: no mesh files match")
        return [_entry(p, flags) for p in meshes]
    return [_entry(str(path) if path.exists() else item, flags)]


def _entry(spec: str, flags: tuple[str, ...]) -> ObjectEntry:
    source = resolve(spec)  # unknown names and missing files fail here, before anything runs
    if source.origin == "file":
        return ObjectEntry(source.name, str(source.path), flags)
    # mug and 025_mug are one object: both go by the short name that `all` lists
    short = _short_names()[catalogue_names()[spec]]
    return ObjectEntry(short, short, flags)


def _from_yaml(path: Path) -> list[ObjectEntry]:
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise UserError(f"object list not found: {path}") from None
    except (OSError, yaml.YAMLError) as exc:
        raise UserError(f"{path}: not a readable YAML file ({exc})") from None
    if isinstance(data, dict) and "objects" in data:
        data = data["objects"]
    if not isinstance(data, list) or not data:
        raise UserError(f"{path}: expected a list of objects (names, paths, or mappings with "
                        f"object:)")
    entries = []
    for number, item in enumerate(data, 1):
        if isinstance(item, dict):
            options = dict(item)
            spec = options.pop("object", None)
            if not isinstance(spec, str):
                raise UserError(f"{path}: item {number} has no object: name or path")
            entries += _expand(spec, path.parent, _flags(options))
        elif isinstance(item, str):
            entries += _expand(item, path.parent)
        else:
            raise UserError(f"{path}: item {number} is {item!r}, not a name, path or mapping")
    return entries


def _flags(options: dict) -> tuple[str, ...]:
    """``{scale: 0.001, force_search: true}`` → ``("--scale", "0.001", "--force-search")``;
    the dataset parser checks them."""
    flags: list[str] = []
    for key, value in options.items():
        flag = "--" + str(key).replace("_", "-")
        if value is True:
            flags.append(flag)
        elif value is not False and value is not None:
            flags += [flag, str(value)]
    return tuple(flags)


def _unique(entries: list[ObjectEntry]) -> list[ObjectEntry]:
    kept: dict[str, ObjectEntry] = {}
    for entry in entries:
        other = kept.setdefault(entry.name, entry)
        if other == entry:  # listed twice: one object
            continue
        if other.spec == entry.spec:
            raise UserError(f"object {entry.spec} is listed twice with different flags")
        raise UserError(f"objects {other.spec} and {entry.spec} would share the folder name "
                        f"'{entry.name}'; rename one of the mesh files")
    return list(kept.values())
