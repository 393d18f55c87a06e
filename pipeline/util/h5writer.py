"""HDF5 files written so that a full disk is an error, never a segmentation fault.

Why: once one of HDF5's own writes fails (HDF5 2.0, h5py 3.16; ENOSPC, EFBIG, EIO), the library
is left with dirty metadata it cannot flush. h5py reports the failures of closing a dataset only
as "Exception ignored in ObjectID.__dealloc__" tracebacks, the next ``File.flush`` crashes
inside HDF5 (segmentation fault), and a file that did close still crashes the interpreter at
exit, when HDF5 tries to flush it again. Nothing in Python can catch that.

So HDF5 never sees a failed write: it writes through h5py's ``fileobj`` driver into a
:class:`_Sink`, which writes to the real file and, once a write has failed, records the error
and keeps the rest of HDF5's writes in memory (reads see them), so the library closes the file
normally. :class:`H5Writer` then raises the recorded error as one line naming the file
(``pipeline.util.disk``). The file on disk is garbage by then: write it under a temporary name
(``pipeline.util.atomic.atomic_path``) and let the failure remove it.

Ctrl-C and SIGTERM, likewise, must not reach HDF5: a Python signal handler runs at the next
Python instruction, which is, while HDF5 works, in one of the sink's callbacks, and the
KeyboardInterrupt it raises fails HDF5's write just as a full disk does (a segfault at close).
So while an :class:`H5Writer` is open the two signals are only noted (:class:`_Held`) and
raised in our own code, at :meth:`H5Writer.check` or when the file is closed.
"""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import h5py

from pipeline.util.disk import disk_error


class _Sink:
    """The file-like object HDF5 writes through (h5py calls seek, tell, readinto, write,
    truncate and flush); never raises an ``OSError`` into HDF5."""

    def __init__(self, path: Path) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o666)
        self.position = self.size = 0
        self.error: OSError | None = None
        self.held: list[tuple[int, bytes]] = []  #: (offset, data) written after the error

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        base = {os.SEEK_SET: 0, os.SEEK_CUR: self.position, os.SEEK_END: self.size}[whence]
        self.position = base + offset
        return self.position

    def tell(self) -> int:
        return self.position

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        done = 0
        while self.error is None and done < len(view):
            try:
                done += os.pwrite(self.fd, view[done:], self.position + done)
            except OSError as exc:
                self.error = exc
        if done < len(view):
            self.held.append((self.position + done, bytes(view[done:])))
        self.position += len(view)
        self.size = max(self.size, self.position)
        return len(view)

    def readinto(self, buffer) -> int:
        view = memoryview(buffer).cast("B")
        start, n = self.position, len(view)
        try:
            data = os.pread(self.fd, n, start)
        except OSError as exc:  # a lost mount: HDF5 gets zeros, the caller the error
            self.error = self.error or exc
            data = b""
        view[:len(data)] = data
        view[len(data):] = bytes(n - len(data))
        for offset, held in self.held:  # in order: a later write wins
            lo, hi = max(offset, start), min(offset + len(held), start + n)
            if lo < hi:
                view[lo - start:hi - start] = held[lo - offset:hi - offset]
        self.position += n
        return n

    def read(self, n: int = -1) -> bytes:
        buffer = bytearray(max(n, 0) if n >= 0 else self.size - self.position)
        self.readinto(buffer)
        return bytes(buffer)

    def truncate(self, size: int | None = None) -> int:
        size = self.position if size is None else size
        if self.error is None:
            try:
                os.ftruncate(self.fd, size)
            except OSError as exc:  # EFBIG: growing a file past the size limit
                self.error = exc
        self.size = size
        return size

    def flush(self) -> None:
        """Nothing: writes go straight to the file (``atomic_path`` syncs it at the end)."""

    def close(self) -> None:
        os.close(self.fd)


class _Held:
    """Ctrl-C and SIGTERM noted, not raised, until :meth:`deliver` (main thread only: the
    only one Python runs signal handlers in)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.pending: int | None = None
        self.saved: dict = {}
        if threading.current_thread() is threading.main_thread():
            self.saved = {n: signal.signal(n, self._note) for n in self.SIGNALS}

    def _note(self, signum: int, _frame) -> None:
        self.pending = self.pending or signum

    def deliver(self) -> None:
        """Run the handler of a signal noted so far, here (it raises KeyboardInterrupt)."""
        signum, self.pending = self.pending, None
        handler = self.saved.get(signum)
        if callable(handler):
            handler(signum, None)
        elif signum is not None and handler != signal.SIG_IGN:  # the default: terminate
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)

    def release(self) -> None:
        """Put the handlers back, then deliver what was noted."""
        for signum, handler in self.saved.items():
            signal.signal(signum, handler)
        self.deliver()
        self.saved = {}


class H5Writer:
    """A new HDF5 file at ``path`` (``file``: the ``h5py.File``) that reports a refused write
    as a ``DiskError`` naming ``shown`` (the name the user knows; default ``path``).

    Use it as a context manager (``with H5Writer(tmp) as writer: writer.file...``): leaving it
    closes the file and raises the first write error, also when the block failed because of
    it. :meth:`check` raises it sooner: call it between items, so that a full disk stops the
    writer at once instead of HDF5 going on writing into memory.
    """

    def __init__(self, path: Path, shown: Path | None = None, **options) -> None:
        self.path, self.shown = Path(path), Path(shown or path)
        self.sink = _Sink(self.path)
        self.held = _Held()
        try:
            self.file = h5py.File(self.sink, "w", **options)
        except BaseException:
            self.sink.close()
            self.held.release()
            raise

    def check(self) -> None:
        """Raise a Ctrl-C or SIGTERM that came meanwhile, then the first write the disk
        refused, if any.

        Raises:
            KeyboardInterrupt: Ctrl-C or SIGTERM.
            DiskError: the disk is full, read-only or gone (names the file).
            OSError: any other write error (a bug).
        """
        self.held.deliver()
        error = self.sink.error
        if error is None:
            return
        translated = disk_error(error, self.shown, writing=True)
        if translated is None:
            raise error
        raise translated from None

    def flush(self) -> None:
        """Write out what HDF5 holds, then :meth:`check`."""
        self.file.flush()
        self.check()

    def close(self) -> None:
        """Close the file (which cannot fail on the disk's account), then :meth:`check`."""
        if self.file.id.valid:
            try:
                self.file.close()
            finally:
                self.sink.close()
                self.held.release()
        self.check()

    def __enter__(self) -> H5Writer:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        # After a refused write, the block's own exception (if any) is its consequence.
        self.close()
