"""The twelve other methods of the paper on the toy sparse-interaction problem (no physics).

Each test checks a method's defining behaviour; the last ones check what every method must do
(genomes in the box, determinism, surviving a checkpoint round trip).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.qd.archives import archive_objective, grid_archive
from pipeline.qd.emitters import ParentSelectionEmitter, pareto_order
from pipeline.qd.methods import METHODS, make_method
from pipeline.qd.metrics import Tracker
from pipeline.qd.novelty import (
    SENTINEL,
    novelty_among,
    novelty_archive,
    pool_novelty,
    with_sentinel,
)
from pipeline.qd.population import PopulationSearch
from pipeline.qd.serene import Serene, _first_front
from pipeline.qd.serene_emitter import FitnessEmitter
from tests.qd.toy import CFG, assert_same_state, restored, run, toy_batch

PAPER_METHODS = {"random", "fit", "ns", "nslc", "nsmbs", "serene", "cma_es", "cma_me",
                 "cma_mae", "me_rand", "me_scs", "me_fit", "me_nov", "me_nov_fit",
                 "me_nov_scs"}


def test_all_fifteen_methods_are_registered():
    assert set(METHODS) == PAPER_METHODS
    assert make_method("CMA-MAE", CFG, seed=0).name == "cma_mae"  # the paper's spelling


def _filled_emitter(selection: str, seed: int = 0, batch_size: int = 100
                    ) -> ParentSelectionEmitter:
    archive = grid_archive(CFG, seed=seed)
    genomes = np.random.default_rng(seed).uniform(-1, 1, (3000, 18))
    batch = toy_batch(genomes)
    m = batch.eligible
    archive.add(genomes[m], archive_objective(batch.success[m], batch.fitness[m]),
                batch.descriptors[m], success=batch.success[m], fitness=batch.fitness[m])
    return ParentSelectionEmitter(archive, selection=selection, batch_size=batch_size,
                                  seed=seed)


def test_me_fit_parents_are_the_fittest_elites():
    emitter = _filled_emitter("fitness", batch_size=30)
    fitness = emitter.archive.data("fitness")
    assert (fitness > 0).sum() > 30  # more successes than parents: the choice matters
    parents = emitter.select_parents()
    assert np.array_equal(fitness[parents], np.sort(fitness)[::-1][:30])  # fittest, in order


def test_me_nov_parents_are_the_most_novel_elites():
    emitter = _filled_emitter("novelty")
    novelty = novelty_among(emitter.archive.data("measures"))
    parents = emitter.select_parents()
    assert novelty[parents].min() >= np.sort(novelty)[-100]


@pytest.mark.parametrize("selection", ["novelty_success", "novelty_fitness"])
def test_me_nov_scs_and_me_nov_fit_act_as_me_scs_while_successes_are_fewer_than_lambda(
        selection):
    emitter = _filled_emitter(selection)
    data = emitter.archive.data()
    n_success = int(data["success"].sum())
    assert 0 < n_success < 100
    parents = emitter.select_parents()
    assert set(parents[:n_success]) == set(np.flatnonzero(data["success"]))
    # the fill is ME-scs's: uniform over all elites, the same draw for the same seed
    assert np.array_equal(parents, _filled_emitter("success").select_parents())


def test_me_nov_scs_then_takes_the_most_novel_successes():
    emitter = _filled_emitter("novelty_success", batch_size=10)
    data = emitter.archive.data()
    successes = np.flatnonzero(data["success"])
    assert len(successes) > 10  # more successes than parents: novelty decides
    novelty = novelty_among(data["measures"])  # among all elites
    parents = emitter.select_parents()
    assert set(parents) <= set(successes) and len(set(parents)) == 10
    assert novelty[parents].min() >= np.sort(novelty[successes])[-10]
    assert np.all(np.diff(novelty[parents]) <= 0)


def test_me_nov_fit_then_takes_successes_by_pareto_fronts():
    emitter = _filled_emitter("novelty_fitness", batch_size=10)
    data = emitter.archive.data()
    successes = np.flatnonzero(data["success"])
    assert len(successes) > 10
    novelty, fitness = novelty_among(data["measures"])[successes], data["fitness"][successes]
    dominated = [(novelty > novelty[i]) & (fitness >= fitness[i])
                 | (novelty >= novelty[i]) & (fitness > fitness[i]) for i in range(len(novelty))]
    front = {successes[i] for i, d in enumerate(dominated) if not d.any()}
    assert len(front) < 10
    parents = emitter.select_parents()
    assert set(parents) <= set(successes)
    assert set(parents[: len(front)].tolist()) == front


def test_pareto_order_peels_fronts_in_order():
    a = np.array([3.0, 1.0, 2.0, 2.0, 0.0, 2.0])
    b = np.array([0.0, 3.0, 1.0, 1.0, 0.0, 0.5])
    order = pareto_order(a, b, needed=6)
    assert set(order[:4]) == {0, 1, 2, 3}  # equal pairs (rows 2, 3) do not dominate each other
    assert list(order[4:]) == [5, 4]


def test_ns_archive_grows_by_40_per_generation_with_the_sentinel_for_non_touches():
    method = make_method("ns", CFG, seed=0)
    sizes = []
    for _ in range(4):
        run(method, 1)
        sizes.append(len(method.archive))
    assert sizes == [40, 80, 120, 160]
    measures = method.archive.data("measures")
    assert np.all(measures == SENTINEL, axis=1).any()  # non-eligible children are archived


def test_ns_survivors_are_the_most_novel_of_parents_and_children():
    method = make_method("ns", CFG, seed=1)
    run(method, 3)
    children = toy_batch(method.ask())
    pool = method.population.concat(children)
    archived = np.concatenate([method.archived, np.zeros(len(children), dtype=bool)])
    assert method.archived.any()  # some survivors are in the archive
    novelty = method.novelty(pool, archived)
    archive_before = len(method.archive)
    method.tell(children)
    of_genome = {g.tobytes(): v for g, v in zip(pool.genomes, novelty, strict=True)}
    kept = np.sort([of_genome[g.tobytes()] for g in method.population.genomes])
    assert np.array_equal(kept, np.sort(novelty)[-100:])  # the 100 most novel (ties: any)
    # the archive took the 40 most novel children
    child_novelty = novelty[len(pool) - len(children):]
    added = method.archive.data("measures")[archive_before:]
    assert len(added) == 40
    child_of = {tuple(d): v for d, v in zip(
        with_sentinel(children.descriptors, children.eligible), child_novelty, strict=True)}
    assert min(child_of[tuple(d)] for d in added) >= np.sort(child_novelty)[-40]


@pytest.mark.parametrize("name", ["ns", "nslc", "nsmbs"])
def test_the_most_novel_children_join_the_archive(name):
    method = make_method(name, CFG, seed=2)
    run(method, 3)
    children = toy_batch(method.ask())
    pool = method.population.concat(children)
    archived = np.concatenate([method.archived, np.zeros(len(children), dtype=bool)])
    novelty = (method._eligible_novelty(pool, archived) if name == "nsmbs"
               else method.novelty(pool, archived))[len(pool) - len(children):]
    descriptors = with_sentinel(children.descriptors, children.eligible)
    before = len(method.archive)
    method.tell(children)
    added = method.archive.data("measures")[before:]
    candidates = np.flatnonzero(children.eligible) if name == "nsmbs" else np.arange(100)
    assert len(added) == min(40, len(candidates))
    of = {tuple(d): v for d, v in zip(descriptors[candidates], novelty[candidates],
                                      strict=True)}
    assert all(tuple(d) in of for d in added)  # NSMBS: eligible children only
    assert min(of[tuple(d)] for d in added) >= np.sort(novelty[candidates])[-len(added)]


def test_ns_breaks_novelty_ties_at_random():
    """Non-touching individuals all share the sentinel's novelty; a stable sort would keep
    the same old parents among them forever."""
    method = make_method("ns", CFG, seed=0)
    genomes = np.random.default_rng(5).uniform(-1, 1, (100, 18))
    genomes[:, 3] = -1.0  # nothing touches: every individual has the same novelty
    method.ask()
    method.tell(toy_batch(genomes))
    children = genomes.copy()
    children[:, 4] += 0.01  # different genomes, the same (sentinel) behaviour
    method.ask()
    method.tell(toy_batch(children))
    from_children = np.isin(method.population.genomes[:, 4], children[:, 4]).sum()
    assert 20 < from_children < 80  # about half, not 0 (parents first) nor 100


def test_random_mutates_its_population_and_keeps_a_random_half_of_parents_and_children():
    method = make_method("random", CFG, seed=0)
    parents = method.ask()
    assert parents.shape == (100, 18)
    method.tell(toy_batch(parents))
    children = method.ask()
    changed = children != method.population.genomes  # one mutated copy of each member
    assert 0.2 < changed.mean() < 0.4  # genes mutated with probability 0.3
    method.tell(toy_batch(children))
    from_children = np.isin(method.population.genomes, children).all(axis=1).sum()
    assert 30 < from_children < 70  # not the best, not the newest: a random μ of the 200
    assert len(method.archive) == 0  # no novelty


def test_serene_explorer_archives_5_random_children_per_generation():
    method = Serene("serene", 18, seed=0)
    assert method.explorer.archive_additions == 5 and method.explorer.archive_rule == "random"
    genomes = method.ask()
    method.tell(toy_batch(genomes))
    assert len(method.explorer.archive) == 5


def test_novelty_excludes_the_individual_itself_but_counts_the_rest_of_the_pool():
    archive = novelty_archive(18, k_neighbors=1)
    archive.add(np.zeros((2, 18)), np.zeros(2), np.array([[0.0, 0, 0], [1.0, 0, 0]]))
    pool = np.array([[0.0, 0, 0], [0.0, 0.25, 0]])  # an archived survivor and a new child
    novelty = pool_novelty(pool, np.array([True, False]), archive, k=1)
    assert novelty == pytest.approx([0.25, 0.25])  # not 0: the survivor is not its own neighbour


def test_nslc_local_quality_uses_50_neighbours():
    method = make_method("nslc", CFG, seed=0)
    assert method.k_neighbors == 15 and method.nslc_neighbors == 50
    run(method, 5)  # 200 archived behaviours
    points = method.archive.data("measures")[:5]
    _, local = pool_novelty(points, np.ones(5, dtype=bool), method.archive, 15,
                            objective=np.full(5, 3.0), local_k=method.nslc_neighbors)
    assert np.all(local == 50)  # an objective above every neighbour's beats all 50


def test_nsmbs_selects_and_archives_eligible_individuals_only():
    method = make_method("nsmbs", CFG, seed=0)
    run(method, 5)
    assert method.population.eligible.all()
    assert len(method.archive) > 0
    assert not np.all(method.archive.data("measures") == SENTINEL, axis=1).any()


def test_fit_keeps_the_fittest():
    method = make_method("fit", CFG, seed=0)
    run(method, 10)
    objective = archive_objective(method.population.success, method.population.fitness)
    assert objective.min() > 1.0  # the whole population has become successes


def test_cma_mae_threshold_moves_with_alpha():
    g = np.zeros((1, 18))
    g[0, :4] = [0.8, 0.8, 0.0, 0.9]  # a success with fitness 0.5 in one known cell
    batch = toy_batch(g)
    objective = float(archive_objective(batch.success, batch.fitness)[0])
    for alpha, expected in [(0.0, -1.0), (0.01, 0.99 * -1.0 + 0.01 * objective),
                            (1.0, objective)]:
        archive = grid_archive(CFG, seed=0, learning_rate=alpha,
                               threshold_min=-np.inf if alpha == 1.0 else -1.0)
        archive.add(g, [objective], batch.descriptors, success=batch.success,
                    fitness=batch.fitness)
        assert archive.data("threshold")[0] == pytest.approx(expected)
    assert make_method("cma_mae", CFG, seed=0).archive.learning_rate == pytest.approx(0.01)
    assert make_method("cma_me", CFG, seed=0).archive.learning_rate == 1.0


@pytest.mark.parametrize("name, ignores_diversity", [("cma_es", True), ("cma_me", False),
                                                     ("cma_mae", False)])
def test_cma_es_with_alpha_0_ignores_diversity(name, ignores_diversity):
    """The emitters rank by improvement over the cell threshold: with α = 0 the thresholds
    never leave f_min, so the ranking is the objective's whatever the behaviours."""
    genomes = np.random.default_rng(0).uniform(-1, 1, (200, 18))
    batch = toy_batch(genomes)
    objective = archive_objective(batch.success, batch.fitness)
    descriptors = np.where(batch.eligible[:, None], batch.descriptors, SENTINEL)
    shuffled = descriptors[np.random.default_rng(1).permutation(len(descriptors))]
    values = []
    for d in (descriptors, shuffled):
        archive = make_method(name, CFG, seed=0).archive
        for _ in range(2):  # the second add meets the thresholds the first one left
            info = archive.add(genomes, objective, d, success=batch.success,
                               fitness=batch.fitness)
        values.append(info["value"])
    assert np.array_equal(values[0], values[1]) == ignores_diversity
    if ignores_diversity:
        assert np.allclose(values[0], objective + 1.0)  # improvement over f_min = -1


