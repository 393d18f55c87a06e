"""ME-rand, ME-scs and Random, and the outcome archive, on the toy sparse-interaction problem."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.qd.archives import archive_objective, grid_archive
from pipeline.qd.emitters import ParentSelectionEmitter
from pipeline.qd.methods import make_method
from pipeline.qd.metrics import Tracker
from pipeline.qd.results import Batch
from pipeline.util.errors import UserError
from tests.qd.toy import CFG, run, toy_batch


def test_initial_population_is_uniform_then_offspring_are_mutants():
    method = make_method("me_scs", CFG, seed=0)
    first, second = run(method, 2)
    assert first.shape == (100, 18) and second.shape == (100, 18)
    assert np.all(np.abs(first) <= 1) and np.all(np.abs(second) <= 1)
    # each offspring differs from its parent in about 30 % of its genes
    parents = method.archive.data("solution")[method.emitter.last_parents]
    changed = np.mean(second != parents)
    assert 0.22 < changed < 0.38


def test_me_scs_parents_are_all_successes_once_there_are_enough():
    method = make_method("me_scs", CFG, seed=1)
    run(method, 30)
    data = method.archive.data(["success"])
    assert data["success"].sum() >= 100
    method.ask()
    assert data["success"][method.emitter.last_parents].all()


def test_me_scs_fills_up_with_uniform_elites_when_successes_are_few():
    archive = grid_archive(CFG, seed=0)
    emitter = ParentSelectionEmitter(archive, selection="success", batch_size=100,
                                     initial_population=1, seed=0)
    emitter.ask()
    genomes = np.random.default_rng(0).uniform(-1, 1, (300, 18))
    batch = toy_batch(genomes)
    m = batch.eligible
    archive.add(genomes[m], archive_objective(batch.success[m], batch.fitness[m]),
                batch.descriptors[m], success=batch.success[m], fitness=batch.fitness[m])
    successes = np.flatnonzero(archive.data("success"))
    assert 0 < len(successes) < 100
    rows = emitter.select_parents()
    assert len(rows) == 100
    assert set(successes) <= set(rows[: len(successes)])  # every success is a parent


def test_me_rand_selects_uniformly_among_all_elites():
    method = make_method("me_rand", CFG, seed=2)
    run(method, 5)
    picks = np.concatenate([method.emitter.select_parents() for _ in range(200)])
    counts = np.bincount(picks, minlength=len(method.archive))
    assert counts.min() > 0  # every elite gets picked
    # and about equally often: a chi-square test of uniformity does not reject at 0.1 %
    from scipy.stats import chisquare

    assert chisquare(counts).pvalue > 1e-3


def test_me_scs_beats_me_rand_and_random_on_the_toy_problem():
    cvg = {}
    for name in ("me_scs", "me_rand", "random"):
        tracker = Tracker(grid_archive(CFG, seed=0))
        run(make_method(name, CFG, seed=3), 20, tracker)
        cvg[name] = tracker.row()["cvg_success"]
    assert cvg["me_scs"] > cvg["me_rand"] > cvg["random"]


def test_outcome_archive_cell_rule_and_coverage_denominator():
    tracker = Tracker(grid_archive(CFG, seed=0))
    g = np.zeros((1, 18))
    g[0, :4] = [0.8, 0.8, 0.0, 0.9]  # touches, in the success region
    fail = toy_batch(g)
    fail = Batch(fail.genomes, fail.eligible, fail.descriptors, np.array([False]),
                 np.array([0.0]), fail.invalid, fail.sim_steps)
    tracker.add(fail)
    assert tracker.row()["cvg_outcome"] == pytest.approx(1 / 15000)
    assert tracker.row()["cvg_success"] == 0
    g2 = g.copy()
    g2[0, 4] = 0.0
    tracker.add(toy_batch(g2))  # a success beats the failure in the same cell
    assert tracker.row()["cvg_success"] == pytest.approx(1 / 15000)
    tracker.add(fail)  # a failure never evicts the success
    g3 = g.copy()
    g3[0, 4] = -0.5
    tracker.add(toy_batch(g3))  # a worse success does not replace a better one
    data = tracker.outcome.data()
    assert data["success"].all() and data["fitness"][0] == pytest.approx(0.5)
    assert tracker.row()["first_success_at"] == 2 and tracker.row()["successes"] == 2


def test_non_eligible_evaluations_never_occupy_a_cell():
    tracker = Tracker(grid_archive(CFG, seed=0))
    method = make_method("me_scs", CFG, seed=0)
    genomes = method.ask()
    genomes[:, 3] = -1.0  # nothing touches
    batch = toy_batch(genomes)
    method.tell(batch)
    tracker.add(batch)
    assert len(tracker.outcome) == 0 and len(method.archive) == 0
    assert tracker.row()["outcome_ratio"] == 0 and tracker.evaluations == 100


def test_same_seed_same_archive():
    a, b = make_method("me_scs", CFG, seed=5), make_method("me_scs", CFG, seed=5)
    for x, y in zip(run(a, 6), run(b, 6), strict=True):
        assert np.array_equal(x, y)


def test_unknown_method_names_the_options():
    with pytest.raises(UserError, match="available: .*me_scs.*random"):
        make_method("map_elites", CFG, seed=0)


def test_default_mutation_is_the_papers_sigma_0_5_on_30_percent_of_genes():
    """Measured on what ME-rand with the default parameters asks, not read back from the
    parameters: one elite at the centre of the box, so clipping at ±1 (2σ) barely matters."""
    method = make_method("me_rand", CFG, seed=0)
    genomes = method.ask()
    genomes[:, 3] = -1.0  # nothing touches but the one genome below
    genomes[0] = 0.0
    genomes[0, 3] = 0.9
    method.tell(toy_batch(genomes))
    assert len(method.archive) == 1
    children = []
    for _ in range(100):
        children.append(method.ask())
        untouched = children[-1].copy()
        untouched[:, 3] = -1.0  # told as touching nothing: the archive keeps its one elite
        method.tell(toy_batch(untouched))
    changes = np.concatenate(children)[:, [0, 1, 2, *range(4, 18)]]  # the elite's gene 3 is 0.9
    moved = changes[changes != 0]
    assert 0.28 < len(moved) / changes.size < 0.32
    assert 0.45 < moved.std() < 0.5  # σ = 0.5, a little less after clipping at ±1


def test_the_tracker_keeps_every_success_in_order_and_through_its_state():
    from pipeline.qd.archives import grid_archive
    from pipeline.qd.metrics import Tracker
    from pipeline.sim.robot_config import load_robot_config
    from tests.qd.toy import toy_batch

    cfg = load_robot_config("kuka_wsg50")
    genomes = np.random.default_rng(3).uniform(-1, 1, (400, cfg.genome_size))
    batch = toy_batch(genomes)
    tracker = Tracker(grid_archive(cfg, seed=0))
    tracker.add(batch)
    wins = np.flatnonzero(batch.success)
    assert len(wins) > 1 and len(tracker.found) == len(wins) == tracker.successes
    assert [at for at, *_ in tracker.found] == [int(i) + 1 for i in wins]
    assert np.array_equal(tracker.found_arrays()["genomes"], genomes[wins])
    again = Tracker(grid_archive(cfg, seed=0))
    again.load_state_dict(tracker.state_dict())
    for name, values in tracker.found_arrays().items():
        assert np.array_equal(values, again.found_arrays()[name]), name
