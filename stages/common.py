"""Arguments and helpers shared by the stages that evaluate genomes (difficulty, generate,
replay). Not a stage itself."""

from __future__ import annotations

import argparse
import json
import os
from urllib.parse import urlsplit

from pipeline.errors import UserError
from pipeline.executors import EXECUTORS
from pipeline.rundir import RunDir
from pipeline.stage import Execution


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("execution (results do not depend on these)")
    group.add_argument("--executor", choices=EXECUTORS, default="processes",
                       help="where evaluations run (default %(default)s)")
    group.add_argument("--workers", type=int, default=None,
                       help="worker processes (default: number of cores)")
    group.add_argument("--scheduler", default=None,
                       help="Dask scheduler address, e.g. tcp://10.0.0.5:8786 (default: a "
                            "LocalCluster on this machine)")


def add_search_arguments(group) -> None:
    """generate's options beyond the paper (their defaults are the paper's protocol)."""
    from pipeline.priors import PRIORS
    from pipeline.qd.emitters import FILLS

    group.add_argument("--prior", choices=PRIORS, default="uniform",
                       help="fresh genomes: uniform (the paper) or object, approaches to the "
                            "object's surface (default %(default)s)")
    group.add_argument("--init-from", default=None, metavar="RUN_DIR_OR_CSV",
                       help="open the initial population with another run's successes (its "
                            "generate/successes.csv), same robot")
    group.add_argument("--success-sigma", type=float, default=None,
                       help="σ for children of successful parents (default: the paper's 0.5)")
    group.add_argument("--fill", choices=FILLS, default="elites",
                       help="ME-scs while it has fewer than λ successes: mutants of random "
                            "elites (the paper) or fresh genomes (default %(default)s)")


MAX_COUNT = 10_000_000  #: evaluations a budget or --n-ed may ask for (the paper's largest: 400k)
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


def ingested_object(run: RunDir) -> dict:
    """The ingest stage's output in the same run directory.

    Raises:
        UserError: ingest has not run there.
    """
    path = run.ingest.object
    if not path.exists():
        raise UserError(f"no ingested object in {path.parent}; run the ingest stage first")
    try:
        manifest = json.loads(path.read_text())
        manifest["urdf"]  # noqa: B018 - what every reader needs
    except (ValueError, KeyError, TypeError):
        raise UserError(f"{path} is damaged; pass --force ingest to ingest the object "
                        f"again") from None
    return manifest
