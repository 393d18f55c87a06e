"""Executors give bit-identical results; a worker killed mid-batch is replaced, nothing lost."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline.core.executors import (
    DaskExecutor,
    EvaluateTask,
    ProcessExecutor,
    SerialExecutor,
    WorldTask,
)
from pipeline.objects.assets import ingest_object
from pipeline.sim.robot_config import load_robot_config


def _setup():
    cfg = load_robot_config("kuka_wsg50")
    manifest = ingest_object("power_drill", robot=cfg, log=lambda *a: None)
    genomes = np.random.default_rng(7).uniform(-1, 1, (6, cfg.genome_size))
    return manifest, genomes


def _dicts(results):
    return [r.to_dict() for r in results]


@pytest.mark.slow
def test_serial_processes_and_dask_agree_bit_for_bit():
    manifest, genomes = _setup()
    serial = _dicts(SerialExecutor(EvaluateTask("kuka_wsg50", manifest)).map(genomes))
    pool = ProcessExecutor(EvaluateTask("kuka_wsg50", manifest), workers=2, batch_size=2)
    try:
        assert _dicts(pool.map(genomes)) == serial
    finally:
        pool.close()
    dask = DaskExecutor(EvaluateTask("kuka_wsg50", manifest), workers=1, batch_size=3)
    try:
        assert _dicts(dask.map(genomes)) == serial
    finally:
        dask.close()


class _StallsOnce(EvaluateTask):
    """Evaluates as usual, except that the first call anywhere marks ``marker`` and then
    stalls until its process is killed: the batch is certainly in flight."""

    def __init__(self, robot: str, manifest: dict, marker: Path) -> None:
        super().__init__(robot, manifest)
        self.marker = str(marker)

    def __getstate__(self) -> dict:
        return {**super().__getstate__(), "marker": self.marker}

    def __call__(self, items) -> list:
        try:
            with open(self.marker, "x"):  # only one process ever creates it
                pass
        except FileExistsError:
            return super().__call__(items)
        time.sleep(600)  # killed long before
        raise AssertionError("the stalled worker was not killed")


@pytest.mark.slow
def test_a_worker_killed_mid_batch_is_replaced_and_its_batch_rerun(tmp_path):
    manifest, genomes = _setup()
    serial = _dicts(SerialExecutor(EvaluateTask("kuka_wsg50", manifest)).map(genomes))
    marker = tmp_path / "in_flight"
    pool = ProcessExecutor(_StallsOnce("kuka_wsg50", manifest, marker), workers=1,
                           batch_size=len(genomes))
    out = {}
    try:
        victim = pool.worker_pids()[0]
        thread = threading.Thread(target=lambda: out.update(results=pool.map(genomes)))
        thread.start()
        deadline = time.monotonic() + 120
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert marker.exists(), "the worker never started its batch"
        os.kill(victim, signal.SIGKILL)  # the only batch is in flight: the worker stalls on it
        thread.join(timeout=120)
        assert pool.restarts == 1 and victim not in pool.worker_pids()
        assert _dicts(out["results"]) == serial  # all there, none twice, same values
    finally:
        pool.close()


def test_an_exception_in_a_worker_is_reported_not_retried_forever():
    import pytest

    manifest, _ = _setup()
    pool = ProcessExecutor(EvaluateTask("kuka_wsg50", manifest), workers=1)
    try:
        with pytest.raises(RuntimeError, match="genome must have shape"):
            pool.map(np.zeros((2, 5)))  # wrong genome size: a bug, reported with its traceback
        assert pool.restarts == 0
    finally:
        pool.close()


class _Tagged(WorldTask):
    """Reports its own option and which scene it ran in."""

    def __init__(self, robot: str, manifest: dict, tag: str) -> None:
        super().__init__(robot, manifest)
        self.tag = tag

    def __getstate__(self) -> dict:
        return {**super().__getstate__(), "tag": self.tag}

    def run(self, world, items) -> list:
        return [(self.tag, id(world)) for _ in items]


def test_a_dask_worker_keeps_its_scene_but_runs_each_tasks_own_options():
    import pickle

    from pipeline.core.executors import _dask_run

    manifest, _ = _setup()
    # As Dask delivers them: freshly unpickled, one after the other in the same worker process.
    first = _dask_run(pickle.loads(pickle.dumps(_Tagged("kuka_wsg50", manifest, "a"))), [0])
    second = _dask_run(pickle.loads(pickle.dumps(_Tagged("kuka_wsg50", manifest, "b"))), [0])
    assert first[0][0] == "a" and second[0][0] == "b"  # not the first task's options again
    assert first[0][1] == second[0][1]  # the scene was built once


def test_an_evaluate_task_takes_its_fidelity_and_stopping_rule_to_the_workers():
    import pickle

    from pipeline.sim.fidelity import Fidelity, fidelity

    task = pickle.loads(pickle.dumps(EvaluateTask("kuka_wsg50", {}, fidelity("fast"),
                                                  record_successes=True)))
    assert task.fidelity == fidelity("fast") and task._world is None
    assert task.record_successes and not EvaluateTask("kuka_wsg50", {}).record_successes
    assert task.fidelity.stopping == "outcome"
    assert EvaluateTask("kuka_wsg50", {}).fidelity.stopping == "exact"
    with pytest.raises(ValueError, match="stopping"):
        Fidelity("odd", stopping="sometimes")
