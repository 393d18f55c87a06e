"""Progress bars that read well on a terminal and in a log file.

On a terminal a tqdm bar redraws itself in place. Written to a file (a nightly job's log, a
``nohup`` run), tqdm still redraws with ``\\r`` at up to ten updates a second: the log becomes
one line of thousands of updates (export printed one per episode, 2,352 for the default drill
dataset). There the bar prints one line every ``LOG_INTERVAL`` seconds instead.
"""

from __future__ import annotations

import sys
from typing import Any, TextIO

from tqdm import tqdm

LOG_INTERVAL = 10.0  #: s between two lines of a bar written to a file


class _Lines:
    """A stream that turns tqdm's in-place redraws into lines."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def write(self, text: str) -> None:
        line = text.replace("\r", "").strip()
        if line:
            self.stream.write(line + "\n")

    def flush(self) -> None:
        self.stream.flush()


def progress(**kwargs: Any) -> tqdm:
    """A tqdm bar (``kwargs`` as tqdm's) on stderr: redrawn in place on a terminal, one line
    every ``LOG_INTERVAL`` seconds elsewhere."""
    stream = sys.stderr
    if kwargs.get("disable") is None and "disable" in kwargs:
        return tqdm(file=stream, **kwargs)  # tqdm's "terminal only": nothing in a log
    if not stream.isatty():
        kwargs = {**kwargs, "file": _Lines(stream), "mininterval": LOG_INTERVAL,
                  "maxinterval": LOG_INTERVAL, "dynamic_ncols": False}
    return tqdm(**{"file": stream, **kwargs})
