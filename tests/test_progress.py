"""Progress bars in a log file: lines, a few of them, not thousands of in-place redraws."""

from __future__ import annotations

import io
import sys

from pipeline.util import progress as module


def test_a_bar_written_to_a_file_prints_lines_not_redraws(monkeypatch):
    log = io.StringIO()  # not a terminal, as a nohup or CI log is not
    monkeypatch.setattr(sys, "stderr", log)
    with module.progress(total=2352, unit="episode", desc="export") as bar:
        for _ in range(2352):
            bar.update()
    text = log.getvalue()
    lines = text.splitlines()
    assert "\r" not in text
    # The first and the last state (the loop is far shorter than LOG_INTERVAL): two lines.
    assert 1 <= len(lines) <= 3, lines
    assert lines[-1].startswith("export: 100%") and "2352/2352" in lines[-1]


def test_terminal_only_bars_stay_out_of_a_log(monkeypatch):
    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    with module.progress(total=4, desc="ingest", disable=None) as bar:
        bar.update(4)
    assert log.getvalue() == ""
