"""SERENE (Paolo et al. 2021): Novelty Search exploration, CMA-ES exploitation, in chunks.

The budget is cut into chunks of 1,000 evaluations. Exploration chunks run NS (``population``),
adding 5 random children per generation to the novelty archive.
Rewarded solutions NS finds (successes here) become candidate emitters. When candidates exist,
the next chunk exploits them: each emitter is a CMA-ES (pyribs' optimiser, population 6)
started at a candidate, most novel first, that stops after ``PATIENCE`` generations without
improving its best objective. Each emitter generation adds 5 random solutions to the shared
novelty archive. An emitter still running when its chunk ends carries on in the next
exploitation chunk.

Simplifications, kept deliberately small: up to λ / 6 emitters run side by side (so one ask
still fills the workers) instead of strictly one after another, and promise is judged by
improvement of the objective alone (SERENE's novelty-based emitter ranking is not used).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ribs.emitters.opt import CMAEvolutionStrategy

from pipeline.qd.archives import archive_objective
from pipeline.qd.novelty import K_NEIGHBOURS
from pipeline.qd.population import PopulationSearch
from pipeline.qd.results import Batch

CHUNK = 1000
EMITTER_POPULATION = 6
EMITTER_ADDITIONS = 5  #: solutions of each emitter generation added to the novelty archive
EXPLORER_ADDITIONS = 5  #: random children of each NS generation added (official SERENE code)
EMITTER_SIGMA = 0.1  #: local refinement around a rewarded genome
PATIENCE = 5  #: emitter generations without improvement before it stops


@dataclass
class _Emitter:
    es: CMAEvolutionStrategy
    best: float
    stalled: int = 0


class Serene:
    """Alternating NS exploration and CMA-ES emitter exploitation chunks."""

    def __init__(self, name: str, genome_size: int, seed: int, *, population_size: int = 100,
                 sigma: float = 0.5, gene_probability: float = 0.3,
                 k_neighbors: int = K_NEIGHBOURS, chunk: int = CHUNK,
                 emitter_population: int = EMITTER_POPULATION,
                 emitter_additions: int = EMITTER_ADDITIONS) -> None:
        self.name = name
        self.genome_size = genome_size
        self.chunk = chunk
        self.emitter_population = emitter_population
        self.emitter_additions = emitter_additions
        self.max_emitters = max(1, population_size // emitter_population)
        self.explorer = PopulationSearch("ns", "novelty", genome_size, seed,
                                         population_size=population_size, sigma=sigma,
                                         gene_probability=gene_probability,
                                         k_neighbors=k_neighbors,
                                         archive_additions=EXPLORER_ADDITIONS,
                                         archive_rule="random")
        self.seeds = np.random.SeedSequence([seed, 1])
        self.rng = np.random.default_rng(self.seeds.spawn(1)[0])
        self.phase = "explore"
        self.phase_evaluations = 0
        self.candidates: list[tuple[float, np.ndarray, float]] = []  #: (novelty, genome, obj)
        self.emitters: list[_Emitter] = []
        self.phases: list[str] = []  #: the phase of every ask, for inspection

    def ask(self) -> np.ndarray:
        self.phases.append(self.phase)
        if self.phase == "explore":
            return self.explorer.ask()
        while len(self.emitters) < self.max_emitters and self.candidates:
            _, genome, objective = self.candidates.pop(0)
            es = CMAEvolutionStrategy(EMITTER_SIGMA, self.genome_size,
                                      batch_size=self.emitter_population,
                                      seed=self.seeds.spawn(1)[0])
            es.reset(genome)
            self.emitters.append(_Emitter(es, objective))
        # Clipped like the CMA methods' genomes (see pipeline.qd.cma).
        return np.clip(np.concatenate([e.es.ask() for e in self.emitters]), -1.0, 1.0)

    def tell(self, batch: Batch) -> None:
        if self.phase == "explore":
            self._collect_candidates(batch)  # before the explorer archives some of them
            self.explorer.tell(batch)
        else:
            self._tell_emitters(batch)
        self.phase_evaluations += len(batch)
        exhausted = self.phase == "exploit" and not (self.emitters or self.candidates)
        if self.phase_evaluations >= self.chunk or exhausted:
            exploit = self.phase == "explore" and bool(self.candidates or self.emitters)
            self.phase = "exploit" if exploit else "explore"
            self.phase_evaluations = 0

    def _collect_candidates(self, batch: Batch) -> None:
        rewarded = np.flatnonzero(batch.success)
        if len(rewarded) == 0:
            return
        novelty = self.explorer.novelty(batch, np.zeros(len(batch), dtype=bool))[rewarded]
        objective = archive_objective(batch.success, batch.fitness)
        for i, nov in zip(rewarded, novelty, strict=True):
            self.candidates.append((float(nov), batch.genomes[i], float(objective[i])))
        self.candidates.sort(key=lambda c: -c[0])  # most novel first (stable)

    def _tell_emitters(self, batch: Batch) -> None:
        objective = archive_objective(batch.success, batch.fitness)
        n = self.emitter_population
        if len(batch) < n * len(self.emitters):
            return  # the budget cut the last generation short; nothing is asked after it
        survivors = []
        for k, emitter in enumerate(self.emitters):
            rows = np.arange(k * n, (k + 1) * n)
            values = objective[rows]
            order = np.argsort(-values, kind="stable")
            emitter.es.tell(order, values[order], num_parents=n // 2)
            if values.max() > emitter.best:
                emitter.best, emitter.stalled = float(values.max()), 0
            else:
                emitter.stalled += 1
            added = np.sort(self.rng.choice(rows, size=min(self.emitter_additions, n),
                                            replace=False))
            self.explorer.add_to_archive(batch, added)
            # Patience only: CMA-ES's own "flat fitness" stop would end every emitter whose
            # six children all fail, which is most of them on grasping.
            if emitter.stalled < PATIENCE:
                survivors.append(emitter)
        self.emitters = survivors
