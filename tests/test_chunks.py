"""The one chunked-evaluation loop: chunks in order from where a resumed run stands, a callback
after each, the executor closed however the loop ends."""

from __future__ import annotations

import pytest

import pipeline.core.chunks as chunks
from pipeline.core.executors import SerialExecutor, WorldTask
from pipeline.core.stage import Execution


class Doubles(WorldTask):
    """No world: each item's result is twice the item."""

    def __init__(self) -> None:
        super().__init__("kuka_wsg50", {})

    def __call__(self, items) -> list:
        return [2 * i for i in items]


def test_chunks_go_out_in_order_from_done_and_each_is_committed_before_the_next():
    seen = []
    chunks.evaluate_in_chunks(Execution("serial"), Doubles(), list(range(10)), done=3, size=4,
                              after=lambda chunk, results: seen.append((list(chunk), results)))
    assert seen == [([3, 4, 5, 6], [6, 8, 10, 12]), ([7, 8, 9], [14, 16, 18])]


def test_nothing_goes_out_when_everything_is_done():
    seen = []
    chunks.evaluate_in_chunks(Execution("serial"), Doubles(), [1, 2], done=2, size=4,
                              after=lambda *a: seen.append(a))
    assert seen == []


def test_the_executor_is_closed_when_a_callback_is_interrupted(monkeypatch):
    closed = []

    class Closing(SerialExecutor):
        def close(self) -> None:
            closed.append(True)

    monkeypatch.setattr(chunks, "make_executor", lambda kind, task, *a: Closing(task))

    def interrupted(chunk, results):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        chunks.evaluate_in_chunks(Execution("serial"), Doubles(), [1, 2, 3], done=0, size=2,
                                  after=interrupted)
    assert closed == [True]


def test_a_log_file_gets_a_line_per_redraw_not_one_more_per_postfix(monkeypatch):
    # Written to a file, the bar prints at most every LOG_INTERVAL s; a postfix that forced its
    # own redraw printed a second line for every chunk (a search's log: two per generation).
    import io
    import sys

    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    chunks.evaluate_in_chunks(Execution("serial"), Doubles(), list(range(40)), done=0, size=2,
                              after=lambda chunk, results: {"last": results[-1]}, desc="replay")
    lines = log.getvalue().splitlines()
    assert 1 <= len(lines) <= 3, lines  # the first and the last state: far under 10 s
    assert "40/40" in lines[-1] and "last=78" in lines[-1]
