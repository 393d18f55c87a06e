"""The paper's 15 QD methods behind one ask/tell interface, selectable by name.

Every method asks for genomes and is told the evaluated batch; the generate loop also offers
every batch to the outcome archive (``pipeline.qd.metrics``), so the metrics never depend on
a method's own archive. Add a method by registering a factory in ``METHODS``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pipeline.errors import UserError
from pipeline.qd.archives import archive_objective, grid_archive
from pipeline.qd.base import Method
from pipeline.qd.cma import LEARNING_RATES, CmaSearch
from pipeline.qd.emitters import ParentSelectionEmitter
from pipeline.qd.population import PopulationSearch
from pipeline.qd.results import Batch
from pipeline.qd.ribs_state import archive_state, load_archive_state
from pipeline.qd.serene import Serene
from pipeline.sim.robot_config import RobotConfig


@dataclass(frozen=True)
class MethodParams:
    """Paper defaults (§4.3.3): μ = λ = 100, σ = 0.5, per-gene mutation probability 0.3."""

    batch_size: int = 100
    initial_population: int = 100
    sigma: float = 0.5
    gene_probability: float = 0.3


class MapElites(Method):
    """MAP-Elites on the 24 × 25 × 25 grid with a parent-selection rule (ME-rand, ME-scs)."""

    def __init__(self, name: str, selection: str, cfg: RobotConfig, seed: int,
                 params: MethodParams) -> None:
        super().__init__(name)
        self.archive = grid_archive(cfg, seed=seed)
        self.emitter = ParentSelectionEmitter(
            self.archive, selection=selection, sigma=params.sigma,
            gene_probability=params.gene_probability, batch_size=params.batch_size,
            initial_population=params.initial_population, seed=seed + 1)

    def _ask(self) -> np.ndarray:
        return self.emitter.ask()

    def _tell(self, batch: Batch) -> None:
        mask = batch.eligible  # non-eligible evaluations never occupy a cell
        if mask.any():
            objective = archive_objective(batch.success[mask], batch.fitness[mask])
            info = self.archive.add(batch.genomes[mask], objective, batch.descriptors[mask],
                                    success=batch.success[mask], fitness=batch.fitness[mask])
            self.emitter.tell(batch.genomes[mask], objective, batch.descriptors[mask], info)

    def _state(self) -> dict:
        return {"archive": archive_state(self.archive), "emitter": self.emitter.state_dict()}

    def _load_state(self, state: dict) -> None:
        load_archive_state(self.archive, state["archive"])
        self.emitter.load_state_dict(state["emitter"])


def _map_elites(name: str, selection: str):
    return lambda cfg, seed, p: MapElites(name, selection, cfg, seed, p)


def _population(name: str, survival: str):
    return lambda cfg, seed, p: PopulationSearch(
        name, survival, cfg.genome_size, seed, population_size=p.batch_size, sigma=p.sigma,
        gene_probability=p.gene_probability)


def _cma(name: str):
    return lambda cfg, seed, p: CmaSearch(name, cfg, seed, learning_rate=LEARNING_RATES[name])


def _serene(cfg: RobotConfig, seed: int, p: MethodParams) -> Serene:
    return Serene("serene", cfg.genome_size, seed, population_size=p.batch_size, sigma=p.sigma,
                  gene_probability=p.gene_probability)


METHODS: dict[str, Callable[[RobotConfig, int, MethodParams], Method]] = {
    "random": _population("random", "random"),
    "fit": _population("fit", "fitness"),
    "ns": _population("ns", "novelty"),
    "nslc": _population("nslc", "nslc"),
    "nsmbs": _population("nsmbs", "tournament"),
    "serene": _serene,
    "cma_es": _cma("cma_es"),
    "cma_me": _cma("cma_me"),
    "cma_mae": _cma("cma_mae"),
    "me_rand": _map_elites("me_rand", "uniform"),
    "me_scs": _map_elites("me_scs", "success"),
    "me_fit": _map_elites("me_fit", "fitness"),
    "me_nov": _map_elites("me_nov", "novelty"),
    "me_nov_fit": _map_elites("me_nov_fit", "novelty_fitness"),
    "me_nov_scs": _map_elites("me_nov_scs", "novelty_success"),
}


def method_key(name: str) -> str:
    """The registry key of a method name as users write it ("CMA-MAE" → "cma_mae").

    Raises:
        UserError: unknown method (lists the known ones).
    """
    key = name.strip().lower().replace("-", "_")
    if key not in METHODS:
        raise UserError(f"unknown method '{name}'; available: {', '.join(sorted(METHODS))}")
    return key


def make_method(name: str, cfg: RobotConfig, seed: int,
                params: MethodParams = MethodParams()) -> Method:
    """A new method by name (see ``method_key``), seeded with ``seed``.

    Raises:
        UserError: unknown method.
    """
    return METHODS[method_key(name)](cfg, seed, params)
