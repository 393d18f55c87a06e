"""Which approach family a search's fresh genomes come from, learnt from this run's successes.

A Thompson-sampling bandit over the families a seeding can draw (``pipeline.seeding.families``):
each fresh genome's family is the one whose success rate, drawn from its Beta posterior
(uniform prior, the fresh genomes of that family evaluated so far), is highest; one in
``EXPLORE`` is any available family, so a family that has not paid yet is still tried. An
object's easy grasps are found first, and a family that succeeds rarely still gets its draws.
Everything it knows is two counts per family, plain data in the method's checkpoint.
"""

from __future__ import annotations

import numpy as np

from pipeline.qd.state import StateError, array

EXPLORE = 0.1  #: share of fresh genomes whose family is drawn uniformly among the available


class FamilyBandit:
    """Counts of fresh genomes and their successes per family; ``choose`` the next ones.

    Args:
        available: (k,) bool: which families can be drawn at all.
    """

    def __init__(self, available: np.ndarray) -> None:
        self.available = np.asarray(available, bool)
        if not self.available.any():
            raise ValueError("a bandit needs at least one available family")
        self.drawn = np.zeros(len(self.available), dtype=np.int64)
        self.successes = np.zeros(len(self.available), dtype=np.int64)

    def choose(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n,) family index of each of the next ``n`` fresh genomes, drawn with ``rng``."""
        arms = np.flatnonzero(self.available)
        s, d = self.successes[arms], self.drawn[arms]
        sampled = rng.beta(1.0 + s, 1.0 + d - s, size=(n, len(arms)))
        chosen = arms[np.argmax(sampled, axis=1)]
        explore = rng.random(n) < EXPLORE
        chosen[explore] = arms[rng.integers(0, len(arms), size=int(explore.sum()))]
        return chosen

    def update(self, families: np.ndarray, success: np.ndarray) -> None:
        """Count evaluated fresh genomes of ``families`` (n,) and which succeeded (n,)."""
        families = np.asarray(families, int)
        np.add.at(self.drawn, families, 1)
        np.add.at(self.successes, families, np.asarray(success, bool).astype(np.int64))

    def state_dict(self) -> dict:
        return {"drawn": self.drawn.copy(), "successes": self.successes.copy()}

    def load_state_dict(self, state: dict) -> None:
        """Continue from ``state_dict()``'s data.

        Raises:
            StateError: counts of another length, negative, or more successes than draws.
        """
        k = len(self.available)
        drawn = array(state["drawn"], dtype=np.int64, shape=(k,), name="bandit drawn")
        successes = array(state["successes"], dtype=np.int64, shape=(k,),
                          name="bandit successes")
        if (successes < 0).any() or (successes > drawn).any():
            raise StateError("bandit counts: successes must lie between 0 and the draws")
        self.drawn, self.successes = drawn.copy(), successes.copy()
