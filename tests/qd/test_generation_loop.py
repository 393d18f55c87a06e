"""The generate loop's checkpoints on the toy problem: an interrupt saves the last generation."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.qd.generation import CHECKPOINT, load_checkpoint, new_state, run_generation
from pipeline.qd.methods import MethodParams, make_method
from tests.qd.toy import CFG, ToyExecutor

PARAMS = MethodParams(batch_size=20, initial_population=20)


def _state(seed: int = 3):
    return new_state("toy", make_method("me_scs", CFG, seed, PARAMS), CFG, seed)


def _archive(state) -> dict:
    data = state.tracker.outcome.data()
    return {key: np.asarray(value) for key, value in data.items()}


def test_an_interrupt_saves_the_last_completed_generation_and_resume_is_exact(tmp_path):
    reference = run_generation(_state(), ToyExecutor(), 200, tmp_path / "reference",
                               checkpoint_every=10**6)
    # No periodic checkpoint falls before the interrupt, which lands in the 4th generation.
    with pytest.raises(KeyboardInterrupt):
        run_generation(_state(), ToyExecutor(interrupt_on=4), 200, tmp_path,
                       checkpoint_every=10**6)
    saved = load_checkpoint(tmp_path)
    assert saved.evaluations == 60 and len(saved.rows) == 3
    resumed = run_generation(saved, ToyExecutor(), 200, tmp_path, checkpoint_every=10**6)
    assert resumed.rows == reference.rows
    got, expected = _archive(resumed), _archive(reference)
    assert got.keys() == expected.keys()
    for key in expected:
        np.testing.assert_array_equal(got[key], expected[key])


def test_an_interrupt_in_the_first_generation_leaves_the_older_checkpoint(tmp_path):
    state = run_generation(_state(), ToyExecutor(), 40, tmp_path, checkpoint_every=20)
    before = (tmp_path / CHECKPOINT).read_bytes()
    with pytest.raises(KeyboardInterrupt):
        run_generation(state, ToyExecutor(interrupt_on=1), 100, tmp_path, checkpoint_every=20)
    assert (tmp_path / CHECKPOINT).read_bytes() == before


def test_a_method_pickled_by_an_older_version_of_its_class_is_not_resumed(tmp_path):
    import pickle

    state = new_state("h", make_method("serene", CFG, seed=0), CFG, seed=0)
    (tmp_path / CHECKPOINT).write_bytes(pickle.dumps(state))
    assert load_checkpoint(tmp_path) is not None
    del state.method.state_version  # as pickled before Serene.STATE_VERSION existed
    (tmp_path / CHECKPOINT).write_bytes(pickle.dumps(state))
    assert load_checkpoint(tmp_path) is None
    # methods that never changed carry no version and still resume
    state = new_state("h", make_method("me_scs", CFG, seed=0), CFG, seed=0)
    (tmp_path / CHECKPOINT).write_bytes(pickle.dumps(state))
    assert load_checkpoint(tmp_path) is not None


def test_a_checkpoint_of_a_class_the_code_no_longer_has_is_not_resumed(tmp_path):
    import pickle

    import pipeline.qd.methods as methods

    class RandomSearch:  # a method class removed since the checkpoint was written
        pass

    RandomSearch.__module__, RandomSearch.__qualname__ = methods.__name__, "RandomSearch"
    methods.RandomSearch = RandomSearch
    try:
        state = new_state("h", RandomSearch(), CFG, seed=0)
        (tmp_path / CHECKPOINT).write_bytes(pickle.dumps(state))
    finally:
        del methods.RandomSearch
    assert load_checkpoint(tmp_path) is None