def test_cma_methods_ask_15_emitters_of_36_and_accept_a_cut_last_generation():
    method = make_method("cma_mae", CFG, seed=0)
    genomes = method.ask()
    assert genomes.shape == (540, 18) and np.all(np.abs(genomes) <= 1)
    method.tell(toy_batch(genomes[:100]))  # the budget ended mid-generation: ignored
    assert all(e.itrs == 0 for e in method.scheduler.emitters) and len(method.archive) == 0


def _explore_until_exploitation(method: Serene) -> list[np.ndarray]:
    """Run NS chunks until the first exploitation ask; returns the rewarded genomes seen."""
    rewarded = []
    while method.phase != "exploit":
        batch = toy_batch(method.ask())
        rewarded += list(batch.genomes[batch.fitness > 0])
        method.tell(batch)
    return rewarded


def test_serene_alternates_exploration_and_exploitation_chunks():
    method = Serene("serene", 18, seed=0, chunk=300)
    sizes = []
    tracker = Tracker(grid_archive(CFG, seed=0))
    for _ in range(120):
        genomes = method.ask()
        sizes.append(len(genomes))
        batch = toy_batch(genomes)
        method.tell(batch)
        tracker.add(batch)
    phases = method.phases
    assert phases[:3] == ["explore"] * 3  # 300 evaluations of NS first
    switches = [i for i in range(1, len(phases)) if phases[i] != phases[i - 1]]
    assert len(switches) >= 2  # back to exploration after an exploitation chunk
    exploit = [s for s, p in zip(sizes, phases, strict=True) if p == "exploit"]
    assert set(exploit) == {6, 12}  # 6 mutants of a rewarded genome, then 2 children each
    # an exploitation chunk spends at most its 300 evaluations (+ one generation of 12)
    spent, chunks = 0, []
    for size, phase in zip(sizes, phases, strict=True):
        if phase == "exploit":
            spent += size
        elif spent:
            chunks.append(spent)
            spent = 0
    assert chunks and max(chunks) <= 300 + 12
    assert tracker.successes > 0


