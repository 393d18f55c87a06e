"""Search options beyond the paper on the toy problem: seeded fresh genomes (a sampler, given
initial genomes), a success σ, ME-scs's fresh fill; their checkpoints resume exactly."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.qd.generation import new_state
from pipeline.qd.methods import METHODS, SEEDABLE, MethodParams, make_method
from pipeline.qd.variation import Seeding, mutate, parent_sigmas, uniform_genomes
from pipeline.util.errors import UserError
from tests.qd.toy import CFG, restored, resumed_and_reference, run

PARAMS = MethodParams(batch_size=20, initial_population=20)


def corner_sampler(rng: np.random.Generator, n: int) -> np.ndarray:
    """A stand-in prior: genomes near the toy problem's success corner."""
    genomes = rng.uniform(-1.0, 1.0, size=(n, CFG.genome_size))
    genomes[:, :2] = rng.uniform(0.3, 1.0, size=(n, 2))
    genomes[:, 3] = rng.uniform(0.0, 1.0, size=n)
    return genomes


def test_the_default_seeding_draws_what_the_paper_draws():
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    assert Seeding().is_default
    np.testing.assert_array_equal(Seeding().initial_population(a, 30, 18),
                                  uniform_genomes(b, 30, 18))


def test_given_genomes_open_the_initial_population_and_the_sampler_fills_the_rest():
    given = np.full((7, CFG.genome_size), 0.25)
    seeding = Seeding(corner_sampler, given)
    method = make_method("me_scs", CFG, 0, PARAMS, seeding)
    first = method.ask()
    assert first.shape == (20, CFG.genome_size)
    np.testing.assert_array_equal(first[:7], given)
    assert np.all(first[7:, :2] >= 0.3)  # drawn from the sampler, not uniformly
    many = Seeding(None, np.zeros((50, CFG.genome_size)))  # more than the population
    assert np.array_equal(many.initial_population(np.random.default_rng(0), 20, 18),
                          np.zeros((20, 18)))


@pytest.mark.parametrize("name", ["me_scs", "ns", "random"])
def test_a_sampler_feeds_the_first_population_of_every_seedable_family(name):
    plain = run(make_method(name, CFG, 2, PARAMS), 1)[0]
    seeded = run(make_method(name, CFG, 2, PARAMS, Seeding(corner_sampler)), 1)[0]
    assert np.all(seeded[:, :2] >= 0.3) and not np.all(plain[:, :2] >= 0.3)


def test_success_sigma_changes_only_the_children_of_successful_parents():
    parents = np.zeros((6, CFG.genome_size))
    success = np.array([True, False, True, False, False, True])
    paper = mutate(parents, np.random.default_rng(1), parent_sigmas(success, 0.1, None))
    small = mutate(parents, np.random.default_rng(1), parent_sigmas(success, 0.1, 0.01))
    np.testing.assert_array_equal(paper[~success], small[~success])
    inside = np.abs(paper[success]) < 1.0  # the paper's σ sometimes reaches the clipped box edge
    assert inside.mean() > 0.5
    np.testing.assert_allclose(small[success][inside], paper[success][inside] * 0.1, atol=1e-12)


def test_success_sigma_in_me_scs_mutates_successful_parents_less():
    paper = make_method("me_scs", CFG, 3, PARAMS)
    while not paper.archive.data("success").any():  # until some, but fewer than λ, succeed
        run(paper, 1)
    small = restored(paper, make_method("me_scs", CFG, 3, MethodParams(
        batch_size=20, initial_population=20, success_sigma=0.02)))
    children, paper_children = small.ask(), paper.ask()
    rows = small.emitter.last_parents
    np.testing.assert_array_equal(rows, paper.emitter.last_parents)
    data = small.archive.data(["solution", "success"])
    success = data["success"][rows]
    assert success.any() and (~success).any()
    step = np.abs(children - data["solution"][rows]).max(axis=1)
    assert step[success].max() < 0.2  # σ = 0.02: a few σ at most
    np.testing.assert_array_equal(children[~success], paper_children[~success])
    assert not np.array_equal(children[success], paper_children[success])


def test_fresh_fill_mutates_every_success_then_draws_fresh_genomes():
    method = make_method("me_scs", CFG, 5, MethodParams(batch_size=20, initial_population=20,
                                                        fill="fresh"), Seeding(corner_sampler))
    run(method, 1)
    successes = np.flatnonzero(method.archive.data("success"))
    assert 0 < len(successes) < 20
    children = method.ask()
    assert list(method.emitter.last_parents) == list(successes)
    assert len(children) == 20 and np.all(children[len(successes):, :2] >= 0.3)


@pytest.mark.parametrize("flags, message", [
    ({"success_sigma": 0.1}, "CMA-ES search points"),
    ({"fill": "fresh"}, "--fill fresh applies to"),
])
def test_options_a_method_has_no_use_for_are_refused(flags, message):
    with pytest.raises(UserError, match=message):
        make_method("cma_me" if "success_sigma" in flags else "me_rand", CFG, 0,
                    MethodParams(**flags))
    with pytest.raises(UserError, match="CMA-ES search points"):
        make_method("cma_es", CFG, 0, PARAMS, Seeding(corner_sampler))
    with pytest.raises(UserError, match="positive"):
        make_method("me_scs", CFG, 0, MethodParams(success_sigma=0.0))
    assert "me_scs" in SEEDABLE and "cma_mae" not in SEEDABLE and len(SEEDABLE) == len(METHODS) - 3


@pytest.mark.parametrize("name", ["me_scs", "nslc", "serene"])
def test_a_seeded_search_with_success_sigma_resumes_bit_for_bit(name, tmp_path):
    fill = "fresh" if name == "me_scs" else "elites"
    params = MethodParams(batch_size=20, initial_population=20, success_sigma=0.1, fill=fill)
    seeding = Seeding(corner_sampler, np.full((5, CFG.genome_size), 0.6))

    def state():
        return new_state("toy", make_method(name, CFG, 7, params, seeding), CFG, 7)

    resumed, _ = resumed_and_reference(state, tmp_path)
    again = restored(resumed.method, make_method(name, CFG, 7, params, seeding))
    np.testing.assert_array_equal(again.ask(), resumed.method.ask())
