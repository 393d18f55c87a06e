"""Chunked evaluation, the one loop of every stage that evaluates: an executor where the run's
``Execution`` says, a progress bar, and both closed however the work ends (an interrupt, a full
disk, a bug). Difficulty and replay evaluate a list they know in advance, chunk by chunk,
committing each chunk before the next (``evaluate_in_chunks``); generate's chunks are the
search's generations, asked one at a time by ``pipeline.qd.generation.run_generation``, which
checkpoints between them (``evaluating`` gives it the executor and the bar).

Neither the executor nor the chunk size changes a result: chunks go out in order, and each
item's evaluation depends only on the item."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from tqdm import tqdm

from pipeline.core.executors import Executor, WorldTask, make_executor
from pipeline.core.stage import Execution
from pipeline.util.progress import progress


@contextmanager
def evaluating(execution: Execution, task: WorldTask, *, total: int, done: int = 0,
               unit: str = "eval", desc: str | None = None) -> Iterator[tuple[Executor, tqdm]]:
    """An executor for ``task`` and a progress bar standing at ``done`` of ``total``; the bar
    is closed first, then the executor, on leaving the block.

    Raises:
        UserError: an unknown executor or an unreachable scheduler (``make_executor``).
    """
    with make_executor(execution.executor, task, execution.workers,
                       execution.scheduler) as executor, \
            progress(total=total, initial=done, unit=unit, desc=desc, dynamic_ncols=True) as bar:
        yield executor, bar


def evaluate_in_chunks(execution: Execution, task: WorldTask, items: Sequence, *, done: int,
                       size: int, after: Callable[[Sequence, list], dict | None],
                       unit: str = "eval", desc: str | None = None,
                       until: Callable[[], bool] | None = None) -> None:
    """Evaluate ``items[done:]`` ``size`` at a time, in order. After each chunk,
    ``after(chunk, results)`` commits it (a progress file, a chunk file) before the next one
    goes out, so an interrupt loses at most the chunk in flight; what it returns, if anything,
    is shown beside the bar. ``until()``, checked before each chunk, ends it early."""
    with evaluating(execution, task, total=len(items), done=done, unit=unit,
                    desc=desc) as (executor, bar):
        for start in range(done, len(items), size):
            if until is not None and until():
                break
            chunk = items[start:start + size]
            postfix = after(chunk, executor.map(chunk))
            if postfix:  # shown by the update's redraw: one line per redraw in a log file
                bar.set_postfix(**postfix, refresh=False)
            bar.update(len(chunk))
