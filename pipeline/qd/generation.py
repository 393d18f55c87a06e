"""The generate loop: ask → evaluate (executor) → tell, with metrics and crash-safe checkpoints.

State (method with its archive and RNGs, outcome tracker, metrics rows) is pickled atomically
every ``checkpoint_every`` evaluations at generation boundaries. After a crash or ``kill -9``,
rerunning resumes from the last checkpoint; because evaluation is deterministic and every RNG is
in the checkpoint, the final archives equal those of an uninterrupted run. An interrupt (Ctrl-C,
or SIGTERM, which the CLI turns into one) loses less: the state after the last completed
generation is kept in memory and written before the interrupt goes on.
"""

from __future__ import annotations

import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.atomic import write_bytes
from pipeline.qd.archives import grid_archive
from pipeline.qd.metrics import Tracker
from pipeline.qd.results import Batch

CHECKPOINT = "checkpoint.pkl"
# 2: the NS family's archive rule, CMA-MAE/CMA-ES emitter rules and ME-nov-* parents changed;
# a search pickled before would resume with the old behaviour under the new method's name.
CHECKPOINT_FORMAT = 2


@dataclass
class GenerationState:
    config_hash: str
    method: object
    tracker: Tracker
    rows: list = field(default_factory=list)
    wall_seconds: float = 0.0
    format: int = CHECKPOINT_FORMAT
    # True when the budget cut the last asked generation short: continuing such a run to a larger
    # budget then differs from a run started with that budget. None: a checkpoint written before
    # this was recorded (the dataclass default is what unpickling an older state reads).
    truncated: bool | None = None
    # (evaluations, exact) for every time a finished run was continued to a larger budget.
    extensions: tuple = ()
    budget: int | None = None  # the budget this run is heading for
    # The upstream stages' configs it was searched under (runner.upstream_sha256): a checkpoint
    # made on another object must not be resumed. None: not recorded (an older checkpoint).
    upstream: str | None = None

    @property
    def evaluations(self) -> int:
        return self.tracker.evaluations


def new_state(config_hash: str, method, robot_config, seed: int) -> GenerationState:
    return GenerationState(config_hash, method, Tracker(grid_archive(robot_config, seed=seed)))


def load_checkpoint(folder: Path) -> GenerationState | None:
    path = Path(folder) / CHECKPOINT
    if not path.exists():
        return None
    with open(path, "rb") as handle:
        try:
            state = pickle.load(handle)
        except (AttributeError, ModuleNotFoundError):  # a class the current code no longer has
            return None
    if getattr(state, "format", None) != CHECKPOINT_FORMAT or not _current(state.method):
        return None
    return state


def _current(method) -> bool:
    """Whether ``method`` was pickled by the current implementation of its class. A method
    class whose search changes raises its ``STATE_VERSION`` (its instances record theirs as
    ``state_version``), so only its own older checkpoints start over, not every method's."""
    return getattr(method, "state_version", 1) == getattr(type(method), "STATE_VERSION", 1)


def extend(state: GenerationState, config_hash: str) -> None:
    """Let a finished run go on under the config (hash) of a larger budget."""
    exact = None if state.truncated is None else not state.truncated
    state.extensions = (*state.extensions, (state.evaluations, exact))
    state.config_hash = config_hash


def _save_checkpoint(folder: Path, pickled_state: bytes) -> None:
    write_bytes(Path(folder) / CHECKPOINT, pickled_state)


def run_generation(state: GenerationState, executor, budget: int, folder: Path, *,
                   checkpoint_every: int = 500,
                   progress: Callable[[GenerationState, float], None] | None = None
                   ) -> GenerationState:
    """Run until ``budget`` evaluations, checkpointing into ``folder``."""
    last_checkpoint = state.evaluations
    # (evaluations, pickled state) after the last completed generation. An interrupt can land
    # mid-generation, after ask() has moved the RNGs, so only this copy is safe to save then.
    snapshot: tuple[int, bytes] | None = None
    try:
        while state.evaluations < budget:
            started = time.perf_counter()
            asked = np.asarray(state.method.ask())
            genomes = asked[: budget - state.evaluations]
            state.truncated = len(genomes) < len(asked)
            batch = Batch.from_results(genomes, executor.map(genomes))
            state.method.tell(batch)
            state.tracker.add(batch)
            state.rows.append(state.tracker.row())
            elapsed = time.perf_counter() - started
            state.wall_seconds += elapsed
            snapshot = (state.evaluations, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))
            if (state.evaluations - last_checkpoint >= checkpoint_every
                    or state.evaluations >= budget):
                _save_checkpoint(folder, snapshot[1])
                last_checkpoint = state.evaluations
            if progress is not None:
                progress(state, len(batch) / max(elapsed, 1e-9))
    except BaseException:  # Ctrl-C, SIGTERM, or a crash: the last generation is consistent
        if snapshot is not None and snapshot[0] > last_checkpoint:
            _save_checkpoint(folder, snapshot[1])
        raise
    return state
