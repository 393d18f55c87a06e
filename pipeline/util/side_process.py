"""A function run in a second process beside the caller's own work, its progress and its
errors brought back.

The process is spawned, not forked: a forked child would share the parent's pybullet clients
and open files. The function is called with its arguments and a ``tick(n=1)`` it calls as it
advances; :meth:`SideProcess.result` passes those ticks on to the caller's progress bar while
it waits. A :class:`UserError` in the child (a full disk, bad input) is raised again in the
parent as one; any other error carries the child's traceback. Leaving the ``with`` block ends
a child still running (the caller failed), and on Linux the child is sent SIGTERM when its
parent dies (``kill -9``): no process outlives the stage that started it.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import traceback
from collections.abc import Callable
from typing import Any

from pipeline.util.errors import UserError

POLL = 0.2  #: s between two looks at the child's progress while waiting for its result


def die_with(parent: int, prctl: Callable[..., int] | None = None, status: int = 1) -> None:
    """Have this process sent SIGTERM once ``parent`` dies (Linux's PR_SET_PDEATHSIG;
    elsewhere nothing). ``prctl``: libc's, looked up beforehand where this runs between fork
    and exec (a ``preexec_fn``); ``status``: this process's exit status if ``parent`` is gone
    already."""
    if not sys.platform.startswith("linux"):
        return
    if prctl is None:
        import ctypes

        prctl = ctypes.CDLL(None, use_errno=True).prctl
    prctl(1, signal.SIGTERM)  # 1: PR_SET_PDEATHSIG
    if os.getppid() != parent:  # it died before the signal was armed
        os._exit(status)


def _child(conn, counter, parent: int, target: Callable[..., Any], args: tuple) -> None:
    die_with(parent)

    def tick(n: int = 1) -> None:
        with counter.get_lock():
            counter.value += n

    try:
        conn.send(("done", target(*args, tick)))
    except UserError as error:
        conn.send(("user", str(error)))
    except BaseException:  # noqa: BLE001 - everything goes back to the parent, which raises
        conn.send(("error", traceback.format_exc()))
    finally:
        conn.close()


class SideProcess:
    """``target(*args, tick)`` in a spawned process; :meth:`result` waits for its value."""

    def __init__(self, target: Callable[..., Any], *args: Any) -> None:
        ctx = mp.get_context("spawn")
        self._counter = ctx.Value("q", 0)
        self._seen = 0
        self._conn, there = ctx.Pipe(duplex=False)
        self._process = ctx.Process(target=_child, daemon=True,
                                    args=(there, self._counter, os.getpid(), target, args))
        self._process.start()
        there.close()

    @property
    def pid(self) -> int | None:
        """The child's process id."""
        return self._process.pid

    def ticks(self) -> int:
        """Ticks the child made since the last call."""
        with self._counter.get_lock():
            now = self._counter.value
        new, self._seen = now - self._seen, now
        return new

    def result(self, on_ticks: Callable[[int], Any] = lambda n: None) -> Any:
        """The target's return value, once the child has finished; ``on_ticks(n)`` hears of
        its progress meanwhile.

        Raises:
            UserError: the target raised one (its message).
            RuntimeError: the target raised anything else (with its traceback), or the child
                died without a word (killed, out of memory).
        """
        while not self._conn.poll(POLL):  # also true once the child's end is closed
            on_ticks(self.ticks())
        try:
            kind, value = self._conn.recv()
        except EOFError:
            self._process.join()
            raise RuntimeError(f"the side process ended with exit code "
                               f"{self._process.exitcode} before returning") from None
        self._process.join()
        on_ticks(self.ticks())
        if kind == "user":
            raise UserError(value)
        if kind == "error":
            raise RuntimeError(f"the side process failed:\n{value}")
        return value

    def stop(self) -> None:
        """End the child if it still runs."""
        if self._process.is_alive():
            self._process.terminate()
        self._process.join()
        self._conn.close()

    def __enter__(self) -> SideProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
