"""The run protocols: what ``--protocol paper`` and ``--protocol fast`` set where a flag is not
given (the search's fidelity, its seeding, replay's robustness trials), per robot; what a
manifest records of the fidelity they chose; and the bounds of every run's counts and seeds."""

from __future__ import annotations

from pipeline.sim import robot_config
from pipeline.sim.fidelity import FULL, Fidelity
from pipeline.util.errors import UserError

#: What each protocol sets when its flags are not given. ``paper`` is the paper's protocol
#: exactly (compare and the paper study use it); ``fast`` is the dataset default, measured in
#: benchmarks/throughput.py and benchmarks/heldout.py: the paper's physics with outcome stops
#: in search (the 20-iteration screen kept 9 of the banana's 23 grasps), the grasp prior and
#: the hand closing at waypoint 2 when untouched (``pipeline.seeding.antipodal``), replay
#: validating every grasp at full fidelity before it ships, and the difficulty stage stopping
#: once η_o is known to ±3 points (95 %): the SO-101 spent 16 minutes on its 1,000 genomes.
PROTOCOLS = {
    "paper": {"fidelity": "full", "robustness_trials": 10, "prior": "uniform",
              "success_sigma": None, "fill": "elites", "closing": "touch",
              "ed_precision": None, "approach_shares": "prior"},
    "fast": {"fidelity": "outcome", "robustness_trials": 3, "prior": "grasp",
             "success_sigma": 0.1, "fill": "fresh", "closing": "waypoint",
             "ed_precision": 0.03, "approach_shares": "prior"},
}
#: The fast protocol for a robot whose YAML describes no parallel gripper (no ``grasp:``
#: block, e.g. kuka_allegro): the object prior and the palmar reflex alone, as measured on
#: both Kukas before the grasp prior existed.
UNDESCRIBED_GRIPPER = {"prior": "object", "closing": "touch", "approach_shares": "prior"}
DEFAULT_PROTOCOL = "fast"
MAX_COUNT = 10_000_000  #: evaluations a budget or --n-ed may ask for (the paper's largest: 400k)


def protocol_settings(protocol: str, robot: str | None) -> dict:
    """What ``protocol`` sets for ``robot``: the ``fast`` protocol takes the overrides of the
    robot YAML's ``fast_protocol:`` block (measured per robot, see configs/robots/).

    Raises:
        UserError: the block names a setting no protocol has.
    """
    settings = dict(PROTOCOLS[protocol])
    if protocol != "fast" or robot is None:
        return settings
    try:
        cfg = robot_config.load_robot_config(robot)
    except UserError:
        return settings  # the stage reports the unknown robot itself
    if cfg.grasp is None:
        settings.update(UNDESCRIBED_GRIPPER)
    overrides = cfg.fast_protocol
    unknown = sorted(set(overrides) - set(settings))
    if unknown:
        raise UserError(f"robot {cfg.name}: unknown fast_protocol setting(s) "
                        f"{', '.join(unknown)} (known: {', '.join(settings)})")
    return {**settings, **overrides}


def fidelity_settings(value: Fidelity) -> dict:
    """What a manifest records of the fidelity: nothing at full fidelity, so runs of the
    paper's protocol keep the settings (and config hashes) they had before fidelity existed."""
    return {} if value == FULL else {"fidelity": value.to_dict()}


def closing_settings(closing: str) -> dict:
    """What a manifest records of the closing rule: nothing for the paper's (the palmar reflex
    alone), so older runs keep their settings and config hashes."""
    return {} if closing == "touch" else {"closing": closing}


def check_count(flag: str, value: int) -> int:
    """``value`` if it is a positive count of evaluations within ``MAX_COUNT``.

    Raises:
        UserError: otherwise.
    """
    if value <= 0:
        raise UserError(f"{flag} must be positive, got {value}")
    if value > MAX_COUNT:
        raise UserError(f"{flag} must be at most {MAX_COUNT:,}, got {value:,}")
    return value


def check_seed(value: int, flag: str = "--seed") -> int:
    if value < 0:
        raise UserError(f"{flag} must be ≥ 0, got {value}")
    return value


def check_precision(value: float | None, flag: str = "--ed-precision") -> float | None:
    """``value`` as a half-width of a 95 % interval (0 or None: none asked for).

    Raises:
        UserError: outside [0, 0.5).
    """
    if value is not None and not 0 <= value < 0.5:
        raise UserError(f"{flag} must be in [0, 0.5), got {value}")
    return value or None
