"""A cheap synthetic sparse-interaction problem for method tests (pure numpy, no physics).

Genome → "touch point" = the first three genes mapped into the workspace box, touched only when
gene 3 > 0.3 (most genomes touch nothing); success when the touch point lies in a small corner
region (genes 0 and 1 above 0.5); fitness of a success grows with gene 4.
"""

from __future__ import annotations

import numpy as np

from pipeline.qd.base import Method
from pipeline.qd.metrics import Tracker
from pipeline.qd.results import Batch
from pipeline.qd.state import pack, unpack
from pipeline.sim.evaluation import EvalResult
from pipeline.sim.robot_config import load_robot_config

CFG = load_robot_config("kuka_wsg50")


def toy_batch(genomes: np.ndarray) -> Batch:
    genomes = np.asarray(genomes, float)
    touched = genomes[:, 3] > 0.3
    points = CFG.workspace.denormalise(genomes[:, :3])
    success = touched & (genomes[:, 0] > 0.5) & (genomes[:, 1] > 0.5)
    descriptors = np.where(touched[:, None], points, np.nan)
    fitness = np.where(success, (genomes[:, 4] + 1) / 2, 0.0)
    n = len(genomes)
    return Batch(genomes, touched, descriptors, success, fitness, np.zeros(n, bool),
                 np.full(n, 10))


def run(method, generations: int, tracker: Tracker | None = None) -> list[np.ndarray]:
    asked = []
    for _ in range(generations):
        genomes = method.ask()
        asked.append(genomes)
        batch = toy_batch(genomes)
        method.tell(batch)
        if tracker is not None:
            tracker.add(batch)
    return asked


def restored(method: Method, fresh: Method) -> Method:
    """``fresh`` (built as ``method`` was) loaded with ``method``'s state, through the bytes a
    checkpoint file holds."""
    fresh.load_state_dict(unpack(pack(method.state_dict())))
    return fresh


def assert_same_state(a, b, where: str = "state") -> None:
    """Two state trees are equal: same keys, same types, arrays equal in dtype, shape and bytes
    (NaN included)."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, dict):
        assert list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
        for key in a:
            assert_same_state(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list):
        assert len(a) == len(b), f"{where}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_state(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray | np.generic):
        a, b = np.asarray(a), np.asarray(b)
        assert (a.dtype, a.shape) == (b.dtype, b.shape), f"{where}: {a.dtype}{a.shape} != " \
                                                         f"{b.dtype}{b.shape}"
        assert a.tobytes() == b.tobytes(), f"{where}: values differ"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


class ToyExecutor:
    """The toy problem behind the executor interface ``run_generation`` uses.

    ``interrupt_on`` makes that ``map`` call (1-based) raise KeyboardInterrupt, as Ctrl-C does
    while the workers are busy.
    """

    workers = 1

    def __init__(self, interrupt_on: int | None = None) -> None:
        self.calls, self.interrupt_on = 0, interrupt_on

    def map(self, genomes) -> list[EvalResult]:
        self.calls += 1
        if self.calls == self.interrupt_on:
            raise KeyboardInterrupt
        batch = toy_batch(genomes)
        return [EvalResult(descriptor=batch.descriptors[i] if batch.eligible[i] else None,
                           success=bool(batch.success[i]), fitness=float(batch.fitness[i]),
                           energy=0.0, fitness_energy=0.0, fitness_stability=0.0, valid=True,
                           invalid_reason=None, auto_collision=False, sim_steps=10,
                           touch_step=None, primitive=0, object_shift_at_touch=None,
                           object_tilt_at_touch=None)
                for i in range(len(batch))]


def resumed_and_reference(state, folder, budget: int = 300):
    """(a search of ``state()`` interrupted after 6 batches and resumed from its checkpoint in
    ``folder``, the same search run uninterrupted), after checking that they agree: rows, and
    state bit for bit but the wall time."""
    import pytest

    from pipeline.qd.generation import load_checkpoint, run_generation

    reference = run_generation(state(), ToyExecutor(), budget, folder / "ref",
                               checkpoint_every=10**6)
    with pytest.raises(KeyboardInterrupt):
        run_generation(state(), ToyExecutor(interrupt_on=6), budget, folder,
                       checkpoint_every=10**6)
    resumed = load_checkpoint(folder).restore(state())
    assert 0 < resumed.evaluations < budget
    resumed = run_generation(resumed, ToyExecutor(), budget, folder, checkpoint_every=10**6)
    assert resumed.rows == reference.rows and reference.tracker.successes > 0
    assert_same_state(resumed.to_tree(), {**reference.to_tree(),
                                          "wall_seconds": resumed.wall_seconds})
    return resumed, reference