def test_serene_candidates_start_at_rewarded_genomes_and_must_improve_to_become_emitters():
    method = Serene("serene", 18, seed=1, chunk=300)
    rewarded = _explore_until_exploitation(method)
    tried = method.trying
    assert any(np.array_equal(tried.ancestor, r) for r in rewarded)
    assert len(method.rewarded) == len(method.candidates) + 1  # every candidate's behaviour
    # σ: a third of the distance to the nearest other genome of NS's parents and children
    assert 0 < tried.sigma < 2 * np.sqrt(18) / 3
    sizes = []
    while method.trying is tried:
        genomes = method.ask()
        sizes.append(len(genomes))
        method.tell(toy_batch(genomes))
    assert sizes == [6] + [12] * 5  # its population, then 5 generations
    assert tried.steps == 5 and len(tried.values) == 5
    assert (tried in method.emitters) == (tried.improvement > 0)
    assert tried not in method.candidates
    # elitist: the population's fitnesses never get worse
    assert all(np.all(b >= a) for a, b in zip(tried.values[:-1], tried.values[1:], strict=True))


def test_serene_emitter_improvement_compares_its_last_and_first_three_generations():
    emitter = FitnessEmitter(np.zeros(18), np.zeros(3), 0.1)
    emitter.values = [np.full(6, v) for v in (0.0, 0.0, 0.0, 0.3, 0.3)]
    emitter.estimate_improvement()
    assert emitter.improvement == pytest.approx(0.2)  # mean(0, .3, .3) - mean(0, 0, 0)
    emitter.values = [np.full(6, 0.5)] * 5
    emitter.first_values = None
    emitter.estimate_improvement()
    assert emitter.improvement == 0.0  # no improvement: never negative


