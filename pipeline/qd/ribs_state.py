"""Exact state export and import for the pyribs pieces the methods use (pyribs 0.12).

pyribs has no state API of its own (it pickles), so this module reads and writes the private
attributes that make a ``GridArchive``, a ``ProximityArchive``, an ``EvolutionStrategyEmitter``
with its CMA-ES optimizer and ranker, and a ``Scheduler`` continue bit for bit: the elites in
their insertion order, the running objective sum and stats (CMA-MAE's soft thresholds are a
stored field), every random generator, the ES's mean, step size, evolution paths and
covariance decomposition. It is the only module that touches pyribs internals; a pyribs
other than the pinned one is refused rather than silently resumed wrong.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import ribs
from ribs.archives import ArchiveBase, GridArchive, ProximityArchive
from ribs.archives._archive_stats import ArchiveStats
from ribs.emitters import EvolutionStrategyEmitter
from ribs.emitters.opt import CMAEvolutionStrategy
from ribs.schedulers import Scheduler
from scipy.spatial import KDTree

from pipeline.qd.state import StateError, array, restore_rng, rng_state

PYRIBS = "0.12.0"  #: the pyribs whose internals this module knows


def _check_pyribs() -> None:
    if ribs.__version__ != PYRIBS:
        raise RuntimeError(f"pipeline.qd.ribs_state knows pyribs {PYRIBS}, not "
                           f"{ribs.__version__}: update it with the pin in pyproject.toml")


def archive_state(archive: ArchiveBase) -> dict:
    """Everything ``archive`` (a ``GridArchive`` or ``ProximityArchive``) holds, as data."""
    _check_pyribs()
    store = archive._store
    rows = np.array(store.occupied_list)  # insertion order: archive.data() follows it
    state = {
        "kind": type(archive).__name__,
        "rng": rng_state(archive._rng),
        "capacity": int(store.capacity),
        "updates": list(store._props["updates"]),
        "rows": rows,
        "fields": {name: arr[rows] for name, arr in store._fields.items()},
        "objective_sum": archive._objective_sum,
        "stats": dataclasses.asdict(archive._stats),
        "best_elite": archive._best_elite,
    }
    if isinstance(archive, ProximityArchive):
        state["novelty_threshold"] = archive._novelty_threshold
        state["itrs_without_novel"] = archive._itrs_without_novel
    return state


def load_archive_state(archive: ArchiveBase, state: dict) -> None:
    """Put ``archive`` (freshly built with the same settings) in the recorded state.

    Raises:
        StateError: the state does not fit this archive.
    """
    _check_pyribs()
    if state.get("kind") != type(archive).__name__:
        raise StateError(f"archive state of a {state.get('kind')}, not a "
                         f"{type(archive).__name__}")
    store = archive._store
    capacity = int(state["capacity"])
    if capacity != store.capacity:
        if not isinstance(archive, ProximityArchive) or capacity < store.capacity:
            raise StateError(f"archive capacity {capacity} does not fit {store.capacity}")
        store.resize(capacity)
    rows = array(state["rows"], dtype=np.int32, shape=(-1,), name="archive rows")
    if len(np.unique(rows)) != len(rows) or (len(rows) and not 0 <= rows.min() <= rows.max()
                                             < capacity):
        raise StateError("archive rows out of range or repeated")
    fields = state["fields"]
    if set(fields) != set(store._fields):
        raise StateError(f"archive fields {sorted(fields)}, expected {sorted(store._fields)}")
    for name, arr in store._fields.items():
        values = array(fields[name], dtype=arr.dtype, shape=(len(rows), *arr.shape[1:]),
                       name=f"archive field {name}")
        arr[rows] = values
    props = store._props
    props["occupied"][:] = False
    props["occupied"][rows] = True
    props["occupied_list"][: len(rows)] = rows
    props["n_occupied"] = len(rows)
    props["updates"] = [int(u) for u in state["updates"]]
    archive._rng = restore_rng(state["rng"])
    archive._objective_sum = state["objective_sum"]
    archive._stats = ArchiveStats(**state["stats"])
    archive._best_elite = state["best_elite"]
    if isinstance(archive, ProximityArchive):
        archive._novelty_threshold = state["novelty_threshold"]
        archive._itrs_without_novel = state["itrs_without_novel"]
        archive._cur_kd_tree = KDTree(store.data("measures"), **archive._kdtree_kwargs)
    elif not isinstance(archive, GridArchive):
        raise StateError(f"no state import for a {type(archive).__name__}")


def _optimizer_state(opt: CMAEvolutionStrategy) -> dict:
    cov = opt.cov
    return {"rng": rng_state(opt._rng), "current_eval": opt.current_eval, "mean": opt.mean,
            "sigma": opt.sigma, "pc": opt.pc, "ps": opt.ps, "solutions": opt._solutions,
            "cov": {"cov": cov.cov, "eigenbasis": cov.eigenbasis,
                    "eigenvalues": cov.eigenvalues, "condition_number": cov.condition_number,
                    "invsqrt": cov.invsqrt, "updated_eval": cov.updated_eval}}


def _load_optimizer_state(opt: CMAEvolutionStrategy, state: dict) -> None:
    n = opt.solution_dim
    opt._rng = restore_rng(state["rng"])
    opt.current_eval = int(state["current_eval"])
    opt.sigma = state["sigma"]
    for name in ("mean", "pc", "ps"):
        setattr(opt, name, array(state[name], dtype=opt.dtype, shape=(n,), name=name))
    solutions = state["solutions"]
    opt._solutions = None if solutions is None else array(
        solutions, dtype=opt.dtype, shape=(-1, n), name="solutions")
    cov = state["cov"]
    for name in ("cov", "eigenbasis", "invsqrt"):
        setattr(opt.cov, name, array(cov[name], dtype=opt.dtype, shape=(n, n), name=name))
    opt.cov.eigenvalues = array(cov["eigenvalues"], dtype=opt.dtype, shape=(n,),
                                name="eigenvalues")
    opt.cov.condition_number = cov["condition_number"]
    opt.cov.updated_eval = int(cov["updated_eval"])


def emitter_state(emitter: EvolutionStrategyEmitter) -> dict:
    """A CMA-ES ``EvolutionStrategyEmitter``'s iteration counters, optimizer and ranker RNG."""
    _check_pyribs()
    if not isinstance(emitter._opt, CMAEvolutionStrategy):
        raise TypeError(f"no state export for a {type(emitter._opt).__name__} optimizer")
    return {"itrs": emitter._itrs, "restarts": emitter._restarts,
            "opt": _optimizer_state(emitter._opt), "ranker_rng": rng_state(emitter._ranker._rng)}


