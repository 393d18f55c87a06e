"""One object of a sweep: ``python -m pipeline dataset`` in a child process, its output in the
object's log, and a verdict: finished, refused (the hand cannot hold it) or failed, with the
one-line reason.

A child process per object, not a call in this process: whatever one object does (a UserError,
a bug's traceback, a segfault in pybullet, memory it never gives back) ends with that object,
its log says what happened, and the CPU time it and its workers used is measured exactly
(``wait4``). The same function runs an object in the sweep's own process or as a Dask task; it
never raises for what the object did. On Linux the child is told to stop (SIGTERM: it saves its
last generation) when whoever started it dies, so a sweep or a Dask worker killed with
``kill -9`` leaves no orphan searching on and holding the object's run folder.
"""

from __future__ import annotations

import functools
import os
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pipeline.util.errors import NOTHING_SEARCHED
from pipeline.util.side_process import die_with

FINISHED, REFUSED, FAILED = "finished", "refused", "failed"
INTERRUPTED = 130  #: the command's exit status after SIGTERM or Ctrl-C (pipeline.cli)
_TAIL_BYTES = 64 * 1024  #: how much of the log's end an attempt's reason is looked for in


@dataclass(frozen=True)
class Job:
    """One object's ``dataset`` command and where it writes (absolute paths: a Dask worker on
    another machine sees the same shared folders, not our working directory)."""

    name: str
    argv: tuple[str, ...]  #: ``dataset --robot … --object … --run-dir … --dataset-dir …``
    run_dir: str
    dataset_dir: str
    log: str


def run_object(job: Job) -> dict:
    """Run the job's command to its end; what happened, as a row of ``sweep.json``.

    Keys: ``name``, ``status`` (finished, refused, failed), ``reason`` (one line; None when
    finished), ``exit``, ``started`` (epoch seconds), ``cpu_seconds``, ``wall_seconds``.
    """
    log = Path(job.log)
    log.parent.mkdir(parents=True, exist_ok=True)
    command = [sys.executable, "-m", "pipeline", *job.argv]
    started = time.time()
    with open(log, "ab") as out:
        out.write(f"\n=== {time.strftime('%Y-%m-%d %H:%M:%S')} {shlex.join(command)}\n"
                  .encode())
        out.flush()
        offset = out.tell()
        # Unbuffered: the log is current while the object runs, and complete after a kill.
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        child = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=out,
                                 stderr=subprocess.STDOUT, env=env,
                                 preexec_fn=_die_with(os.getpid()))
        try:
            code, usage = _wait(child)
        except BaseException:  # Ctrl-C or SIGTERM of the sweep: let the object save, then go
            try:  # Ctrl-C reached the child too; a SIGTERM of the sweep did not
                child.wait(timeout=2)
            except subprocess.TimeoutExpired:
                child.terminate()
                child.wait()
            raise
    status, reason = verdict(code, _tail(log, offset))
    return {"name": job.name, "status": status, "reason": reason, "exit": code,
            "started": started, "cpu_seconds": round(usage.ru_utime + usage.ru_stime, 2),
            "wall_seconds": round(time.time() - started, 2)}


def _wait(child: subprocess.Popen):
    """The child's exit status and its resource usage (its own and its reaped workers')."""
    _, status, usage = os.wait4(child.pid, 0)
    child.returncode = os.waitstatus_to_exitcode(status)  # Popen must not wait for it again
    return child.returncode, usage


def _die_with(parent: int):
    """A ``preexec_fn`` that has the child SIGTERMed when ``parent`` dies (Linux; elsewhere
    nothing)."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up now, not in the forked child
    return functools.partial(die_with, parent, prctl, INTERRUPTED)


def _tail(log: Path, offset: int) -> list[str]:
    """This attempt's last lines of the log."""
    with open(log, "rb") as handle:
        handle.seek(max(offset, log.stat().st_size - _TAIL_BYTES))
        return handle.read().decode("utf-8", "replace").splitlines()


def verdict(code: int, lines: list[str]) -> tuple[str, str | None]:
    """Status and one-line reason from an attempt's exit status and last log lines."""
    if code == 0:
        return FINISHED, None
    errors = [line[len("error:"):].strip() for line in lines if line.startswith("error:")]
    if code == 2 and errors and NOTHING_SEARCHED in errors[-1]:
        return REFUSED, errors[-1]
    if errors:
        return FAILED, errors[-1]
    if code == INTERRUPTED:
        return FAILED, "interrupted; the next sweep resumes it"
    if code < 0:
        return FAILED, f"killed by {signal.Signals(-code).name}; the next sweep resumes it"
    last = [line.strip() for line in lines if line.strip()]
    return FAILED, f"exit {code}: {last[-1] if last else 'no output'}"
