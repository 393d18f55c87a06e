"""The generate loop: ask → evaluate (executor) → tell, with metrics and crash-safe checkpoints.

Every ``checkpoint_every`` evaluations, at a generation boundary, the state (the method's
``state_dict``, the outcome tracker, the metrics rows, the run's bookkeeping) is written
atomically to ``checkpoint.npz``: data only (``pipeline.qd.state``: JSON and arrays in one npz,
read with ``allow_pickle=False``), never code. After a crash or ``kill -9``, rerunning resumes
from the last checkpoint; because evaluation is deterministic and every RNG is in the
checkpoint, the final archives equal those of an uninterrupted run. An interrupt (Ctrl-C, or
SIGTERM, which the CLI turns into one) loses less: the state after the last completed
generation is kept in memory and written before the interrupt goes on.

A ``checkpoint.pkl`` of older versions is never unpickled (it could run code): it is refused
with a line that says how to start over. So is a truncated, damaged or foreign checkpoint.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.qd.archives import grid_archive
from pipeline.qd.base import Method
from pipeline.qd.metrics import Tracker
from pipeline.qd.results import Batch
from pipeline.qd.state import StateError, pack, unpack
from pipeline.util.atomic import write_bytes
from pipeline.util.disk import DiskError
from pipeline.util.errors import UserError

CHECKPOINT = "checkpoint.npz"
LEGACY_CHECKPOINT = "checkpoint.pkl"  #: formats 1 and 2 (pickles): refused, never loaded
KIND = "qd-grasp generate checkpoint"
# 3: data only (JSON + arrays in one npz). 2: the NS family's archive rule, CMA-MAE/CMA-ES
# emitter rules and ME-nov-* parents changed. 1 and 2 were pickles.
CHECKPOINT_FORMAT = 3
START_OVER = "pass --force generate to start the search over"


class CheckpointError(UserError):
    """A checkpoint that cannot be resumed from; the message names the file and the way out."""


@dataclass
class GenerationState:
    config_hash: str
    method: Method
    tracker: Tracker
    rows: list = field(default_factory=list)
    wall_seconds: float = 0.0
    # True when the budget cut the last asked generation short: continuing such a run to a larger
    # budget then differs from a run started with that budget.
    truncated: bool | None = None
    # (evaluations, exact) for every time a finished run was continued to a larger budget.
    extensions: tuple = ()
    budget: int | None = None  # the budget this run is heading for
    # The upstream stages' configs it was searched under (runner.upstream_sha256): a checkpoint
    # made on another object must not be resumed. None: not recorded.
    upstream: str | None = None

    @property
    def evaluations(self) -> int:
        """Evaluations done so far."""
        return self.tracker.evaluations

    def to_tree(self) -> dict:
        """The whole state as plain data (see ``pipeline.qd.state``)."""
        return {"kind": KIND, "format": CHECKPOINT_FORMAT, "config_hash": self.config_hash,
                "evaluations": self.evaluations, "rows": list(self.rows),
                "wall_seconds": self.wall_seconds, "truncated": self.truncated,
                "extensions": [list(e) for e in self.extensions], "budget": self.budget,
                "upstream": self.upstream, "method": self.method.state_dict(),
                "tracker": self.tracker.state_dict()}


def new_state(config_hash: str, method: Method, robot_config, seed: int) -> GenerationState:
    """A run that has not evaluated anything yet."""
    return GenerationState(config_hash, method, Tracker(grid_archive(robot_config, seed=seed)))


@dataclass(frozen=True)
class Checkpoint:
    """What a checkpoint file holds, read but not yet applied (see ``restore``)."""

    path: Path
    tree: dict

    @property
    def config_hash(self) -> str:
        """Hash of the stage config the run was searched under."""
        return self.tree["config_hash"]

    @property
    def evaluations(self) -> int:
        """Evaluations done when it was written."""
        return self.tree["evaluations"]

    @property
    def truncated(self) -> bool | None:
        """Whether the budget cut its last generation short."""
        return self.tree["truncated"]

    @property
    def budget(self) -> int | None:
        """The budget the run was heading for."""
        return self.tree["budget"]

    @property
    def upstream(self) -> str | None:
        """Hash of the upstream stages it was searched on (None: not recorded)."""
        return self.tree["upstream"]

    def current(self, method: Method) -> bool:
        """False when the checkpoint is of ``method`` as an older version of its class searched
        (that class raised its ``STATE_VERSION`` since), or of an older checkpoint format."""
        saved = self.tree["method"]
        older_method = saved["name"] == method.name and saved["version"] != method.STATE_VERSION
        return self.tree["format"] == CHECKPOINT_FORMAT and not older_method

    def restore(self, fresh: GenerationState) -> GenerationState:
        """``fresh`` (a new state of the same config) put in the checkpoint's state.

        Raises:
            CheckpointError: the checkpoint does not fit (another method, malformed data).
        """
        tree = self.tree
        try:
            fresh.method.load_state_dict(tree["method"])
            fresh.tracker.load_state_dict(tree["tracker"])
            extensions = tuple((int(e), None if x is None else bool(x))
                               for e, x in tree["extensions"])
        except (StateError, KeyError, TypeError, ValueError) as exc:
            raise _unusable(self.path, str(exc)) from None
        fresh.config_hash, fresh.rows = tree["config_hash"], list(tree["rows"])
        fresh.wall_seconds, fresh.truncated = float(tree["wall_seconds"]), tree["truncated"]
        fresh.extensions, fresh.budget = extensions, tree["budget"]
        fresh.upstream = tree["upstream"]
        return fresh


def _unusable(path: Path, why: str) -> CheckpointError:
    why = " ".join(why.split())[:200]  # one line, whatever the exception said
    return CheckpointError(f"{path} cannot be resumed from ({why}); {START_OVER}")


def load_checkpoint(folder: Path) -> Checkpoint | None:
    """The checkpoint in ``folder``; None when there is none.

    Raises:
        CheckpointError: an old pickle checkpoint (never unpickled), or a truncated, damaged,
            foreign or newer-format file.
    """
    folder = Path(folder)
    path = folder / CHECKPOINT
    if not path.exists():
        legacy = folder / LEGACY_CHECKPOINT
        if legacy.exists():
            raise CheckpointError(f"{legacy} is a checkpoint of an older qd-grasp, a pickle, "
                                  f"which is never loaded (it could run code); {START_OVER}")
        return None
    try:
        tree = unpack(path.read_bytes())
    except (OSError, StateError) as exc:
        raise _unusable(path, str(exc)) from None
    required = ("kind", "format", "config_hash", "evaluations", "truncated", "budget",
                "upstream", "method", "tracker", "rows", "extensions", "wall_seconds")
    if tree.get("kind") != KIND or any(key not in tree for key in required):
        raise _unusable(path, "not a qd-grasp generate checkpoint")
    if not isinstance(tree["format"], int) or tree["format"] > CHECKPOINT_FORMAT:
        raise _unusable(path, f"format {tree['format']} of a newer qd-grasp; this one reads "
                              f"{CHECKPOINT_FORMAT}")
    types = {"config_hash": (str,), "evaluations": (int,), "truncated": (bool, type(None)),
             "budget": (int, type(None)), "upstream": (str, type(None)), "rows": (list,),
             "extensions": (list,), "method": (dict,), "tracker": (dict,)}
    wrong = [key for key, allowed in types.items() if not isinstance(tree[key], allowed)]
    if wrong or not {"name", "version"} <= tree["method"].keys():
        raise _unusable(path, f"malformed {', '.join(wrong) or 'method'}")
    return Checkpoint(path, tree)


def remove_checkpoints(folder: Path) -> None:
    """Delete ``folder``'s checkpoints, current and legacy (a forced search starts over)."""
    for name in (CHECKPOINT, LEGACY_CHECKPOINT):
        (Path(folder) / name).unlink(missing_ok=True)