def test_serene_emitters_stop_only_after_a_long_stagnation():
    emitter = FitnessEmitter(np.zeros(18), np.zeros(3), 0.1)
    window = int(20 * 18 / 6 + 120)  # the authors' "custom" test: 180 generations
    emitter.values = [np.full(6, 0.5)] * (window + 1)
    emitter.steps = window
    assert not emitter.stagnated(18)  # too young
    emitter.steps = window + 1
    assert emitter.stagnated(18)  # flat over the window
    emitter.values = [np.full(6, v) for v in np.linspace(0, 1, window + 1)]
    assert not emitter.stagnated(18)  # still improving


def test_serene_runs_an_emitter_from_the_pareto_front_of_novelty_and_improvement():
    front = _first_front(np.array([1.0, 2.0, 0.5, 2.0]),
                                       np.array([1.0, 0.5, 0.5, 0.5]))
    assert front.tolist() == [0, 1, 3]  # row 2 is dominated by row 0; 1 and 3 are equal
    method = Serene("serene", 18, seed=3, chunk=300)
    for _ in range(200):
        method.tell(toy_batch(method.ask()))
        if method.running is not None:
            break
    running = method.running
    assert running in method.emitters and running.improvement > 0
    genomes = method.ask()
    assert genomes.shape == (12, 18)  # two children of each of its six members
    method.tell(toy_batch(genomes))
    assert running.steps >= 6 and running.most_novel > 0