def load_emitter_state(emitter: EvolutionStrategyEmitter, state: dict) -> None:
    """Put ``emitter`` (built with the same settings) in the recorded state.

    Raises:
        StateError: the state does not fit this emitter.
    """
    _check_pyribs()
    emitter._itrs, emitter._restarts = int(state["itrs"]), int(state["restarts"])
    _load_optimizer_state(emitter._opt, state["opt"])
    emitter._ranker._rng = restore_rng(state["ranker_rng"])


def scheduler_state(scheduler: Scheduler) -> dict:
    """A ``Scheduler``'s call-order state, pending solutions and its emitters' states."""
    _check_pyribs()
    pending = scheduler._cur_solutions
    return {"last_called": scheduler._last_called,
            "solutions": pending if isinstance(pending, np.ndarray) else None,
            "num_emitted": list(scheduler._num_emitted),
            "emitters": [emitter_state(e) for e in scheduler.emitters]}


def load_scheduler_state(scheduler: Scheduler, state: dict) -> None:
    """Put ``scheduler`` (built with the same emitters) in the recorded state.

    Raises:
        StateError: the state does not fit this scheduler.
    """
    _check_pyribs()
    if len(state["emitters"]) != len(scheduler.emitters):
        raise StateError(f"{len(state['emitters'])} emitter states for "
                         f"{len(scheduler.emitters)} emitters")
    if state["last_called"] not in (None, "ask", "tell"):
        raise StateError(f"bad scheduler state {state['last_called']!r}")
    scheduler._last_called = state["last_called"]
    solutions = state["solutions"]
    scheduler._cur_solutions = [] if solutions is None else array(
        solutions, shape=(-1, scheduler._solution_dim), name="scheduler solutions")
    scheduler._num_emitted = [None if n is None else int(n) for n in state["num_emitted"]]
    for emitter, emitter_data in zip(scheduler.emitters, state["emitters"], strict=True):
        load_emitter_state(emitter, emitter_data)
