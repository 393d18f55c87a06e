"""The paper's variation operator, shared by every method that mutates parents.

Each gene is perturbed with probability ``gene_probability`` by N(0, σ²) and clipped to the
genome box [-1, 1]; no crossover (paper §4.2). The order of the two random draws is part of
the determinism contract: checkpoints and committed results depend on it.
"""

from __future__ import annotations

import numpy as np


def mutate(parents: np.ndarray, rng: np.random.Generator, sigma: float = 0.5,
           gene_probability: float = 0.3) -> np.ndarray:
    """Mutated copies of ``parents`` (n, genome_size), clipped to [-1, 1]."""
    parents = np.asarray(parents, dtype=float)
    mask = rng.random(parents.shape) < gene_probability
    children = parents + mask * rng.normal(0.0, sigma, size=parents.shape)
    return np.clip(children, -1.0, 1.0)


def uniform_genomes(rng: np.random.Generator, n: int, size: int) -> np.ndarray:
    """``n`` genomes drawn uniformly from [-1, 1]^size."""
    return rng.uniform(-1.0, 1.0, size=(n, size))