def test_serene_survives_a_checkpoint_in_the_middle_of_exploitation():
    method = Serene("serene", 18, seed=1, chunk=300)
    _explore_until_exploitation(method)
    method.tell(toy_batch(method.ask()))
    assert method.phase == "exploit" and method.trying is not None
    copy = restored(method, Serene("serene", 18, seed=1, chunk=300))
    for x, y in zip(run(copy, 60), run(method, 60), strict=True):
        assert np.array_equal(x, y)
    assert method.finished or method.emitters or method.phase == "explore"
    assert_same_state(copy.state_dict(), method.state_dict())


def test_population_search_rejects_an_unknown_rule():
    with pytest.raises(ValueError, match="survival"):
        PopulationSearch("x", "crowding", 18, seed=0)


@pytest.mark.parametrize("name", sorted(PAPER_METHODS))
def test_every_method_is_deterministic_and_survives_a_checkpoint(name):
    a, b = make_method(name, CFG, seed=7), make_method(name, CFG, seed=7)
    first_a, first_b = run(a, 3), run(b, 3)
    for x, y in zip(first_a, first_b, strict=True):
        assert np.array_equal(x, y)
        assert x.ndim == 2 and x.shape[1] == 18 and np.all(np.abs(x) <= 1)
    copy = restored(a, make_method(name, CFG, seed=7))  # what generate's checkpoint does
    assert_same_state(copy.state_dict(), a.state_dict())
    for x, y in zip(run(copy, 3), run(b, 3), strict=True):
        assert np.array_equal(x, y)
    assert_same_state(copy.state_dict(), b.state_dict())


@pytest.mark.parametrize("name", sorted(PAPER_METHODS))
def test_every_method_takes_a_first_generation_cut_short_by_the_budget(name):
    # e.g. compare --budget 2: two evaluations of the first generation, neither touching
    method = make_method(name, CFG, seed=7)
    asked = method.ask()
    genomes = np.array(asked[:2])
    genomes[:, 3] = -1.0  # the toy problem's "no touch"
    method.tell(toy_batch(genomes))
    # The checkpoint written then resumes, and an extended run (--extend) asks on: the CMA
    # family for the rest of its cut generation, the others for a new one.
    copy = restored(method, make_method(name, CFG, seed=7))
    assert_same_state(copy.state_dict(), method.state_dict())
    following = copy.ask()
    assert following.ndim == 2 and following.shape[1] == 18 and len(following) > 0
    if name.startswith("cma"):
        assert np.array_equal(following, asked[2:])


@pytest.mark.parametrize("name", ["cma_es", "cma_me", "cma_mae"])
def test_a_cma_generation_cut_short_then_finished_equals_an_uncut_one(name):
    whole, cut = make_method(name, CFG, seed=3), make_method(name, CFG, seed=3)
    for _ in range(2):
        whole.tell(toy_batch(whole.ask()))
    cut.tell(toy_batch(cut.ask()))
    first = cut.ask()
    cut.tell(toy_batch(first[:100]))  # the budget ended here; a larger one goes on
    rest = cut.ask()
    assert len(rest) == len(first) - 100
    cut.tell(toy_batch(rest))
    assert_same_state(cut.state_dict()["state"]["scheduler"],
                      whole.state_dict()["state"]["scheduler"])
    assert np.array_equal(cut.ask(), whole.ask())


