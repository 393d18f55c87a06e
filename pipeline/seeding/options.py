"""The search's fresh genomes beyond the paper, as generate configures them: ``--prior`` (uniform,
the object prior of ``pipeline.seeding.priors`` or the grasp prior of
``pipeline.seeding.antipodal``) and ``--init-from`` (another run's successes,
``pipeline.seeding.genome_tables``), turned into the ``Seeding`` a method draws from."""

from __future__ import annotations

from collections.abc import Callable

from pipeline.qd.variation import Seeding
from pipeline.seeding.antipodal import grasp_prior, grasp_prior_settings
from pipeline.seeding.approach import ApproachParams, approach_params, prior_settings
from pipeline.seeding.family_prior import FamilyPrior
from pipeline.seeding.genome_tables import InitFrom, read_init_from
from pipeline.seeding.pinch_prior import object_sampler
from pipeline.seeding.priors import PRIORS
from pipeline.sim.robot_config import RobotConfig, load_robot_config
from pipeline.util.errors import UserError


def read_seeding_options(prior: str, init_from: str | None,
                         cfg: RobotConfig) -> InitFrom | None:
    """Check ``prior`` and read ``init_from`` (a run directory or genome table, or None).

    Raises:
        UserError: an unknown prior, or an unusable --init-from (see ``read_init_from``).
    """
    if prior not in PRIORS:
        raise UserError(f"--prior must be one of {', '.join(PRIORS)}, got {prior!r}")
    return None if init_from is None else read_init_from(init_from, cfg.name, cfg.genome_size)


def prior_has_families(prior: str, cfg: RobotConfig) -> bool:
    """Whether ``prior``'s fresh genomes come in approach families a bandit can share out:
    the grasp prior's (top, oblique, side, long axis), or the object prior's palm and pinch
    where ``cfg``'s ``prior:`` block gives a pinch (``pipeline.seeding.pinch_prior``)."""
    return prior == "grasp" or prior == "object" and approach_params(cfg).pinch_centre is not None


def robot_prior_has_families(prior: str, robot: str | None) -> bool:
    """``prior_has_families`` for the robot named ``robot`` (False for an unknown one, which
    the stage reports itself)."""
    try:
        return robot is not None and prior_has_families(prior, load_robot_config(robot))
    except UserError:
        return False


def seeding_settings(prior: str, init_from: InitFrom | None,
                     cfg: RobotConfig | None = None) -> dict:
    """What generate records of them (``uniform`` and None: the paper's); the object prior's
    layout is ``cfg``'s (``pipeline.seeding.approach.approach_params``; None: the default
    layout)."""
    if prior == "grasp":
        recorded = grasp_prior_settings()
    elif prior == "object":
        recorded = prior_settings(ApproachParams() if cfg is None else approach_params(cfg))
    else:
        recorded = "uniform"
    return {"prior": recorded,
            "init_from": None if init_from is None else init_from.settings()}


def make_seeding(prior: str, init_from: InitFrom | None, cfg: RobotConfig, manifest: dict,
                 initial_population: int, seed: int,
                 log: Callable[[str], None] = print) -> Seeding:
    """The seeding of a search on ingested object ``manifest``; the paper's (uniform genomes
    only) for ``prior="uniform"`` and no ``init_from``.

    Raises:
        UserError: the object prior cannot be built for this robot and object.
    """
    sampler = {"object": object_sampler,
               "grasp": lambda m, c: FamilyPrior(grasp_prior(m, c))}.get(prior)
    sampler = None if sampler is None else sampler(manifest, cfg)
    initial = None
    if init_from is not None:
        initial = init_from.initial(initial_population, seed)
        rest = initial_population - len(initial)
        log(f"generate: the initial population opens with {len(initial)} successful genomes of "
            f"{init_from.path}" + (f", then {rest} {prior} ones" if rest > 0 else ""))
    return Seeding(sampler, initial)
