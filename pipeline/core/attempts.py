"""Every command's attempt at a run folder, one JSON line each in ``<run-dir>/attempts.jsonl``:
when it started and ended, its CPU time (its own and its reaped workers') and how it ended.

Why: a run resumed after Ctrl-C, SIGTERM or a crash cost what all its attempts cost, and only the
command itself can say what it used. A sweep killed with ``kill -9`` never learns what its
object's command used (that command is SIGTERMed by the sweep's death, ``pipeline.cli.
sweep_object``), but the command writes its own line on the way out. A ``kill -9`` of the command
itself loses that attempt's line: nothing can record it.

An attempt is timed from when it holds the run folder: the interpreter's start and imports
before that (6-8 CPU-s for ``dataset``: imports and the robot check) are not in it.

The file is data only, appended a line at a time; a torn last line (a crash in mid-write) is
skipped when read.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pipeline.core.rundir import RunDir

ATTEMPTS = RunDir(".").attempts.name  #: the journal's file name in a run folder
FINISHED, INTERRUPTED, FAILED = "finished", "interrupted", "failed"


def _cpu_seconds() -> float:
    """CPU seconds of this process and of the children it has reaped (worker processes, the
    export's side process)."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                         resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


@contextmanager
def recorded_attempt(run_dir: Path, stages: tuple[str, ...]) -> Iterator[None]:
    """Append this attempt's line to ``run_dir``'s journal when the block ends, however it ends
    (``outcome``: finished, interrupted by Ctrl-C or SIGTERM, or failed)."""
    started, cpu_before = time.time(), _cpu_seconds()
    outcome = FAILED
    try:
        yield
        outcome = FINISHED
    except KeyboardInterrupt:
        outcome = INTERRUPTED
        raise
    finally:
        # A second Ctrl-C while the line is made waits until it is written.
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        ended = time.time()
        line = {"stages": list(stages), "started": round(started, 3), "ended": round(ended, 3),
                "wall_seconds": round(ended - started, 2),
                "cpu_seconds": round(_cpu_seconds() - cpu_before, 2), "outcome": outcome}
        try:
            _append(RunDir(run_dir).attempts, json.dumps(line) + "\n")
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


def _append(path: Path, line: str) -> None:
    # One write of one short line with O_APPEND: attempts never interleave within a line, and a
    # journal that cannot be written must not turn a finished run into a failed one.
    try:
        descriptor = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    except OSError:
        return
    try:
        os.write(descriptor, line.encode())
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def attempts(run_dir: Path) -> list[dict]:
    """The journal's readable lines, oldest first (none when there is no journal)."""
    try:
        text = RunDir(run_dir).attempts.read_text(errors="replace")
    except OSError:
        return []
    lines = []
    for raw in text.splitlines():
        try:
            line = json.loads(raw)
            lines.append({"started": float(line["started"]), "ended": float(line["ended"]),
                          "wall_seconds": float(line["wall_seconds"]),
                          "cpu_seconds": float(line["cpu_seconds"]),
                          "outcome": str(line.get("outcome"))})
        except (ValueError, KeyError, TypeError):
            continue  # a torn or foreign line
    return lines


def cost_since(run_dir: Path, since: float) -> dict | None:
    """CPU and wall seconds, summed over the attempts that ended at or after ``since`` (the
    earliest start of a stage whose output is current: attempts that ended before it made
    nothing that is still there); None without a journal."""
    journal = attempts(run_dir)
    if not journal:
        return None
    made = [a for a in journal if a["ended"] >= since]
    return {"cpu_seconds": round(sum(a["cpu_seconds"] for a in made), 2),
            "wall_seconds": round(sum(a["wall_seconds"] for a in made), 2),
            "attempts": len(made), "spans": [[a["started"], a["ended"]] for a in made]}


def busy_seconds(spans: list[list[float]]) -> float:
    """s during which at least one of the ``[started, ended]`` spans ran (their union): the wall
    time of a sweep whose objects ran side by side, over however many invocations."""
    busy, reach = 0.0, float("-inf")
    for started, ended in sorted(spans):
        if ended > reach:
            busy += ended - max(started, reach)
            reach = ended
    return round(busy, 2)
