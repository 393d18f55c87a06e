"""Where evaluations run: serially, in persistent local worker processes, or on Dask.

All executors take a list of items (genomes) and return the task's results in the same order;
evaluation is deterministic, so the archive does not depend on the executor or the number of
workers. Each worker holds its own pybullet client and scene for its whole life. Every executor
is a context manager: ``with make_executor(...) as executor:`` closes it however the block ends.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import traceback
from multiprocessing.connection import wait

from pipeline.sim.evaluation import EvalResult
from pipeline.sim.fidelity import FULL, Fidelity
from pipeline.util.errors import UserError

EXECUTORS = ("serial", "processes", "dask")
MAX_RETRIES = 3  #: times a batch is re-sent after its worker died


class WorldTask:
    """Work on one robot and object; the scene is built on first use, in whichever process runs
    the task, and kept for the life of that process. Subclasses define ``run(world, items)``."""

    def __init__(self, robot: str, manifest: dict, fidelity: Fidelity = FULL,
                 closing: str = "touch") -> None:
        self.robot, self.manifest, self.fidelity = robot, manifest, fidelity
        self.closing = closing  #: what closes the hand (``pipeline.sim.evaluation.CLOSINGS``)
        self._world = None

    def __getstate__(self) -> dict:  # every option travels; the scene is built where it runs
        return {**self.__dict__, "_world": None}

    def __call__(self, items) -> list:
        if self._world is None:
            from pipeline.objects.assets import asset_from_manifest
            from pipeline.sim.robot_config import load_robot_config
            from pipeline.sim.scene import World

            self._world = World(load_robot_config(self.robot), asset_from_manifest(self.manifest),
                                fidelity=self.fidelity)
        return self.run(self._world, items)

    def run(self, world, items) -> list:
        raise NotImplementedError

    def close(self) -> None:  # the scene this process built (a next call builds it again)
        if self._world is not None:
            self._world.close()
            self._world = None


class EvaluateTask(WorldTask):
    """Genomes → :class:`EvalResult` (the search's evaluation), at the task's fidelity: its
    solver iterations and its early-stop rules (``pipeline.sim.stopping``: ``exact`` gives every
    genome the result it would have without early stops; ``outcome`` is faster and judges
    validity only up to the stop). With ``record_successes``, successes keep their trajectories
    (``pipeline.core.search_records``), dropped here for the rest, before they cross a pipe."""

    def __init__(self, robot: str, manifest: dict, fidelity: Fidelity = FULL,
                 closing: str = "touch", record_successes: bool = False) -> None:
        super().__init__(robot, manifest, fidelity, closing)
        self.record_successes = record_successes

    def run(self, world, items) -> list[EvalResult]:
        from pipeline.sim.evaluation import evaluate

        results = [evaluate(world, g, stopping=self.fidelity.stopping, closing=self.closing,
                            record=self.record_successes) for g in items]
        for result in (r for r in results if not r.success):
            result.trajectory = None
        return results


class Executor:
    """What every executor is: ``map(items)`` in order, ``close()``, and a context manager that
    closes it on leaving (an interrupt or an error included)."""

    workers: int

    def map(self, items) -> list:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SerialExecutor(Executor):
    """Evaluate in this process (tests, debugging)."""

    workers = 1

    def __init__(self, task: WorldTask) -> None:
        self._task = task

    def map(self, items) -> list:
        return self._task(items)

    def close(self) -> None:
        self._task.close()


def _worker_main(task: WorldTask, conn) -> None:
    try:
        while True:
            message = conn.recv()
            if message is None:
                return
            batch_id, genomes = message
            try:
                conn.send((batch_id, task(genomes), None))
            except Exception:  # a bug, not a crash: report it instead of dying and being retried
                conn.send((batch_id, None, traceback.format_exc()))
    except (KeyboardInterrupt, EOFError, BrokenPipeError):
        # Ctrl-C reaches the whole process group, and the parent saves the run; a gone parent
        # closes the pipe. Either way, stop without a traceback per worker.
        return


class ProcessExecutor(Executor):
    """Persistent local worker processes; genomes go out in batches.

    A worker that dies mid-batch is replaced and its batch sent again, so nothing is lost or
    counted twice (results are keyed by batch, and only the batch's first answer is kept).
    """

    def __init__(self, task: WorldTask, workers: int | None = None, batch_size: int = 10) -> None:
        self.task = task
        self.workers = workers or os.cpu_count() or 1
        self.batch_size = batch_size
        self._ctx = mp.get_context("spawn")  # no fork: pybullet clients must not be shared
        self._procs: list = [None] * self.workers
        self._conns: list = [None] * self.workers
        self.restarts = 0
        for slot in range(self.workers):
            self._start(slot)

    def _start(self, slot: int) -> None:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker_main, args=(self.task, child),
                                 daemon=True, name=f"qdgrasp-worker-{slot}")
        proc.start()
        child.close()
        self._procs[slot], self._conns[slot] = proc, parent

    def worker_pids(self) -> list[int]:
        return [p.pid for p in self._procs]

    def map(self, items) -> list:
        batches = [items[i:i + self.batch_size] for i in range(0, len(items), self.batch_size)]
        results: dict[int, list] = {}
        pending = list(range(len(batches)))[::-1]
        busy: dict[int, int] = {}  # slot -> batch id
        deaths: dict[int, int] = {}  # batch id -> workers lost while running it

        def dispatch(slot: int) -> None:
            if pending:
                batch_id = pending.pop()
                busy[slot] = batch_id
                self._conns[slot].send((batch_id, batches[batch_id]))

        for slot in range(self.workers):
            dispatch(slot)
        while busy:
            ready = wait([self._conns[s] for s in busy] + [self._procs[s].sentinel for s in busy])
            for slot in list(busy):
                conn, proc = self._conns[slot], self._procs[slot]
                if conn in ready and conn.poll():
                    try:
                        batch_id, batch_results, error = conn.recv()
                    except (EOFError, OSError):
                        batch_id, batch_results, error = None, None, None
                    if error is not None:
                        raise RuntimeError(f"evaluation failed in worker {slot}:\n{error}")
                    if batch_results is not None:
                        results.setdefault(batch_id, batch_results)
                        del busy[slot]
                        dispatch(slot)
                        continue
                if not proc.is_alive():
                    # The worker died with this batch: replace it and send the batch again.
                    batch_id = busy.pop(slot)
                    deaths[batch_id] = deaths.get(batch_id, 0) + 1
                    if deaths[batch_id] > MAX_RETRIES:
                        raise RuntimeError(f"batch {batch_id} killed {MAX_RETRIES + 1} workers "
                                           f"(exit code {proc.exitcode}); giving up")
                    pending.append(batch_id)
                    self.restarts += 1
                    self._start(slot)
                    dispatch(slot)
        return [r for batch_id in range(len(batches)) for r in results[batch_id]]

    def close(self) -> None:
        for conn, proc in zip(self._conns, self._procs, strict=True):
            with contextlib.suppress(OSError):
                conn.send(None)
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()


class DaskExecutor(Executor):
    """Dask distributed: an existing scheduler (``tcp://host:port``) or a LocalCluster.

    Each task evaluates a batch; every Dask worker process keeps its scene between tasks.
    Dask re-runs the tasks of a worker that dies.
    """

    def __init__(self, task: WorldTask, workers: int | None = None,
                 scheduler: str | None = None, batch_size: int = 10) -> None:
        self.batch_size = batch_size
        self._client, self._cluster = dask_client(workers, scheduler)
        self.workers = len(self._client.scheduler_info()["workers"])
        self.task = task

    def map(self, items) -> list:
        batches = [items[i:i + self.batch_size] for i in range(0, len(items), self.batch_size)]
        futures = self._client.map(_dask_run, [self.task] * len(batches), batches,
                                   pure=False, retries=MAX_RETRIES)
        return [r for batch in self._client.gather(futures) for r in batch]

    def close(self) -> None:
        close_dask(self._client, self._cluster)


def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client of the scheduler at ``scheduler``, or of a new LocalCluster of ``workers``
    single-threaded worker processes (default: one per core); returns ``(client, cluster)``,
    cluster None for an existing scheduler. ``close_dask`` closes both.

    Raises:
        UserError: dask[distributed] is not installed, or the scheduler cannot be reached.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise UserError("the dask executor needs dask[distributed]: "
                        "pip install 'dask[distributed]'") from None
    cluster = None
    try:
        if scheduler:
            return Client(scheduler, timeout="5s"), None
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=None)
        return Client(cluster), cluster
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise UserError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None


def close_dask(client, cluster) -> None:
    """Close what ``dask_client`` opened."""
    client.close()
    if cluster is not None:
        cluster.close()


_DASK_WORLDS: dict = {}


def _dask_run(task: WorldTask, items) -> list:
    # Keep one scene per worker process across tasks. Each task arrives freshly unpickled and is
    # the one that runs, so its options (e.g. a replay's cameras) are always the current ones.
    scene = (task.robot, task.manifest["urdf"])
    task._world = _DASK_WORLDS.get(scene)
    results = task(items)
    _DASK_WORLDS[scene] = task._world
    return results


def make_executor(kind: str, task: WorldTask, workers: int | None = None,
                  scheduler: str | None = None) -> Executor:
    """Build an executor by name (a context manager: ``with make_executor(...) as ex:``).

    Raises:
        UserError: unknown executor, non-positive worker count, unreachable scheduler.
    """
    if kind not in EXECUTORS:
        raise UserError(f"unknown executor '{kind}'; available: {', '.join(EXECUTORS)}")
    if workers is not None and workers <= 0:
        raise UserError(f"--workers must be at least 1, got {workers}")
    if kind == "serial":
        return SerialExecutor(task)
    if kind == "processes":
        return ProcessExecutor(task, workers)
    return DaskExecutor(task, workers, scheduler)
