"""Population-based searches: Random, Fit, NS, NSLC, NSMBS (§4.2; all but Random and Fit with
an unbounded novelty archive).

One (μ + λ) loop: each of the μ = 100 individuals of the population gets one mutated child,
then μ survivors are chosen from parents and children by the method's rule:

- ``random`` (Random): μ drawn at random, "randomly generate a new population for the next
  generation" (paper §4.3.3; the authors' code samples μ of parents + children);
- ``novelty`` (NS): most novel first;
- ``fitness`` (Fit): fittest first (success + fitness, ties broken at random);
- ``nslc`` (NSLC): NSGA-II fronts over novelty and local competition (pyribs' ``NSLCRanker``);
  local competition counts how many of the 50 nearest archived behaviours are less fit;
- ``tournament`` (NSMBS): μ tournaments of 15, candidates drawn from *eligible* individuals
  only, the most novel wins.

Methods that need a descriptor for every individual (NS, NSLC) give non-eligible ones the
paper's sentinel; NSMBS never ranks them and never archives them, so it needs none. Random and
Fit use no novelty at all. Novelty is measured against the archive (as it stood before this
generation) and the pool, each individual itself excluded; then the 40 most novel children join
the archive (SERENE's explorer: 5 random ones). Ties in novelty are broken at random in NS
survival and in the archive additions (NSLC keeps ``NSLCRanker``'s order, an NSMBS tournament
its first best).
"""

from __future__ import annotations

import numpy as np
from ribs.emitters.rankers import NSLCRanker

from pipeline.qd.archives import archive_objective
from pipeline.qd.base import Method, batch_state, load_batch
from pipeline.qd.novelty import K_NEIGHBOURS, novelty_archive, pool_novelty, with_sentinel
from pipeline.qd.results import Batch
from pipeline.qd.ribs_state import archive_state, load_archive_state
from pipeline.qd.state import array, restore_rng, rng_state
from pipeline.qd.variation import Seeding, mutate, parent_sigmas

SURVIVAL_RULES = ("random", "novelty", "fitness", "nslc", "tournament")
WITHOUT_NOVELTY = ("random", "fitness")  #: rules that keep no novelty archive
#: Which children join the novelty archive: the most novel (NS, NSLC, NSMBS, as the authors'
#: code does; the paper gives only their number) or random ones (SERENE's explorer, as in the
#: official SERENE code).
ARCHIVE_RULES = ("novelty", "random")
ARCHIVE_ADDITIONS = 40  #: n_A, children added to the novelty archive per generation
NSLC_NEIGHBOURS = 50  #: neighbours for NSLC's local quality (paper: sparse task)
TOURNAMENT_SIZE = 15  #: NSMBS


