"""The paper's 15 QD methods behind one ask/tell interface, selectable by name.

Every method asks for genomes and is told the evaluated batch; the generate loop also offers
every batch to the outcome archive (``pipeline.qd.metrics``), so the metrics never depend on
a method's own archive. Add a method by registering a factory in ``METHODS``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pipeline.qd.archives import archive_objective, grid_archive
from pipeline.qd.base import Method
from pipeline.qd.cma import LEARNING_RATES, CmaSearch
from pipeline.qd.emitters import APPROACH_SHARES, FILLS, SUCCESS_FIRST, ParentSelectionEmitter
from pipeline.qd.population import PopulationSearch
from pipeline.qd.results import Batch
from pipeline.qd.ribs_state import archive_state, load_archive_state
from pipeline.qd.serene import Serene
from pipeline.qd.variation import Seeding
from pipeline.sim.robot_config import RobotConfig
from pipeline.util.errors import UserError


@dataclass(frozen=True)
class MethodParams:
    """Paper defaults (§4.3.3): μ = λ = 100, σ = 0.5, per-gene mutation probability 0.3.

    Beyond the paper (defaults keep it): ``success_sigma``, σ for children of successful
    parents (None: ``sigma``); ``fill``, what fills a success-first batch while there are fewer
    than λ successes (``pipeline.qd.emitters.FILLS``); ``approach_shares``, which approach
    family fresh genomes come from (``pipeline.qd.emitters.APPROACH_SHARES``).
    """

    batch_size: int = 100
    initial_population: int = 100
    sigma: float = 0.5
    gene_probability: float = 0.3
    success_sigma: float | None = None
    fill: str = "elites"
    approach_shares: str = "prior"


class MapElites(Method):
    """MAP-Elites on the 24 × 25 × 25 grid with a parent-selection rule (ME-rand, ME-scs)."""

    def __init__(self, name: str, selection: str, cfg: RobotConfig, seed: int,
                 params: MethodParams, seeding: Seeding = Seeding()) -> None:
        super().__init__(name)
        self.archive = grid_archive(cfg, seed=seed)
        self.emitter = ParentSelectionEmitter(
            self.archive, selection=selection, sigma=params.sigma,
            gene_probability=params.gene_probability, batch_size=params.batch_size,
            initial_population=params.initial_population, seed=seed + 1, seeding=seeding,
            success_sigma=params.success_sigma, fill=params.fill,
            approach_shares=params.approach_shares)

    def _ask(self) -> np.ndarray:
        return self.emitter.ask()

    def _tell(self, batch: Batch) -> None:
        self.emitter.learn(batch.genomes, batch.success)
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
    return lambda cfg, seed, p, seeding: MapElites(name, selection, cfg, seed, p, seeding)


def _population(name: str, survival: str):
    return lambda cfg, seed, p, seeding: PopulationSearch(
        name, survival, cfg.genome_size, seed, population_size=p.batch_size, sigma=p.sigma,
        gene_probability=p.gene_probability, seeding=seeding, success_sigma=p.success_sigma)


def _cma(name: str):
    return lambda cfg, seed, p, seeding: CmaSearch(name, cfg, seed,
                                                   learning_rate=LEARNING_RATES[name])


def _serene(cfg: RobotConfig, seed: int, p: MethodParams, seeding: Seeding) -> Serene:
    return Serene("serene", cfg.genome_size, seed, population_size=p.batch_size, sigma=p.sigma,
                  gene_probability=p.gene_probability, seeding=seeding,
                  success_sigma=p.success_sigma)


#: The MAP-Elites variants and their parent-selection rules (``pipeline.qd.emitters``).
_SELECTIONS = {"me_rand": "uniform", "me_scs": "success", "me_fit": "fitness",
               "me_nov": "novelty", "me_nov_fit": "novelty_fitness",
               "me_nov_scs": "novelty_success"}
#: factory(robot config, seed, params, seeding) → method
METHODS: dict[str, Callable[[RobotConfig, int, MethodParams, Seeding], Method]] = {
    "random": _population("random", "random"),
    "fit": _population("fit", "fitness"),
    "ns": _population("ns", "novelty"),
    "nslc": _population("nslc", "nslc"),
    "nsmbs": _population("nsmbs", "tournament"),
    "serene": _serene,
    "cma_es": _cma("cma_es"),
    "cma_me": _cma("cma_me"),
    "cma_mae": _cma("cma_mae"),
    **{name: _map_elites(name, selection) for name, selection in _SELECTIONS.items()},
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


#: Methods that draw fresh genomes and mutate parents, so a seeding and a success σ apply.
SEEDABLE = tuple(k for k in METHODS if not k.startswith("cma_"))
#: Methods whose batches are filled up while there are fewer than λ successes (``fill``).
FILLED = tuple(k for k, sel in _SELECTIONS.items() if sel in SUCCESS_FIRST)


def make_method(name: str, cfg: RobotConfig, seed: int,
                params: MethodParams = MethodParams(), seeding: Seeding = Seeding()) -> Method:
    """A new method by name (see ``method_key``), seeded with ``seed``; ``seeding`` says where
    its fresh genomes come from (default: uniform, the paper).

    Raises:
        UserError: unknown method, or an option the method has no use for (a seeding or a
            success σ for CMA-*, a fresh fill for a method that fills no batch).
    """
    key = check_options(name, params, seeded=not seeding.is_default)
    return METHODS[key](cfg, seed, params, seeding)


def check_options(name: str, params: MethodParams, seeded: bool = False) -> str:
    """The method's registry key, once its options are known to apply to it (``seeded``: a
    seeding other than the paper's uniform genomes).

    Raises:
        UserError: unknown method, a success σ that is not positive, or an option the method
            has no use for (a seeding or a success σ for CMA-*, a fresh fill for a method that
            fills no batch).
    """
    key = method_key(name)
    sigma = params.success_sigma
    if sigma is not None and not (np.isfinite(sigma) and sigma > 0):
        raise UserError(f"--success-sigma must be a positive number, got {sigma}")
    if key not in SEEDABLE and (seeded or sigma is not None):
        raise UserError(f"{key} starts from its own CMA-ES search points: --prior, --init-from "
                        f"and --success-sigma apply to {', '.join(SEEDABLE)}")
    if params.fill not in FILLS:
        raise UserError(f"--fill must be one of {', '.join(FILLS)}, got {params.fill!r}")
    if params.fill != "elites" and key not in FILLED:
        raise UserError(f"--fill {params.fill} applies to {', '.join(FILLED)}, not {key}")
    if params.approach_shares not in APPROACH_SHARES:
        raise UserError(f"--approach-shares must be one of {', '.join(APPROACH_SHARES)}, got "
                        f"{params.approach_shares!r}")
    if params.approach_shares == "bandit" and params.fill != "fresh":
        raise UserError("--approach-shares bandit adapts the fresh genomes of --fill fresh "
                        f"({', '.join(FILLED)})")
    return key
