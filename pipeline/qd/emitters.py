"""The paper's MAP-Elites variation operator as a pyribs emitter: pick parents, mutate genes.

pyribs' ``GaussianEmitter`` perturbs every gene and samples parents uniformly; the paper mutates
each gene with probability 0.3 (σ = 0.5, no crossover) and ME-scs picks its parents among the
successful elites first. This is the smallest piece pyribs lacks.
"""

from __future__ import annotations

import numpy as np
from ribs.emitters import EmitterBase

SELECTIONS = ("uniform", "success")


class ParentSelectionEmitter(EmitterBase):
    """Uniform random genomes until the archive holds an elite, then mutated elites.

    Args:
        archive: the method's archive (a ``GridArchive`` with a ``success`` field).
        selection: ``"uniform"`` (ME-rand: parents uniform among elites) or ``"success"``
            (ME-scs: parents uniform among successful elites, filled up with uniformly drawn
            elites when there are fewer successes than ``batch_size``).
        sigma: standard deviation of the Gaussian mutation, e.g. ``0.5``.
        gene_probability: probability that a gene is mutated, e.g. ``0.3``.
        batch_size: λ, offspring per ``ask()``.
        initial_population: uniform random genomes asked first, e.g. ``100``.
        seed: seed of this emitter's generator.
    """

    def __init__(self, archive, *, selection: str, sigma: float = 0.5,
                 gene_probability: float = 0.3, batch_size: int = 100,
                 initial_population: int = 100, seed: int | None = None) -> None:
        if selection not in SELECTIONS:
            raise ValueError(f"selection must be one of {SELECTIONS}, got {selection!r}")
        super().__init__(archive, solution_dim=archive.solution_dim,
                         bounds=[(-1.0, 1.0)] * archive.solution_dim,
                         lower_bounds=None, upper_bounds=None)
        self.selection = selection
        self.sigma = sigma
        self.gene_probability = gene_probability
        self.batch_size = batch_size
        self.initial_population = initial_population
        self.rng = np.random.default_rng(seed)
        self.asked = 0
        self.last_parents: np.ndarray | None = None  #: archive indices of the last parents

    def _uniform(self, n: int) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, size=(n, self.solution_dim))

    def select_parents(self) -> np.ndarray:
        """Archive rows (positions in ``archive.data()``) of the next λ parents."""
        data = self.archive.data(["index", "success"])
        n = len(data["index"])
        if self.selection == "uniform":
            return self.rng.integers(0, n, size=self.batch_size)
        successes = np.flatnonzero(data["success"])
        if len(successes) >= self.batch_size:
            return successes[self.rng.integers(0, len(successes), size=self.batch_size)]
        fill = self.rng.integers(0, n, size=self.batch_size - len(successes))
        return np.concatenate([successes, fill])

    def ask(self) -> np.ndarray:
        if self.asked < self.initial_population or self.archive.empty:
            n = self.initial_population if self.asked == 0 else self.batch_size
            self.asked += n
            self.last_parents = None
            return self._uniform(n)
        rows = self.select_parents()
        parents = self.archive.data("solution")[rows]
        self.last_parents = rows
        mask = self.rng.random(parents.shape) < self.gene_probability
        children = parents + mask * self.rng.normal(0.0, self.sigma, size=parents.shape)
        self.asked += len(children)
        return np.clip(children, -1.0, 1.0)
