"""SERENE's emitter (see ``pipeline.qd.serene``), with its state as plain data."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.qd.base import batch_state, load_batch
from pipeline.qd.results import Batch
from pipeline.qd.state import array

EMITTER_POPULATION = 6
IMPROVEMENT_WINDOW = 3  #: generations averaged at each end of the improvement estimate


@dataclass(eq=False)  # compared by identity: emitters hold arrays
class FitnessEmitter:
    """The authors' "fitness emitter": an elitist (μ + 2μ) evolution strategy started around a
    rewarded genome."""

    ancestor: np.ndarray
    descriptor: np.ndarray  #: the rewarded genome's behaviour
    sigma: float
    population: Batch | None = None  #: None until its first 6 genomes are evaluated
    values: list[np.ndarray] = field(default_factory=list)  #: fitnesses after each generation
    first_values: list[np.ndarray] | None = None
    improvement: float = 0.0
    steps: int = 0
    most_novel: float = 0.0  #: novelty of its most novel member so far
    beaten: bool = False  #: a member more novel than the ancestor was found
    archive_candidates: Batch | None = None

    def ask(self, rng: np.random.Generator) -> np.ndarray:
        """6 mutants of the ancestor first, then 2 children of each member (N(0, σ²), clipped)."""
        parents = (self.ancestor[None].repeat(EMITTER_POPULATION, axis=0)
                   if self.population is None else self.population.genomes.repeat(2, axis=0))
        return np.clip(parents + rng.normal(0.0, self.sigma, size=parents.shape), -1.0, 1.0)

    def tell(self, batch: Batch) -> None:
        """Keep the 6 fittest of members and ``batch`` (members win ties)."""
        if self.population is None:
            self.population = batch
            return
        pool = self.population.concat(batch)
        best = np.argsort(-pool.fitness, kind="stable")[:EMITTER_POPULATION]  # parents win ties
        self.population = pool.take(best)
        self.values.append(self.population.fitness)
        self.steps += 1

    def estimate_improvement(self) -> None:
        """Set ``improvement``: mean fitness of the last 3 generations over the first 3."""
        if self.first_values is None:
            self.first_values = self.values[:IMPROVEMENT_WINDOW]
        gain = np.mean(self.values[-IMPROVEMENT_WINDOW:]) - np.mean(self.first_values)
        self.improvement = max(float(gain), 0.0)

    def stagnated(self, genome_size: int) -> bool:
        """The authors' "custom" stagnation test (needs well over 100 generations)."""
        window = int(20 * genome_size / EMITTER_POPULATION + 120)
        if self.steps <= window:
            return False
        values = np.array(self.values[-window:])
        early, late = values[:20], values[-20:]
        return bool(np.median(early) >= np.median(late) or early.max() >= late.max())

    def state_dict(self) -> dict:
        """The emitter as plain data (its per-generation fitnesses stacked)."""
        return {"ancestor": self.ancestor, "descriptor": self.descriptor, "sigma": self.sigma,
                "population": batch_state(self.population), "values": _stacked(self.values),
                "first_values": (None if self.first_values is None
                                 else _stacked(self.first_values)),
                "improvement": self.improvement, "steps": self.steps,
                "most_novel": self.most_novel, "beaten": self.beaten,
                "archive_candidates": batch_state(self.archive_candidates)}

    @classmethod
    def from_state(cls, state: dict) -> FitnessEmitter:
        """The emitter ``state_dict`` recorded.

        Raises:
            StateError: a malformed state.
        """
        first = state["first_values"]
        return cls(array(state["ancestor"], shape=(-1,), name="ancestor"),
                   array(state["descriptor"], shape=(3,), name="descriptor"),
                   state["sigma"], load_batch(state["population"]), _rows(state["values"]),
                   None if first is None else _rows(first), state["improvement"],
                   int(state["steps"]), state["most_novel"], bool(state["beaten"]),
                   load_batch(state["archive_candidates"]))


def _stacked(values: list[np.ndarray]) -> np.ndarray | list[np.ndarray]:
    """One (generations, members) array when every generation has as many members."""
    if not values:
        return np.zeros((0, EMITTER_POPULATION))
    return np.stack(values) if len({len(v) for v in values}) == 1 else list(values)


def _rows(values: np.ndarray | list) -> list[np.ndarray]:
    return [np.array(row) for row in values]
