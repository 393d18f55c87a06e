"""``pipeline.util.side_process``: a function in a spawned process, its value, ticks and
errors brought back, and no child left running."""

from __future__ import annotations

import os
import time

import pytest

from pipeline.util.errors import UserError
from pipeline.util.side_process import SideProcess


def _count(n: int, tick) -> int:
    for _ in range(n):
        tick()
    return os.getpid()


def _refuse(message: str, tick) -> None:
    raise UserError(message)


def _crash(tick) -> None:
    raise ValueError("a bug in the child")


def _die(tick) -> None:
    os._exit(3)


def _sleep(tick) -> None:
    time.sleep(60)


def test_returns_the_value_and_every_tick_from_another_process():
    heard = []
    with SideProcess(_count, 25) as side:
        pid = side.result(heard.append)
    assert pid != os.getpid()
    assert sum(heard) == 25


def test_a_user_error_comes_back_as_one():
    with SideProcess(_refuse, "no space left on /data") as side, \
            pytest.raises(UserError, match="^no space left on /data$"):
        side.result()


def test_a_bug_comes_back_with_the_childs_traceback():
    with SideProcess(_crash) as side, pytest.raises(RuntimeError) as caught:
        side.result()
    assert "ValueError: a bug in the child" in str(caught.value)
    assert "_crash" in str(caught.value)


def test_a_child_that_dies_without_a_word_is_an_error():
    with SideProcess(_die) as side, pytest.raises(RuntimeError, match="exit code 3"):
        side.result()


def test_leaving_the_block_ends_a_child_still_running():
    with SideProcess(_sleep) as side:
        process = side._process
    assert not process.is_alive()


def _side_by_default(n: int, answers) -> None:
    from pipeline.formats.bundle import side_by_default

    answers.put(side_by_default(n))


def test_export_starts_no_side_process_inside_a_daemonic_one():
    import multiprocessing as mp

    from pipeline.formats.bundle import SIDE_FROM, side_by_default

    assert not side_by_default(SIDE_FROM - 1)
    assert side_by_default(SIDE_FROM) == ((os.cpu_count() or 1) > 1)
    ctx = mp.get_context("spawn")
    answers = ctx.Queue()
    worker = ctx.Process(target=_side_by_default, args=(SIDE_FROM, answers), daemon=True)
    worker.start()
    assert answers.get(timeout=120) is False
    worker.join()


def test_the_child_dies_with_its_parent(tmp_path):
    # kill -9 of the export's process must not leave its side process writing on.
    import signal
    import subprocess
    import sys

    script = ("import sys, time\n"
              "from pipeline.util.side_process import SideProcess\n"
              "from tests.test_side_process import _sleep\n"
              "side = SideProcess(_sleep)\n"
              "print(side.pid, flush=True)\n"
              "time.sleep(60)\n")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    for _ in range(200):
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            return
        if _zombie(child):
            return
        time.sleep(0.05)
    os.kill(child, signal.SIGKILL)
    raise AssertionError("the side process outlived its parent")


def _zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True
