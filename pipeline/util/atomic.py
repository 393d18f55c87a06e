"""Atomic file writes: a reader never sees a half-written file, a crash leaves the old one.

A write the disk refuses (full, read-only, a lost mount) raises ``pipeline.util.disk.DiskError``,
one line naming the file written, not the ``OSError`` of a temporary file.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from pipeline.util.disk import writing


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# mkstemp creates files readable by their owner only; a plain open() would honour the umask.
_FILE_MODE = 0o666 & ~_umask()


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename.

    Raises:
        DiskError: the disk refused the write (names ``path`` and the size).
    """
    with writing(Path(path), len(data)):
        _write_bytes(Path(path), data)


def _write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, _FILE_MODE)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_path(path: Path, needed: int | None = None) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that needs a file name (HDF5, MCAP): when
    the ``with`` block ends normally it is synced and renamed to ``path``; otherwise removed.

    Raises:
        DiskError: the disk refused a write, the block's included (names ``path`` and, where
            the caller knows it, the ``needed`` size).
    """
    path = Path(path)
    with writing(path, needed), _atomic_path(path) as tmp:
        yield tmp


@contextlib.contextmanager
def _atomic_path(path: Path) -> Iterator[Path]:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _FILE_MODE)
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def replace_dir(staging: Path, destination: Path) -> None:
    """Move the finished folder ``staging`` to ``destination``, replacing what is there.

    The old folder is renamed away first and deleted after: ``destination`` is missing only
    between two renames, never while files are deleted. If the second rename fails (or is
    interrupted), the old folder is put back.
    """
    staging, destination = Path(staging), Path(destination)
    destination.parent.mkdir(parents=True, exist_ok=True)
    # A fresh, empty folder to rename over (unique, so a leftover of a killed run never clashes).
    old = Path(tempfile.mkdtemp(prefix=f".{destination.name}.old-", dir=destination.parent))
    had_old = False
    try:  # one try for both renames: a failed first rename must not leave ``old`` behind
        try:
            destination.rename(old)
            had_old = True
        except FileNotFoundError:
            pass
        try:
            staging.rename(destination)
        except BaseException:
            if had_old and not destination.exists():
                old.rename(destination)
            raise
    finally:
        if old.exists():
            shutil.rmtree(old, ignore_errors=True)


def write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically (numpy values as plain ones)."""
    write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_jsonable) + "\n")


def _jsonable(value: Any) -> Any:
    # numpy scalars and arrays, Paths: the only non-JSON types our manifests carry.
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
