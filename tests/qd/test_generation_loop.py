"""The generate loop's checkpoints on the toy problem: data only, and resuming is exact."""

from __future__ import annotations

import hashlib
import pickle

import numpy as np
import pytest

from pipeline.qd.generation import (
    CHECKPOINT,
    LEGACY_CHECKPOINT,
    CheckpointError,
    load_checkpoint,
    new_state,
    run_generation,
)
from pipeline.qd.methods import METHODS, MethodParams, make_method
from pipeline.qd.state import pack, unpack
from tests.qd.toy import CFG, ToyExecutor, assert_same_state

PARAMS = MethodParams(batch_size=20, initial_population=20)


def _state(name: str = "me_scs", seed: int = 3):
    return new_state("toy", make_method(name, CFG, seed, PARAMS), CFG, seed)


def _resume(folder, name: str = "me_scs", seed: int = 3):
    saved = load_checkpoint(folder)
    assert saved is not None and saved.current(make_method(name, CFG, seed, PARAMS))
    return saved.restore(_state(name, seed))


class _Recording(ToyExecutor):
    """The toy executor, hashing every genome it is asked to evaluate."""

    def __init__(self, interrupt_on: int | None = None) -> None:
        super().__init__(interrupt_on)
        self.genomes: list[bytes] = []

    def map(self, genomes):
        results = super().map(genomes)
        self.genomes.append(np.ascontiguousarray(genomes, dtype=float).tobytes())
        return results


def _archive(state) -> dict:
    """The outcome archive's elites by field, sorted by cell."""
    data = state.tracker.outcome.data()
    order = np.argsort(data["index"])
    return {key: np.asarray(value)[order] for key, value in data.items()}


def _digest(chunks: list[bytes]) -> str:
    return hashlib.sha256(b"".join(chunks)).hexdigest()


def _assert_same_run(got, expected) -> None:
    assert got.rows == expected.rows
    assert_same_state(got.to_tree(), {**expected.to_tree(), "wall_seconds": got.wall_seconds})


#: budget per method: SERENE's first exploitation chunk starts after 1,000 evaluations; a CMA
#: generation is 540 (so 1,400 ends on a cut one)
BUDGETS = {name: 1400 if name in ("serene", "cma_es", "cma_me", "cma_mae") else 600
           for name in METHODS}
_REFERENCES: dict[str, tuple] = {}


def _reference(name: str, tmp_path_factory):
    if name not in _REFERENCES:
        executor = _Recording()
        state = run_generation(_state(name), executor, BUDGETS[name],
                               tmp_path_factory.mktemp("reference"), checkpoint_every=10**6)
        _REFERENCES[name] = (state, executor.genomes)
    return _REFERENCES[name]


@pytest.mark.parametrize("name", sorted(METHODS))
@pytest.mark.parametrize("when", ["early", "late"])
def test_every_method_killed_and_resumed_equals_an_uninterrupted_run(name, when, tmp_path,
                                                                     tmp_path_factory):
    reference, asked = _reference(name, tmp_path_factory)
    calls = len(asked)
    interrupt_on = 2 if when == "early" else max(2, calls - 1)
    if name == "serene" and when == "late":
        interrupt_on = calls - 5  # inside the exploitation chunk
    first = _Recording(interrupt_on=interrupt_on)
    with pytest.raises(KeyboardInterrupt):
        run_generation(_state(name), first, BUDGETS[name], tmp_path, checkpoint_every=10**6)
    resumed_state = _resume(tmp_path, name)
    assert resumed_state.evaluations < BUDGETS[name]
    if name == "serene" and when == "late":
        assert resumed_state.method.phase == "exploit"
    rest = _Recording()
    resumed = run_generation(resumed_state, rest, BUDGETS[name], tmp_path,
                             checkpoint_every=10**6)
    assert _digest(first.genomes + rest.genomes) == _digest(asked)
    _assert_same_run(resumed, reference)


def test_an_interrupt_saves_the_last_completed_generation_and_resume_is_exact(tmp_path):
    reference = run_generation(_state(), ToyExecutor(), 200, tmp_path / "reference",
                               checkpoint_every=10**6)
    # No periodic checkpoint falls before the interrupt, which lands in the 4th generation.
    with pytest.raises(KeyboardInterrupt):
        run_generation(_state(), ToyExecutor(interrupt_on=4), 200, tmp_path,
                       checkpoint_every=10**6)
    saved = load_checkpoint(tmp_path)
    assert saved.evaluations == 60 and len(saved.tree["rows"]) == 3
    resumed = run_generation(_resume(tmp_path), ToyExecutor(), 200, tmp_path,
                             checkpoint_every=10**6)
    _assert_same_run(resumed, reference)


