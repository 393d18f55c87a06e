"""CMA-ES, CMA-ME and CMA-MAE: pyribs' ``EvolutionStrategyEmitter``s on a soft-threshold grid.

All three are CMA-MAE with a different archive learning rate α (Fontaine & Nikolaidis 2023): α = 1
is CMA-ME (a cell's threshold jumps to its elite), α = 0 is CMA-ES (thresholds stay at f_min, so the
improvement ranking is the objective alone and diversity plays no part), and α = 0.01 with f_min =
−1 is CMA-MAE. Paper defaults: 15 emitters × 36 solutions (a generation is 540 evaluations, whatever
``--batch-size`` says); σ0 = 0.5 (the paper does not give σ0; the authors' code uses 0.5), one
starting mean for all emitters. Every solution, eligible or not, goes back to its emitter;
non-eligible ones get the paper's sentinel descriptor and objective 0.

Consequences of running pyribs as the paper did, kept on purpose:

- CMA-ES's stopping criteria restart an emitter (from a random archive elite) when a batch's ranking
  values are all equal. With α = 0 every failure scores the same, so on grasping, where most batches
  hold no success, CMA-ES restarts almost every generation: in practice it samples 36 genomes around
  a recent solution rather than adapting a covariance.
- The sentinel (0, 0, 0) occupies a real cell of the method's grid. In CMA-MAE that cell's threshold
  creeps up from f_min towards 0, so non-touching solutions keep "improving" it.

When the budget cuts a generation short, the ES is told nothing (it cannot take a partial
generation); if the run is later extended, the next ask returns the rest of that generation and
the ES is told the whole of it, as in a run that was never cut.

Genomes are clipped to the box [-1, 1] before evaluation rather than passing bounds to pyribs: its
ES resamples out-of-box genes until they fit, and once a step size has grown on the flat grasping
landscape that loop took ~60 ms per genome (minutes per run on the toy problem). The ES keeps its
unclipped samples; only the evaluated genome is repaired.
"""

from __future__ import annotations

import numpy as np
from ribs.emitters import EvolutionStrategyEmitter
from ribs.schedulers import Scheduler

from pipeline.qd.archives import grid_archive
from pipeline.qd.base import Method, batch_state, load_batch
from pipeline.qd.novelty import with_sentinel
from pipeline.qd.results import Batch
from pipeline.qd.ribs_state import (
    archive_state,
    load_archive_state,
    load_scheduler_state,
    scheduler_state,
)
from pipeline.qd.variation import uniform_genomes
from pipeline.sim.robot_config import RobotConfig

N_EMITTERS = 15
EMITTER_BATCH = 36
THRESHOLD_MIN = -1.0  #: f_min; objectives (fitness, 0 unless success) lie in [0, 1]
LEARNING_RATES = {"cma_es": 0.0, "cma_me": 1.0, "cma_mae": 0.01}


class CmaSearch(Method):
    """A pyribs scheduler of CMA-ES emitters from one uniformly drawn starting mean."""

    #: 2: the authors' objective (fitness, 0 unless success) and, for CMA-ME, their rules
    #: (1 ranked success + fitness, and ran CMA-ME as Fontaine et al. 2020 did)
    STATE_VERSION = 2

    def __init__(self, name: str, cfg: RobotConfig, seed: int, *, learning_rate: float,
                 n_emitters: int = N_EMITTERS, emitter_batch: int = EMITTER_BATCH,
                 sigma0: float = 0.5) -> None:
        super().__init__(name)
        self.learning_rate = learning_rate
        self.archive = grid_archive(cfg, seed=seed, learning_rate=learning_rate,
                                    threshold_min=THRESHOLD_MIN)
        seeds = np.random.SeedSequence(seed).spawn(n_emitters + 1)
        # One uniform starting mean shared by every emitter, as in the CMA-ME/CMA-MAE papers
        # and the authors' code.
        x0 = uniform_genomes(np.random.default_rng(seeds[0]), 1, cfg.genome_size)[0]
        # The authors' rules for all three (their pyribs interface, as pyribs' CMA-MAE
        # recipe): improvement over the cell threshold, the better half as parents, CMA-ES's own
        # stopping criteria. With f_min = -1 nearly every solution "improves", so pyribs'
        # "filter" rule would make all 36 parents and leave no selection pressure.
        rules = {"ranker": "imp", "selection_rule": "mu", "restart_rule": "basic"}
        emitters = [EvolutionStrategyEmitter(self.archive, x0=x0, sigma0=sigma0,
                                             batch_size=emitter_batch, seed=emitter_seed,
                                             **rules)
                    for emitter_seed in seeds[1:]]
        self.scheduler = Scheduler(self.archive, emitters)
        self.generation: np.ndarray | None = None  #: the clipped genomes of the ES's ask
        self.partial: Batch | None = None  #: results of a generation the budget cut short

    def _ask(self) -> np.ndarray:
        if self.partial is not None:  # an extended run: finish the cut generation first
            return self.generation[len(self.partial):]
        self.generation = np.clip(self.scheduler.ask(), -1.0, 1.0)
        return self.generation

    def _tell(self, batch: Batch) -> None:
        if self.partial is not None:
            batch, self.partial = self.partial.concat(batch), None
        if len(batch) < len(self.generation):
            # The budget cut the generation short; an ES cannot take a partial one.
            self.partial = batch
            return
        # The authors' objective: the fitness, 0 unless success (not our archives' success +
        # fitness). The scale matters once α > 0: an empty cell's threshold is f_min = -1, so
        # a failure in a new cell improves by 1, more than any success in a failure's cell.
        self.scheduler.tell(batch.fitness,
                            with_sentinel(batch.descriptors, batch.eligible),
                            success=batch.success, fitness=batch.fitness)

    def _state(self) -> dict:
        return {"archive": archive_state(self.archive),
                "scheduler": scheduler_state(self.scheduler), "generation": self.generation,
                "partial": batch_state(self.partial)}

    def _load_state(self, state: dict) -> None:
        load_archive_state(self.archive, state["archive"])
        load_scheduler_state(self.scheduler, state["scheduler"])
        self.generation = state["generation"]
        self.partial = load_batch(state["partial"])
