"""The paper's variation operator, shared by every method that mutates parents, and where fresh
genomes come from.

Each gene is perturbed with probability ``gene_probability`` by N(0, σ²) and clipped to the
genome box [-1, 1]; no crossover (paper §4.2). The order of the two random draws is part of
the determinism contract: checkpoints and committed results depend on it.

Fresh genomes (the initial population, and whatever a method draws instead of mutating) are
uniform in the paper. A ``Seeding`` can replace them: a sampler that draws genomes with the
method's own generator (e.g. the object prior of ``pipeline.seeding.priors``, built outside this
package because it needs the mesh) and genomes that open the initial population (e.g. another
run's successes). The sampler holds no state of its own, so checkpoints stay exact.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: ``(rng, n) → (n, genome_size)`` genomes in [-1, 1], drawn with ``rng`` only
GenomeSampler = Callable[[np.random.Generator, int], np.ndarray]


def mutate(parents: np.ndarray, rng: np.random.Generator, sigma: float | np.ndarray = 0.5,
           gene_probability: float = 0.3) -> np.ndarray:
    """Mutated copies of ``parents`` (n, genome_size), clipped to [-1, 1].

    ``sigma`` is one σ for every parent, or one per parent (n,): the random draws are the same
    either way, only their scale differs.
    """
    parents = np.asarray(parents, dtype=float)
    if np.ndim(sigma) == 1:
        sigma = np.asarray(sigma, dtype=float)[:, None]
    mask = rng.random(parents.shape) < gene_probability
    children = parents + mask * rng.normal(0.0, sigma, size=parents.shape)
    return np.clip(children, -1.0, 1.0)


def parent_sigmas(success: np.ndarray, sigma: float,
                  success_sigma: float | None) -> float | np.ndarray:
    """σ for each child: ``success_sigma`` for children of successful parents, ``sigma`` for
    the rest; just ``sigma`` (the paper's) when ``success_sigma`` is None."""
    if success_sigma is None:
        return sigma
    return np.where(np.asarray(success, dtype=bool), success_sigma, sigma).astype(float)


def uniform_genomes(rng: np.random.Generator, n: int, size: int) -> np.ndarray:
    """``n`` genomes drawn uniformly from [-1, 1]^size."""
    return rng.uniform(-1.0, 1.0, size=(n, size))


@dataclass(frozen=True)
class Seeding:
    """Where a method's fresh genomes come from; the default is the paper's uniform draws.

    Args:
        sampler: draws fresh genomes with the method's generator, e.g.
            ``pipeline.seeding.priors.ObjectPrior``; None: uniform.
        initial: (k, genome_size) genomes that open the initial population, the rest of it
            drawn (only the first ``initial_population`` are used); None: none.
    """

    sampler: GenomeSampler | None = None
    initial: np.ndarray | None = None

    @property
    def is_default(self) -> bool:
        """Whether this is the paper's: uniform genomes only."""
        return self.sampler is None and self.initial is None

    @property
    def has_families(self) -> bool:
        """Whether the sampler draws approach families on request (``family_prior``):
        ``sampler(rng, n, families)``, ``sampler.families(genomes)``, ``sampler.available``."""
        return hasattr(self.sampler, "families")

    def draw(self, rng: np.random.Generator, n: int, size: int,
             families: np.ndarray | None = None) -> np.ndarray:
        """``n`` fresh genomes (genome i of family ``families[i]`` where given).

        Raises:
            ValueError: the sampler returned another shape.
        """
        if self.sampler is None:
            return uniform_genomes(rng, n, size)
        genomes = np.asarray(self.sampler(rng, n) if families is None else
                             self.sampler(rng, n, families), dtype=float)
        if genomes.shape != (n, size):
            raise ValueError(f"genome sampler returned shape {genomes.shape}, not {(n, size)}")
        return np.clip(genomes, -1.0, 1.0)

    def initial_population(self, rng: np.random.Generator, n: int, size: int) -> np.ndarray:
        """The first ``n`` genomes of a search: the given ones, then fresh ones."""
        given = np.zeros((0, size)) if self.initial is None else np.asarray(self.initial,
                                                                            float)[:n]
        if len(given) == 0:
            return self.draw(rng, n, size)
        if given.shape[1] != size:
            raise ValueError(f"initial genomes have {given.shape[1]} genes, not {size}")
        rest = n - len(given)
        return np.clip(given, -1.0, 1.0) if rest == 0 else np.concatenate(
            [np.clip(given, -1.0, 1.0), self.draw(rng, rest, size)])