def test_an_interrupt_in_the_first_generation_leaves_the_older_checkpoint(tmp_path):
    state = run_generation(_state(), ToyExecutor(), 40, tmp_path, checkpoint_every=20)
    before = (tmp_path / CHECKPOINT).read_bytes()
    with pytest.raises(KeyboardInterrupt):
        run_generation(state, ToyExecutor(interrupt_on=1), 100, tmp_path, checkpoint_every=20)
    assert (tmp_path / CHECKPOINT).read_bytes() == before


def test_a_checkpoint_is_plain_data_an_npz_without_pickles(tmp_path):
    run_generation(_state("serene"), ToyExecutor(), 100, tmp_path)
    with np.load(tmp_path / CHECKPOINT, allow_pickle=False) as npz:
        assert "meta" in npz.files and all(npz[k].dtype != object for k in npz.files)
    assert unpack((tmp_path / CHECKPOINT).read_bytes())["kind"] == "qd-grasp generate checkpoint"
    with pytest.raises(TypeError, match="not plain data"):
        pack({"method": object()})


def test_a_method_checkpointed_by_an_older_version_of_its_class_is_not_current(tmp_path):
    run_generation(_state("serene"), ToyExecutor(), 40, tmp_path)
    tree = unpack((tmp_path / CHECKPOINT).read_bytes())
    tree["method"]["version"] -= 1  # as written before Serene.STATE_VERSION was raised
    (tmp_path / CHECKPOINT).write_bytes(pack(tree))
    saved = load_checkpoint(tmp_path)
    assert not saved.current(make_method("serene", CFG, 3, PARAMS))
    # a checkpoint of another method is not "older": the config check refuses it instead
    assert saved.current(make_method("me_scs", CFG, 3, PARAMS))


class _Payload:
    """Unpickling it runs a command (creates ``path``): what a crafted checkpoint does."""

    def __init__(self, path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_a_legacy_pickle_checkpoint_is_refused_and_never_unpickled(tmp_path):
    sentinel = tmp_path / "pwned"
    (tmp_path / LEGACY_CHECKPOINT).write_bytes(pickle.dumps(_Payload(sentinel)))
    with pytest.raises(CheckpointError, match="never loaded.*--force generate"):
        load_checkpoint(tmp_path)
    assert not sentinel.exists()


def test_an_npz_smuggling_a_pickled_object_array_is_refused_unexecuted(tmp_path):
    sentinel = tmp_path / "pwned"
    payload = np.empty(1, dtype=object)
    payload[0] = _Payload(sentinel)
    with open(tmp_path / CHECKPOINT, "wb") as handle:
        np.savez(handle, meta=np.frombuffer(b'{"kind": 1}', dtype=np.uint8), a0=payload)
    with pytest.raises(CheckpointError, match="cannot be resumed.*--force generate"):
        load_checkpoint(tmp_path)
    assert not sentinel.exists()


@pytest.mark.parametrize("damage", ["truncated", "flipped", "empty", "foreign", "text"])
def test_a_damaged_checkpoint_is_one_clear_error(tmp_path, damage):
    run_generation(_state(), ToyExecutor(), 40, tmp_path)
    path = tmp_path / CHECKPOINT
    data = path.read_bytes()
    path.write_bytes({"truncated": data[: len(data) // 2],
                      "flipped": data[:200] + bytes([data[200] ^ 0xFF]) + data[201:],
                      "empty": b"",
                      "foreign": pack({"kind": "something else"}),
                      "text": b"not a checkpoint\n"}[damage])
    with pytest.raises(CheckpointError) as raised:
        load_checkpoint(tmp_path)
    message = str(raised.value)
    assert "\n" not in message and str(path) in message and "--force generate" in message


def test_a_checkpoint_of_another_method_is_not_restored_into_this_one(tmp_path):
    run_generation(_state("ns"), ToyExecutor(), 40, tmp_path)
    with pytest.raises(CheckpointError, match="state of ns"):
        load_checkpoint(tmp_path).restore(_state("me_scs"))


def test_a_cma_run_cut_by_its_budget_then_extended_searches_as_a_longer_run(tmp_path):
    """The budget ended inside a 540-genome CMA generation; extending finishes that generation
    (pyribs refused to ask again before), so archives and emitters equal a longer run's."""
    longer = run_generation(_state("cma_mae"), ToyExecutor(), 1200, tmp_path / "longer")
    cut = run_generation(_state("cma_mae"), ToyExecutor(), 600, tmp_path)
    assert cut.truncated
    extended = run_generation(_resume(tmp_path, "cma_mae"), ToyExecutor(), 1200, tmp_path)
    assert_same_state(extended.method.state_dict(), longer.method.state_dict())
    # The outcome tracker took that generation in two batches: the same elites (in another
    # insertion order; the archive files are sorted by cell), and a metrics row where the
    # first budget ended.
    got, expected = (_archive(s) for s in (extended, longer))
    assert_same_state(got, expected)
    assert [r["evaluations"] for r in extended.rows] == [540, 600, 1080, 1200]
    assert [r["evaluations"] for r in longer.rows] == [540, 1080, 1200]