@pytest.mark.parametrize("method_call", ["tell", "ask"])
def test_every_method_refuses_calls_out_of_order(method_call):
    for name in sorted(PAPER_METHODS):
        method = make_method(name, CFG, seed=0)
        if method_call == "tell":  # tell before any ask
            with pytest.raises(RuntimeError, match="without ask"):
                method.tell(toy_batch(np.zeros((4, 18))))
        else:
            method.ask()
            with pytest.raises(RuntimeError, match="twice"):
                method.ask()


def test_a_method_refuses_more_results_than_it_asked_for():
    method = make_method("me_scs", CFG, seed=0)
    genomes = method.ask()
    with pytest.raises(ValueError, match="101 results for 100"):
        method.tell(toy_batch(np.vstack([genomes, genomes[:1]])))


def _emitter_trajectory(emitter, archive, generations: int = 3) -> list[np.ndarray]:
    """What ``emitter`` asks over a few generations on the toy problem (pyribs' public API)."""
    asked = []
    for _ in range(generations):
        genomes = emitter.ask()
        asked.append(np.array(genomes))
        batch = toy_batch(np.clip(genomes, -1, 1))
        measures = with_sentinel(batch.descriptors, batch.eligible)
        info = archive.add(genomes, batch.fitness, measures, success=batch.success,
                           fitness=batch.fitness)
        emitter.tell(genomes, batch.fitness, measures, info, success=batch.success,
                     fitness=batch.fitness)
    return asked


@pytest.mark.parametrize("name", ["cma_es", "cma_me", "cma_mae"])
def test_cma_emitters_share_one_start_and_follow_the_authors_rules(name):
    from ribs.emitters import EvolutionStrategyEmitter

    from pipeline.qd.cma import LEARNING_RATES

    method = make_method(name, CFG, seed=0)
    emitters = method.scheduler.emitters
    assert len(emitters) == 15 and {e.batch_size for e in emitters} == {36}
    assert all(np.array_equal(e.x0, emitters[0].x0) for e in emitters)
    assert method.archive.threshold_min == -1.0
    assert method.archive.learning_rate == LEARNING_RATES[name]
    # The authors' pyribs interface, the same for all three (only α differs): improvement
    # ranking, the better half as parents, CMA-ES's own restarts. The first emitter behaves
    # exactly as pyribs' emitter built so, and not as with pyribs' defaults.
    seed = np.random.SeedSequence(0).spawn(16)[1]
    ours = _emitter_trajectory(emitters[0], method.archive)

    def reference(**rules):
        archive = grid_archive(CFG, seed=0, learning_rate=LEARNING_RATES[name],
                               threshold_min=-1.0)
        emitter = EvolutionStrategyEmitter(archive, x0=emitters[0].x0, sigma0=0.5,
                                           batch_size=36, seed=seed, **rules)
        return _emitter_trajectory(emitter, archive)

    authors = reference(ranker="imp", selection_rule="mu", restart_rule="basic")
    defaults = reference()
    assert all(np.array_equal(x, y) for x, y in zip(ours, authors, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(ours, defaults, strict=True))


def test_cma_methods_rank_by_the_authors_objective_the_fitness_alone():
    method = make_method("cma_me", CFG, seed=0)
    for _ in range(10):
        method.tell(toy_batch(method.ask()))
    elites = method.archive.data()
    assert elites["success"].any() and not elites["success"].all()
    assert np.array_equal(elites["objective"], elites["fitness"])  # not success + fitness
    # Why the scale matters once α > 0: a failure opening a new cell improves by 1 over
    # f_min = -1, more than a success of fitness 0.5 in a cell a failure holds (with
    # success + fitness, 1.5, the success would rank first).
    archive = make_method("cma_me", CFG, seed=0).archive
    here, there = np.array([[0.0, 0.1, 0.0]]), np.array([[0.3, 0.1, 0.0]])
    archive.add(np.zeros((1, 18)), [0.0], here, success=[False], fitness=[0.0])
    info = archive.add(np.zeros((2, 18)), [0.5, 0.0], np.vstack([here, there]),
                       success=[True, False], fitness=[0.5, 0.0])
    assert info["value"].tolist() == pytest.approx([0.5, 1.0])
