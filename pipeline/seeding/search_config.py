"""A search as generate runs it: the frozen ``GenerateConfig`` (method, budget, seed, the
method's parameters, its seeding and fidelity), built and validated by ``generate_config`` from
the command line or the comparison study, and the settings its manifest and checkpoints record.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pipeline.core.protocols import (
    check_count,
    check_seed,
    closing_settings,
    fidelity_settings,
)
from pipeline.core.stage import Execution
from pipeline.qd.methods import MethodParams, check_options
from pipeline.seeding.genome_tables import InitFrom
from pipeline.seeding.options import prior_has_families, read_seeding_options, seeding_settings
from pipeline.sim.evaluation import EVALUATION_VERSION
from pipeline.sim.fidelity import FULL, Fidelity
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.errors import UserError


@dataclass(frozen=True)
class GenerateConfig:
    robot: str
    object: str
    method: str = "me_scs"  #: registry key (``method_key``)
    budget: int = 5000
    seed: int = 0
    params: MethodParams = MethodParams()
    checkpoint_every: int = 500
    extend: bool = False  #: continue a finished run to a larger budget
    fidelity: Fidelity = FULL  #: of the search's evaluations (the protocol's)
    execution: Execution = field(default=Execution(), compare=False)
    #: fresh genomes: uniform (the paper), object (pipeline.seeding.priors) or grasp
    #: (pipeline.seeding.antipodal)
    prior: str = "uniform"
    closing: str = "touch"  #: what closes the hand (``pipeline.sim.fidelity.CLOSINGS``)
    #: another run's successes opening the initial population (its hash is in the settings)
    init_from: InitFrom | None = field(default=None, compare=False)


def generate_config(robot: str, object_spec: str, method: str, budget: int | None, seed: int,
                    batch_size: int = MethodParams.batch_size,
                    initial_population: int = MethodParams.initial_population,
                    success_sigma: float | None = None, fill: str = "elites",
                    init_from: str | None = None, approach_shares: str = "prior",
                    **options) -> GenerateConfig:
    """A validated config (``init_from``: a run directory or genome table, read here; a
    ``budget`` of None: the robot's ``default_budget``, else ``GenerateConfig.budget``).

    Raises:
        UserError: unknown method, a negative seed, or a budget, batch size, initial population
            or checkpoint interval that is not positive (or a budget beyond ``MAX_COUNT``); an
            unknown prior, an option the method has no use for (a bandit without a prior
            of families), or an unusable --init-from.
    """
    cfg = load_robot_config(robot)
    if budget is None:
        budget = cfg.default_budget or GenerateConfig.budget
    check_count("--budget", budget)
    check_seed(seed)
    if options.get("checkpoint_every", 1) <= 0:
        raise UserError(f"--checkpoint-every must be positive, got {options['checkpoint_every']}")
    for flag, value in (("batch-size", batch_size), ("initial-population", initial_population)):
        if value <= 0:
            raise UserError(f"--{flag} must be positive, got {value}")
    params = MethodParams(batch_size=batch_size, initial_population=initial_population,
                          success_sigma=success_sigma, fill=fill,
                          approach_shares=approach_shares)
    prior = options.get("prior", "uniform")
    if approach_shares == "bandit" and not prior_has_families(prior, cfg):
        raise UserError(f"--approach-shares bandit shares out a prior's approach families: "
                        f"it needs --prior grasp, or --prior object on a robot whose prior: "
                        f"block gives a pinch_centre, not --prior {prior} on {cfg.name}")
    seeds = read_seeding_options(prior, init_from, cfg)
    # The registry key, so "CMA-MAE" and "cma_mae" name the same run.
    key = check_options(method, params, seeded=prior != "uniform" or seeds is not None)
    return GenerateConfig(robot, object_spec, key, budget, seed, params, init_from=seeds,
                          **options)


def search_settings(config: GenerateConfig) -> dict:
    """What the manifest records: the search's settings, not how or where it ran."""
    return {"robot": config.robot, "object": config.object, "method": config.method,
            "budget": config.budget, "seed": config.seed, "params": vars(config.params),
            **seeding_settings(config.prior, config.init_from, load_robot_config(config.robot)),
            "evaluation_version": EVALUATION_VERSION, **fidelity_settings(config.fidelity),
            **closing_settings(config.closing)}
