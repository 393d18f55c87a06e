"""Arguments and helpers shared by the stages that evaluate genomes (difficulty, generate,
replay). Not a stage itself."""

from __future__ import annotations

import argparse
import json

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


def execution(args: argparse.Namespace) -> Execution:
    return Execution(args.executor, args.workers, args.scheduler)


def ingested_object(run: RunDir) -> dict:
    """The ingest stage's output in the same run directory.

    Raises:
        UserError: ingest has not run there.
    """
    path = run.ingest.object
    if not path.exists():
        raise UserError(f"no ingested object in {path.parent}; run the ingest stage first")
    return json.loads(path.read_text())