class PopulationSearch(Method):
    """(μ + λ) evolution whose survivors are chosen by ``survival`` (see the module doc).

    ``seeding`` says where the first population comes from (default: uniform, the paper);
    ``success_sigma`` is σ for the children of successful individuals (None: ``sigma``).
    """

    def __init__(self, name: str, survival: str, genome_size: int, seed: int, *,
                 population_size: int = 100, sigma: float = 0.5, gene_probability: float = 0.3,
                 k_neighbors: int = K_NEIGHBOURS, archive_additions: int = ARCHIVE_ADDITIONS,
                 archive_rule: str = "novelty", nslc_neighbors: int = NSLC_NEIGHBOURS,
                 tournament_size: int = TOURNAMENT_SIZE, seeding: Seeding = Seeding(),
                 success_sigma: float | None = None) -> None:
        if survival not in SURVIVAL_RULES:
            raise ValueError(f"survival must be one of {SURVIVAL_RULES}, got {survival!r}")
        if archive_rule not in ARCHIVE_RULES:
            raise ValueError(f"archive_rule must be one of {ARCHIVE_RULES}, got "
                             f"{archive_rule!r}")
        super().__init__(name)
        self.archive_rule = archive_rule
        self.survival = survival
        self.genome_size = genome_size
        self.population_size = population_size
        self.sigma = sigma
        self.gene_probability = gene_probability
        self.archive_additions = archive_additions
        self.tournament_size = tournament_size
        self.k_neighbors = k_neighbors
        self.nslc_neighbors = nslc_neighbors
        self.seeding, self.success_sigma = seeding, success_sigma
        self.rng = np.random.default_rng(seed)
        self.archive = novelty_archive(genome_size, k_neighbors, seed=seed)
        self.population: Batch | None = None
        self.archived = np.zeros(0, dtype=bool)  #: which population members are archived
        self.generations = 0

    def _ask(self) -> np.ndarray:
        if self.population is None:
            return self.seeding.initial_population(self.rng, self.population_size,
                                                   self.genome_size)
        sigma = parent_sigmas(self.population.success, self.sigma, self.success_sigma)
        return mutate(self.population.genomes, self.rng, sigma, self.gene_probability)

    def _tell(self, batch: Batch) -> None:
        pool = batch if self.population is None else self.population.concat(batch)
        archived = np.concatenate([self.archived, np.zeros(len(batch), dtype=bool)])
        keep = self._survivors(pool, archived)
        if self.survival not in WITHOUT_NOVELTY:
            # Novelty as the survivors saw it: against the archive before this generation.
            archived[len(archived) - len(batch) + self._archive(batch, pool, archived)] = True
        self.population = pool.take(keep)
        self.archived = archived[keep]
        self.generations += 1

    def _state(self) -> dict:
        return {"rng": rng_state(self.rng), "archive": archive_state(self.archive),
                "population": batch_state(self.population), "archived": self.archived,
                "generations": self.generations}

    def _load_state(self, state: dict) -> None:
        self.rng = restore_rng(state["rng"])
        load_archive_state(self.archive, state["archive"])
        self.population = load_batch(state["population"])
        self.archived = array(state["archived"], dtype=bool, shape=(-1,), name="archived")
        self.generations = int(state["generations"])

    def novelty(self, pool: Batch, archived: np.ndarray, **local) -> np.ndarray:
        """Novelty of the pool's rows (sentinel for non-eligible ones), see ``pool_novelty``."""
        return pool_novelty(with_sentinel(pool.descriptors, pool.eligible), archived,
                            self.archive, self.k_neighbors, **local)

    def _survivors(self, pool: Batch, archived: np.ndarray) -> np.ndarray:
        mu = self.population_size
        if self.survival == "random":
            return np.sort(self.rng.choice(len(pool), size=min(mu, len(pool)), replace=False))
        objective = archive_objective(pool.success, pool.fitness)
        if self.survival == "fitness":
            order = self.rng.permutation(len(pool))
            return order[np.argsort(-objective[order], kind="stable")][:mu]
        if self.survival == "tournament":
            return self._tournaments(pool, archived)
        if self.survival == "novelty":
            # Ties at random: every non-touching individual has novelty 0 once the sentinel
            # cluster holds k points, and a stable sort would keep the same old parents.
            order = self.rng.permutation(len(pool))
            return order[np.argsort(-self.novelty(pool, archived)[order], kind="stable")][:mu]
        novelty, local = self.novelty(pool, archived, objective=objective,
                                      local_k=self.nslc_neighbors)
        order, _ = NSLCRanker().rank(None, None, {},
                                     {"novelty": novelty, "local_competition": local})
        return order[:mu]

    def _tournaments(self, pool: Batch, archived: np.ndarray) -> np.ndarray:
        eligible = np.flatnonzero(pool.eligible)
        if len(eligible) == 0:  # nothing touched yet: keep the children, they are random
            # (fewer than μ when the budget cut the first generation short)
            return np.arange(max(len(pool) - self.population_size, 0), len(pool))
        novelty = self._eligible_novelty(pool, archived)[eligible]
        picks = self.rng.integers(0, len(eligible), size=(self.population_size,
                                                          self.tournament_size))
        return eligible[picks[np.arange(len(picks)), np.argmax(novelty[picks], axis=1)]]

    def _eligible_novelty(self, pool: Batch, archived: np.ndarray) -> np.ndarray:
        """NSMBS's novelty: eligible rows among eligible behaviours only (it archives no
        others, so it never sees the sentinel); -inf for the rest."""
        eligible = np.flatnonzero(pool.eligible)
        novelty = np.full(len(pool), -np.inf)
        if len(eligible):
            novelty[eligible] = pool_novelty(pool.descriptors[eligible], archived[eligible],
                                             self.archive, self.k_neighbors)
        return novelty

    def _archive(self, batch: Batch, pool: Batch, archived: np.ndarray) -> np.ndarray:
        """Add ``archive_additions`` children of ``batch`` (the last rows of ``pool``;
        eligible ones only for NSMBS) to the archive, by ``archive_rule``; returns their rows
        in ``batch``."""
        children = slice(len(pool) - len(batch), len(pool))
        candidates = (np.flatnonzero(batch.eligible) if self.survival == "tournament"
                      else np.arange(len(batch)))
        if len(candidates) == 0:
            return candidates
        n = min(self.archive_additions, len(candidates))
        if self.archive_rule == "random":
            chosen = np.sort(self.rng.choice(candidates, size=n, replace=False))
        else:
            novelty = (self._eligible_novelty(pool, archived) if self.survival == "tournament"
                       else self.novelty(pool, archived))[children][candidates]
            order = self.rng.permutation(len(candidates))  # ties at random
            chosen = np.sort(candidates[order[np.argsort(-novelty[order], kind="stable")][:n]])
        self.add_to_archive(batch, chosen)
        return chosen

    def add_to_archive(self, batch: Batch, rows: np.ndarray) -> None:
        """Add ``batch``'s ``rows`` to the novelty archive (the sentinel for non-touches)."""
        self.archive.add(batch.genomes[rows],
                         archive_objective(batch.success[rows], batch.fitness[rows]),
                         with_sentinel(batch.descriptors[rows], batch.eligible[rows]))

