"""Exclusive locks on a run folder or a dataset destination, held for a command's lifetime.

Two commands on one run folder would overwrite each other's results without a word (seed 0's
archive silently replaced by seed 1's). The second one now fails at once, naming the holder's
PID. The lock is ``flock`` on a small file: the operating system releases it when the holder
exits, however it exits (a crash, ``kill -9``), so a stale lock never blocks a rerun.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from pipeline.util.errors import UserError

LOCK_NAME = ".qd-grasp.lock"


def _holder(path: Path) -> str:
    try:
        pid = path.read_text().strip()
    except OSError:
        return "another process"
    return f"PID {pid}" if pid.isdigit() else "another process"


@contextlib.contextmanager
def exclusive(folder: Path, what: str, *, lock_name: str = LOCK_NAME,
              shown: Path | None = None) -> Iterator[None]:
    """Hold the lock ``folder / lock_name`` (the folder is created if needed) for the ``with``
    block; messages call it ``what`` ``shown`` (default: the folder).

    Raises:
        UserError: another command holds it, or the folder cannot be created or written.
    """
    folder = Path(folder)
    shown = folder if shown is None else shown
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{what} {folder} is a file, not a folder; choose another path")
    path = folder / lock_name
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise UserError(f"cannot write to {what} {shown} ({exc.strerror}); choose another "
                        f"path") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UserError(f"{what} {shown} is in use by {_holder(path)}; wait for that "
                            f"command to finish or stop it") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)  # releases the lock
