"""The search that adapts its prior online (``--approach-shares bandit``): fresh genomes come
more and more from the approach family that succeeds, the others are still tried, and a search
with the bandit resumes bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.qd.bandit import EXPLORE, FamilyBandit
from pipeline.qd.generation import new_state
from pipeline.qd.methods import MethodParams, make_method
from pipeline.qd.state import StateError
from pipeline.qd.variation import Seeding
from pipeline.util.errors import UserError
from tests.qd.toy import CFG, resumed_and_reference, toy_batch

FAMILIES = 4
SUCCEEDING = 2  #: the toy sampler's family whose genomes land in the toy success corner
BANDIT = MethodParams(batch_size=50, initial_population=50, fill="fresh",
                      approach_shares="bandit")


class ToyFamilies:
    """A stand-in for ``FamilyPrior``: family f's genomes carry f in their last gene; only
    family ``SUCCEEDING`` aims at the success corner; family 3 cannot be drawn."""

    available = np.array([True, True, True, False])

    def families(self, genomes: np.ndarray) -> np.ndarray:
        return np.clip(np.floor((genomes[:, -1] + 1.0) * 2.0), 0, FAMILIES - 1).astype(int)

    def __call__(self, rng, n, families=None):
        if families is None:
            families = rng.choice(np.flatnonzero(self.available), size=n)
        genomes = rng.uniform(-1.0, 1.0, size=(n, CFG.genome_size))
        aims = np.asarray(families) == SUCCEEDING
        genomes[:, :2] = np.where(aims[:, None], rng.uniform(0.3, 1.0, (n, 2)),
                                  rng.uniform(-1.0, 0.0, (n, 2)))
        genomes[:, -1] = (np.asarray(families) + 0.5) / 2.0 - 1.0
        return genomes


def _fresh_share(method) -> tuple[float, int]:
    """(share of family ``SUCCEEDING`` among the fresh genomes the seeding drew at the tails of
    batches 2-5, success cells after them)."""
    fresh = []
    for _ in range(5):
        genomes = method.ask()
        fresh.append(genomes[len(genomes) - method.emitter.last_fresh:])
        method.tell(toy_batch(genomes))
    drawn = np.concatenate(fresh[1:])
    assert len(drawn) > 50  # most of each batch is fresh
    return (float(np.mean(ToyFamilies().families(drawn) == SUCCEEDING)),
            int(method.archive.data("success").sum()))


def test_the_bandit_chooses_the_family_that_succeeds_and_still_tries_the_others():
    bandit = FamilyBandit(np.array([True, True, True, False]))
    bandit.update(np.repeat([0, 1, 2], 100), np.arange(300) // 10 % 10 < 3)  # 30 % each
    bandit.update(np.repeat([0, 2], 100), np.zeros(200, bool))  # now 15 % for 0 and 2
    chosen = bandit.choose(np.random.default_rng(0), 2000)
    counts = np.bincount(chosen, minlength=4)
    assert counts[1] > 0.85 * 2000
    assert counts[0] > 0 and counts[2] > 0 and counts[3] == 0  # explored; never unavailable
    assert counts[0] + counts[2] < 2 * EXPLORE * 2000
    again = bandit.choose(np.random.default_rng(0), 2000)
    np.testing.assert_array_equal(chosen, again)  # deterministic per generator


def test_bandit_counts_round_trip_and_bad_counts_are_refused():
    bandit = FamilyBandit(np.ones(4, bool))
    bandit.update(np.array([0, 0, 3]), np.array([True, False, True]))
    other = FamilyBandit(np.ones(4, bool))
    other.load_state_dict(bandit.state_dict())
    assert other.drawn.tolist() == [2, 0, 0, 1] and other.successes.tolist() == [1, 0, 0, 1]
    with pytest.raises(StateError, match="between 0 and the draws"):
        other.load_state_dict({"drawn": np.zeros(4, np.int64),
                               "successes": np.ones(4, np.int64)})
    with pytest.raises(StateError, match="shape"):
        other.load_state_dict({"drawn": np.zeros(3, np.int64),
                               "successes": np.zeros(3, np.int64)})


def test_fresh_genomes_follow_the_succeeding_family_with_the_bandit_only():
    prior = make_method("me_scs", CFG, 3, MethodParams(batch_size=50, initial_population=50,
                                                       fill="fresh"), Seeding(ToyFamilies()))
    bandit = make_method("me_scs", CFG, 3, BANDIT, Seeding(ToyFamilies()))
    # Fresh genomes fill the batches while there are fewer than λ successes; without the
    # bandit they come a third from each family, as the initial population did.
    (share, cells), (bandit_share, bandit_cells) = _fresh_share(prior), _fresh_share(bandit)
    assert share < 0.5 and bandit_share > 0.7
    assert bandit_cells > 1.3 * cells  # the grasps are found sooner
    drawn = bandit.emitter.bandit.drawn
    assert drawn[3] == 0 and drawn[:3].min() > 0
    assert bandit.emitter.bandit.successes[SUCCEEDING] == bandit.emitter.bandit.successes.sum()


def test_a_search_with_the_bandit_resumes_bit_for_bit(tmp_path):
    def state():
        return new_state("toy", make_method("me_scs", CFG, 7, BANDIT, Seeding(ToyFamilies())),
                         CFG, 7)

    resumed_and_reference(state, tmp_path)


def test_a_bandit_without_families_or_fresh_fill_is_refused():
    with pytest.raises(UserError, match="--fill fresh"):
        make_method("me_scs", CFG, 0, MethodParams(approach_shares="bandit"),
                    Seeding(ToyFamilies()))
    with pytest.raises(ValueError, match="a seeding of families"):
        make_method("me_scs", CFG, 0, BANDIT, Seeding(lambda rng, n: np.zeros((n, 18))))
    from pipeline.seeding.search_config import generate_config

    with pytest.raises(UserError, match="needs --prior grasp, or --prior object on a robot"):
        generate_config("kuka_wsg50", "mug", "me_scs", 10, 0, fill="fresh",
                        approach_shares="bandit", prior="object")