def extend(state: GenerationState, config_hash: str) -> None:
    """Let a finished run go on under the config (hash) of a larger budget."""
    exact = None if state.truncated is None else not state.truncated
    state.extensions = (*state.extensions, (state.evaluations, exact))
    state.config_hash = config_hash


def _save_checkpoint(folder: Path, packed_state: bytes) -> None:
    write_bytes(Path(folder) / CHECKPOINT, packed_state)


def run_generation(state: GenerationState, executor, budget: int, folder: Path, *,
                   checkpoint_every: int = 500,
                   progress: Callable[[GenerationState, float], None] | None = None,
                   evaluated: Callable[[int, list], None] | None = None) -> GenerationState:
    """Run until ``budget`` evaluations, checkpointing into ``folder``; returns ``state``.
    ``evaluated(first, results)``, if given, sees each generation's results (evaluation
    numbers ``first``, ``first + 1``, …) before the generation counts, so before any checkpoint
    that includes it."""
    last_checkpoint = state.evaluations
    # (evaluations, packed state) after the last completed generation. An interrupt can land
    # mid-generation, after ask() has moved the RNGs, so only this copy is safe to save then.
    snapshot: tuple[int, bytes] | None = None
    try:
        while state.evaluations < budget:
            started = time.perf_counter()
            asked = np.asarray(state.method.ask())
            genomes = asked[: budget - state.evaluations]
            state.truncated = len(genomes) < len(asked)
            results = executor.map(genomes)
            if evaluated is not None:
                evaluated(state.evaluations + 1, results)
            batch = Batch.from_results(genomes, results)
            state.method.tell(batch)
            state.tracker.add(batch)
            state.rows.append(state.tracker.row())
            elapsed = time.perf_counter() - started
            state.wall_seconds += elapsed
            snapshot = (state.evaluations, pack(state.to_tree()))
            if (state.evaluations - last_checkpoint >= checkpoint_every
                    or state.evaluations >= budget):
                _save_checkpoint(folder, snapshot[1])
                last_checkpoint = state.evaluations
            if progress is not None:
                progress(state, len(batch) / max(elapsed, 1e-9))
    except BaseException as exc:  # Ctrl-C, SIGTERM, or a crash: the last generation is consistent
        # A checkpoint the disk refused is not tried again: the last one written stays, and a
        # rerun resumes from it (the search is deterministic, so the result is the same).
        if snapshot is not None and snapshot[0] > last_checkpoint and not isinstance(
                exc, DiskError):
            _save_checkpoint(folder, snapshot[1])
        raise
    return state
