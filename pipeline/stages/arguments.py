"""The flags the stages share and their checks: execution (where evaluations run), the protocol
and the settings it fills in where a flag is not given (``pipeline.core.protocols``), generate's
search options, counts and seeds (difficulty, generate, replay and the comparison study use
them). Not a stage itself."""

from __future__ import annotations

import argparse
import os
from urllib.parse import urlsplit

from pipeline.core.executors import EXECUTORS
from pipeline.core.protocols import DEFAULT_PROTOCOL, PROTOCOLS, protocol_settings
from pipeline.core.stage import Execution
from pipeline.sim.fidelity import CLOSINGS, FIDELITIES, Fidelity, fidelity
from pipeline.util.errors import UserError


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("execution (results do not depend on these)")
    group.add_argument("--executor", choices=EXECUTORS, default=Execution.executor,
                       help="where evaluations run (default %(default)s)")
    group.add_argument("--workers", type=int, default=None,
                       help="worker processes (default: number of cores)")
    group.add_argument("--scheduler", default=None,
                       help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (default: a "
                            "LocalCluster on this machine)")


def add_protocol_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("protocol (results depend on these)")
    group.add_argument("--protocol", choices=tuple(PROTOCOLS), default=DEFAULT_PROTOCOL,
                       help="paper: the paper's protocol exactly (full-fidelity search "
                            "evaluations), for reproduction; fast: cheaper search evaluations, "
                            "every shipped grasp still validated at full fidelity by replay "
                            "(default %(default)s); its settings apply where a flag is not given")
    group.add_argument("--fidelity", choices=tuple(FIDELITIES), default=None,
                       help="the search's evaluations: full (the paper's physics, early stops "
                            "that change no result), outcome (touched rollouts also end once "
                            "success is impossible) or fast (outcome with 20 solver iterations "
                            "instead of 50); default: the protocol's")
    group.add_argument("--closing", choices=CLOSINGS, default=None,
                       help="what closes the hand: touch (the palmar reflex alone, the paper) "
                            "or waypoint (also, untouched, when the plan reaches waypoint 2: "
                            "open fingers that straddle a low object pinch it); default: the "
                            "protocol's, waypoint for fast where the robot YAML has a grasp: "
                            "block")


def protocol_option(args: argparse.Namespace, name: str):
    """The value of flag ``name`` (``args.<name>``) if given, else the protocol's for the
    robot."""
    value = getattr(args, name)
    if value is not None:
        return value
    return protocol_settings(args.protocol, getattr(args, "robot", None))[name]


def protocol_closing(args: argparse.Namespace) -> str:
    """What closes the hand: ``--closing``, else the protocol's for the robot."""
    return protocol_option(args, "closing")


def protocol_fidelity(args: argparse.Namespace) -> Fidelity:
    """The search evaluations' fidelity: ``--fidelity``, else the protocol's."""
    return fidelity(protocol_option(args, "fidelity"))


def add_search_arguments(group) -> None:
    """generate's options beyond the paper (their defaults are the paper's protocol)."""
    from pipeline.qd.emitters import APPROACH_SHARES, FILLS
    from pipeline.seeding.priors import PRIORS

    group.add_argument("--prior", choices=PRIORS, default=None,
                       help="fresh genomes: uniform (the paper), object (approaches along the "
                            "surface normal) or grasp (antipodal pinches that fit the "
                            "gripper's opening, from the robot YAML's grasp: block); default: "
                            "the protocol's, for fast grasp where the robot has that block, "
                            "else object")
    group.add_argument("--init-from", default=None, metavar="RUN_DIR_OR_CSV",
                       help="open the initial population with another run's successes (its "
                            "generate/successes.csv), same robot")
    group.add_argument("--success-sigma", type=float, default=None,
                       help="σ for children of successful parents (default: the protocol's, "
                            "0.1 for fast; paper: the paper's 0.5)")
    group.add_argument("--fill", choices=FILLS, default=None,
                       help="ME-scs while it has fewer than λ successes: mutants of random "
                            "elites (the paper) or fresh genomes (default: the protocol's, "
                            "fresh for fast)")
    group.add_argument("--approach-shares", choices=APPROACH_SHARES, default=None,
                       help="which approach family (top, oblique, side, along the long axis) "
                            "fresh genomes come from: in the grasp prior's own shares, or "
                            "following which families succeed in this run (a bandit; needs "
                            "--fill fresh and --prior grasp, or --prior object on a hand "
                            "whose prior: block gives a pinch: palm and pinch); default: the "
                            "protocol's, prior")


def search_options(args: argparse.Namespace) -> dict:
    """generate's search options: the flags given, else the protocol's where the method has a
    use for them (a CMA method keeps its own start, a method that fills no batch no fill)."""
    from pipeline.qd.methods import FILLED, SEEDABLE, method_key

    try:
        key = method_key(args.method)
    except UserError:
        key = None  # generate_config reports the unknown method
    options = {}
    for name, applies in (("prior", SEEDABLE), ("success_sigma", SEEDABLE), ("fill", FILLED),
                          ("approach_shares", FILLED)):
        given = getattr(args, name)
        paper = PROTOCOLS["paper"][name]
        options[name] = given if given is not None else (
            protocol_option(args, name) if key in applies else paper)
    from pipeline.seeding.options import robot_prior_has_families

    families = robot_prior_has_families(options["prior"], getattr(args, "robot", None))
    if args.approach_shares is None and not (options["fill"] == "fresh" and families):
        options["approach_shares"] = "prior"  # a protocol's bandit needs both: no refusal
    return options


SCHEDULER_SCHEMES = ("tcp", "tls", "ucx", "inproc", "ws", "wss")


def max_local_workers() -> int:
    """4 × the cores, or ``QDGRASP_MAX_WORKERS``: past that, processes only slow each other."""
    return int(os.environ.get("QDGRASP_MAX_WORKERS", 4 * (os.cpu_count() or 1)))


def execution(args: argparse.Namespace) -> Execution:
    """Where evaluations run, checked.

    Raises:
        UserError: a worker count below 1 or beyond the local cap, or a malformed scheduler.
    """
    workers, scheduler = args.workers, args.scheduler
    if workers is not None and workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    if scheduler is not None:
        if args.executor != "dask":
            raise UserError("--scheduler needs --executor dask")
        parts = urlsplit(scheduler)
        if parts.scheme not in SCHEDULER_SCHEMES or not parts.netloc or " " in scheduler:
            raise UserError(f"--scheduler must be an address like tcp://host:8786, got "
                            f"{scheduler!r}")
    elif workers is not None and workers > max_local_workers():
        raise UserError(f"--workers must be at most {max_local_workers()} on this machine "
                        f"(4 × its cores; QDGRASP_MAX_WORKERS raises it), got {workers}")
    return Execution(args.executor, workers, scheduler)
