"""A full disk, a read-only file or folder, a lost mount: one line naming the path, not a crash.

Writes fail in a handful of ways that are the user's to fix, not bugs: no space left (ENOSPC),
a quota (EDQUOT), a file over the size limit (EFBIG: the file system's, or ``ulimit -f``), a
read-only file system (EROFS), no permission (EACCES, EPERM), a mount that went away (ESTALE,
EIO, or ENOENT on a folder that no longer exists). :func:`disk_error` turns such an ``OSError``
into a :class:`DiskError` (a ``UserError``: the CLI prints it as one line and exits 2) that
names the file, the free space where it lies and, where known, the space needed. Every other
``OSError`` is a bug and keeps its traceback.

Writers catch these where they happen (:func:`writing`), where the path and the size are known;
``pipeline.cli.main`` translates the rest (:func:`disk_error` with the error's own file name).
"""

from __future__ import annotations

import contextlib
import errno
import os
import resource
import shutil
from collections.abc import Iterator
from pathlib import Path

from pipeline.util.errors import UserError

RERUN = "rerun the same command to resume"
NO_SPACE = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}
READ_ONLY = {errno.EROFS, errno.EACCES, errno.EPERM}
LOST = {errno.ESTALE, errno.EIO}
#: what a disk does to a writer; ENOENT only where the folder written to is gone (else a bug)
DISK_ERRNOS = NO_SPACE | READ_ONLY | LOST


class DiskError(UserError):
    """A write the disk refused (full, read-only, gone): the file, the space, the way out."""


def size_text(n: int) -> str:
    """``n`` bytes for a person: '512 bytes', '14 kB', '3.2 MB', '1.5 GB'."""
    if n < 1000:
        return f"{n} bytes"
    if n < 1_000_000:
        return f"{n / 1e3:.0f} kB"
    if n < 1_000_000_000:
        return f"{n / 1e6:.1f} MB"
    return f"{n / 1e9:.1f} GB"


def _existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (what statvfs can be asked about)."""
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def mount_point(path: Path) -> Path:
    """The mount point of the file system ``path`` lies on."""
    path = _existing(path)
    while not os.path.ismount(path):
        path = path.parent
    return path


def free_bytes(path: Path) -> int | None:
    """Bytes free to this user where ``path`` lies (None when the disk cannot say)."""
    try:
        return shutil.disk_usage(_existing(path)).free
    except OSError:
        return None


def _space(path: Path, needed: int | None, first: str | None = None) -> str:
    """' (<first>; N free on <mount>, about M needed)', of what is known."""
    free = free_bytes(path)
    space = [] if free is None else [f"{size_text(free)} free on {mount_point(path)}"]
    if needed is not None:
        space.append(f"about {size_text(needed)} needed")
    text = "; ".join(part for part in (first, ", ".join(space)) if part)
    return f" ({text})" if text else ""


def _size_limit() -> str:
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if soft == resource.RLIM_INFINITY:
        return "larger than its file system allows"
    return f"the file size limit, ulimit -f, is {size_text(soft)}"


def disk_error(exc: OSError, path: Path | str | None, needed: int | None = None,
               writing: bool = False) -> DiskError | None:
    """The one line for ``exc``, raised while writing ``path``; None when it is not a disk's
    doing (a bug: let it through). ``needed``: bytes the write needed, where known.
    ``writing``: the caller knows it was writing there, so ENOENT means its folder is gone."""
    code = exc.errno
    folder_gone = (writing and code == errno.ENOENT and path is not None
                   and not Path(path).parent.exists())
    if code not in DISK_ERRNOS and not folder_gone:
        return None
    shown = "a file (the system did not say which)" if path is None else str(path)
    where = Path(shown if path is not None else ".")
    if code in (errno.ENOSPC, errno.EDQUOT):
        what = "no space left on device" if code == errno.ENOSPC else "disk quota exceeded"
        return DiskError(f"{what} writing {shown}{_space(where, needed)}; free space and "
                         f"{RERUN}")
    if code == errno.EFBIG:
        return DiskError(f"file too large writing {shown}{_space(where, needed, _size_limit())}"
                         f"; raise the limit or free space and {RERUN}")
    if code == errno.EROFS:
        return DiskError(f"read-only file system: cannot write {shown} ({mount_point(where)} "
                         f"is mounted read-only); make it writable or choose another folder, "
                         f"and {RERUN}")
    if code in (errno.EACCES, errno.EPERM):
        return DiskError(f"permission denied: {shown}; fix the permissions of {where.parent} "
                         f"or choose another folder, and {RERUN}")
    why = {errno.ESTALE: "stale file handle on", errno.EIO: "input/output error on"}.get(
        code, f"{where.parent} disappeared writing")
    return DiskError(f"{why} {shown} (a lost mount or a failing disk?); check "
                     f"{mount_point(where)}, then {RERUN}")


@contextlib.contextmanager
def writing(path: Path, needed: int | None = None) -> Iterator[None]:
    """Turn a disk's refusal inside the block, which writes ``path`` (a file, or a folder of
    them), into a :class:`DiskError` naming it; other errors go through unchanged."""
    try:
        yield
    except OSError as exc:
        error = disk_error(exc, _named(exc, Path(path)), needed, writing=True)
        if error is None:
            raise
        raise error from None


def _named(exc: OSError, path: Path) -> Path:
    """The file to name: ``path``, or the one the error names when that is another (a file
    inside the folder ``path``, or one the block read); never a temporary file of ``path``'s
    (``pipeline.util.atomic``'s ``.<name>.*``), which the user has never heard of."""
    # A failed write() names no file; a failed copy or rename names its destination second.
    name = exc.filename2 or exc.filename
    if not name:
        return path
    named = Path(os.fsdecode(name))
    temporary = named.parent == path.parent and named.name.startswith(f".{path.name}.")
    return path if temporary else named


def check_free_space(path: Path, needed: int) -> None:
    """Refuse, before writing a byte, a write of ``needed`` bytes to ``path`` that cannot fit.

    Raises:
        DiskError: fewer than ``needed`` bytes free where ``path`` lies.
    """
    free = free_bytes(path)
    if free is not None and free < needed:
        raise DiskError(f"not enough space to write {path}{_space(Path(path), needed)}; free "
                        f"space and {RERUN}")
