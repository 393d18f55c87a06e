"""The ``sweep`` command: the ``dataset`` path over many objects, resumable object by object.

Each object runs ``python -m pipeline dataset`` with the sweep's dataset flags (and its own, from
a YAML list) in ``OUT/runs/<object>/``, its dataset in ``OUT/datasets/<object>/``, its output in
``OUT/logs/<object>.log`` (``pipeline.cli.sweep_object``). ``OUT/sweep.json`` and the
``OUT/README.md`` index are rewritten after every object (``pipeline.cli.sweep_report``).

Resuming is the stage machinery's, not a second bookkeeping: before anything runs, every object's
flags are checked and its five stages asked ``is_current`` (the runner's own test for skipping a
stage); an object whose stages are all current is finished and not launched at all. Any other
object is launched, and its finished stages are skipped as ``dataset`` skips them, its unfinished
one resumes from its checkpoints. So after ``kill -9`` a rerun redoes nothing: a failed or
refused object is tried again (its reason may have been fixed), a finished one never.

Parallelism: objects, not evaluations, are what the sweep spreads. With ``--executor dask`` (the
default) each object is one Dask task, on a LocalCluster of ``--workers`` single-threaded
workers or on the workers of ``--scheduler``, and evaluates its genomes serially in its own
process: objects are independent, so N workers keep N cores busy however small each object's
batches are, a SLURM cluster grows by adding workers, and a worker that dies takes one object
down, not the sweep. With ``--executor serial`` or ``processes`` the objects run one after
another here, each evaluating on that executor (``--workers`` processes): the choice for a few
large objects. Results never depend on this: an object's search is bit-for-bit the same on any
executor (ARCHITECTURE.md, "Determinism"), so a dataset is the same whoever ran it.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import sys
from pathlib import Path

from pipeline.cli.sweep_object import FAILED, FINISHED, Job, run_object
from pipeline.cli.sweep_report import object_row, previous_rows, table, write_index
from pipeline.core.stage import Execution
from pipeline.objects.object_list import ObjectEntry, object_list
from pipeline.util.errors import UserError

SWEEP_HELP = """\
Run the dataset command (ingest → difficulty → generate → replay → export) on every object of
--objects, with the dataset flags given here, each in its own folders:

  OUT/runs/<object>/       its run folder        OUT/logs/<object>.log   its output
  OUT/datasets/<object>/   its dataset           OUT/sweep.json, OUT/README.md: the index

Resumable object by object: rerun the same command (after Ctrl-C, a crash or kill -9) and a
finished object is not run again, an unfinished one resumes from its checkpoints. An object that
fails (or that the robot's hand cannot hold: refused) is listed with its one-line reason and
the others go on; the next sweep tries it again. The index lists, per object, validated grasps,
success cells, mean robustness, eta_o, CPU and wall seconds and, for an object with fewer
than 50 validated grasps, why (how often the search touched and lifted it, its height, the
budget this run's rate would need).

Parallel on Dask (the default, --executor dask): one task per object on a LocalCluster of
--workers workers, or on an existing cluster with --scheduler tcp://HOST:8786 (README: "Many
objects: sweep" runs one on SLURM with dask-jobqueue). --executor processes|serial runs the
objects one after another here, each on that executor. The datasets do not depend on it.
"""
#: the sweep's own flags; every other flag goes on to each object's ``dataset`` command
ON_DASK = Execution("dask")  #: a LocalCluster of one worker per core
OWN_FLAGS = ("--robot", "--objects", "--out", "--executor", "--workers", "--scheduler",
             "--dataset-dir", "--merge")


def add_sweep_parser(sub) -> None:
    """Add the ``sweep`` command: its own flags and every stage's, as ``dataset`` has them."""
    from pipeline.cli import _registry, add_force_argument, add_robot_argument

    sweep = sub.add_parser(
        "sweep", help="run dataset on many objects (resumable, in parallel on Dask)",
        description=SWEEP_HELP, conflict_handler="resolve",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Exit status: 0 when no object failed (refused objects, which the robot's hand "
               "cannot hold, are not failures), 1 when one failed or --merge refused, 2 for "
               "bad input (before anything ran), 130 when interrupted: rerun the same command "
               "to resume.")
    add_robot_argument(sweep)
    sweep.add_argument("--objects", required=True, metavar="LIST",
                       help="comma-separated: catalogue names, all (the whole catalogue), mesh "
                            "files, a folder or a glob of meshes ('meshes/*.stl'), or a YAML "
                            "list (names or paths, or {object: PATH, scale: 0.001, …} with "
                            "that object's own dataset flags)")
    sweep.add_argument("--out", required=True, type=Path, metavar="DIR",
                       help="sweep folder: runs/, datasets/, logs/, sweep.json, README.md")
    sweep.add_argument("--merge", type=Path, metavar="DIR", default=None,
                       help="at the end, merge every finished object's dataset into one "
                            "dataset at DIR (the merge command; run merge itself for "
                            "--heldout-objects)")
    add_force_argument(sweep)
    for stage in _registry()[0]:
        stage.add_arguments(sweep)
    sweep.set_defaults(executor="dask")  # objects as Dask tasks (the module's docstring)
    helps = {"executor": "dask (default): one Dask task per object, its evaluations serial "
                         "in it; serial or processes: the objects one after another here, "
                         "each evaluating on that executor",
             "workers": "Dask workers of the LocalCluster (--executor dask), or worker "
                        "processes per object (--executor processes); default one per core",
             "dataset_dir": argparse.SUPPRESS}  # each object's is OUT/datasets/<object>
    for action in sweep._actions:
        action.help = helps.get(action.dest, action.help)


def dataset_flags(argv: list[str]) -> list[str]:
    """The flags of a ``sweep`` command line that go on to each object's ``dataset``."""
    own = argparse.ArgumentParser(add_help=False)
    for flag in OWN_FLAGS:
        own.add_argument(flag)
    _, rest = own.parse_known_args(argv[argv.index("sweep") + 1:])
    return rest


def cmd_sweep(args: argparse.Namespace, argv: list[str]) -> int:
    """Run the sweep the command line asks for; print the table; 1 when an object failed.

    Raises:
        UserError: bad input (an unknown object, a bad flag), before any object runs.
    """
    from pipeline.stages.arguments import execution

    if args.dataset_dir is not None:
        raise UserError("sweep puts each dataset in OUT/datasets/<object>; --dataset-dir is "
                        "not a sweep flag")
    if args.merge is not None:  # a --merge folder that would be refused, before any search
        from pipeline.formats.dataset_folder import check_replaceable

        check_replaceable(args.merge.resolve(), "--merge")
    rows = run_sweep(args.robot, object_list(args.objects), dataset_flags(argv), args.out,
                     execution(args))
    print(table(rows))
    failed = [r["name"] for r in rows if r["status"] == FAILED]
    print(f"sweep: {len(rows) - len(failed)} of {len(rows)} objects done, index in "
          f"{Path(args.out) / 'README.md'}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return _merged(args) or (1 if failed else 0)


def _merged(args: argparse.Namespace) -> int:
    """``--merge``: the merge command on the sweep folder (every object finished with grasps);
    1 when it refused (the sweep's work stands, the merge can be run again by itself)."""
    if args.merge is None:
        return 0
    from pipeline.cli.multi_object import cmd_merge

    try:
        cmd_merge(argparse.Namespace(datasets=str(args.out), out=args.merge, heldout_objects="",
                                     force=False))
    except UserError as exc:
        print(f"error: merge: {exc}", file=sys.stderr)
        return 1
    return 0


def run_sweep(robot: str, entries: list[ObjectEntry], flags: list[str], out: Path,
              run_on: Execution = ON_DASK, datasets: Path | None = None,
              log=print) -> list[dict]:
    """Run ``dataset`` with ``flags`` on every object not yet finished in ``out``; the rows of
    every object, in order (``pipeline.cli.sweep_report``). ``datasets``: where the datasets go
    (default ``out/datasets``).

    Raises:
        UserError: a bad flag for some object, or another sweep holds ``out`` (before anything
            runs); an unreachable Dask scheduler.
    """
    from pipeline.util.lock import exclusive
    from pipeline.util.provenance import provenance

    out = Path(out).resolve()
    datasets = Path(datasets).resolve() if datasets else out / "datasets"
    with exclusive(out, "sweep folder"):
        from pipeline.cli import build_parser

        parser = build_parser()
        jobs = {e.name: _job(robot, e, flags, out, datasets, run_on) for e in entries}
        # every object's flags are checked before the first one runs
        checks = {name: _check(job, parser) for name, job in jobs.items()}
        header = {"robot": robot, "dataset_flags": flags, "seed": checks[entries[0].name][1],
                  "execution": dataclasses.asdict(run_on), **provenance()}
        previous = previous_rows(out)
        specs = {e.name: e.spec for e in entries}
        rows = {name: previous[name] for name in jobs if name in previous}
        pending = []
        for name, (current, _) in checks.items():
            if current:
                rows[name] = object_row(jobs[name], specs[name], None, previous.get(name))
                log(f"sweep: {name}: every stage up to date, skipped")
            else:
                pending.append(jobs[name])

        def ordered() -> list[dict]:
            return [rows[name] for name in jobs if name in rows]

        write_index(out, header, ordered())
        for job, attempt in _attempts(pending, run_on, log):
            rows[job.name] = row = object_row(job, specs[job.name], attempt,
                                              previous.get(job.name))
            log(f"sweep: {job.name}: {_said(row)}")
            write_index(out, header, ordered())
        return ordered()


def _job(robot: str, entry: ObjectEntry, flags: list[str], out: Path, datasets: Path,
         run_on: Execution) -> Job:
    run_dir, dataset_dir = out / "runs" / entry.name, datasets / entry.name
    if run_on.executor == "dask":  # the object is the Dask task; its evaluations run in it
        where = ["--executor", "serial"]
    else:
        where = ["--executor", run_on.executor] + (
            ["--workers", str(run_on.workers)] if run_on.workers else [])
    argv = ("dataset", "--robot", robot, "--object", entry.spec, *flags, *entry.flags, *where,
            "--run-dir", str(run_dir), "--dataset-dir", str(dataset_dir))
    return Job(entry.name, argv, str(run_dir), str(dataset_dir),
               str(out / "logs" / f"{entry.name}.log"))


def _check(job: Job, parser: argparse.ArgumentParser) -> tuple[bool, int]:
    """Whether every stage of the job is current (so it is not launched), and its seed.

    Raises:
        UserError: a flag the object's ``dataset`` command would refuse, named with the object.
    """
    from pipeline.cli import _configs, _forced, _registry
    from pipeline.core.rundir import RunDir
    from pipeline.core.runner import is_current
    from pipeline.core.stage import StageContext

    stages, by_name = _registry()
    chain = tuple(stage.name for stage in stages)
    complaint = io.StringIO()
    try:
        with contextlib.redirect_stderr(complaint):  # argparse's usage text: one line instead
            args = parser.parse_args(list(job.argv))
        configs = _configs(args, chain)
        forced = _forced(args, chain, chain)
    except SystemExit:
        lines = complaint.getvalue().strip().splitlines() or ["bad flags"]
        raise UserError(f"{job.name}: {lines[-1].split(' error: ')[-1]}") from None
    except UserError as exc:
        raise UserError(f"{job.name}: {exc}") from None
    context = StageContext(RunDir(Path(job.run_dir)), forced, lambda *_: None, by_name)
    return all(is_current(by_name[n], configs[n], context) for n in chain), args.seed


def _attempts(jobs: list[Job], run_on: Execution, log):
    """Run the jobs; yields ``(job, run_object's row)`` as each one ends."""
    if not jobs:
        return
    if run_on.executor != "dask":
        for job in jobs:
            log(f"sweep: {job.name}: running (log {job.log})")
            yield job, run_object(job)
        return
    from dask.distributed import as_completed

    from pipeline.core.executors import close_dask, dask_client

    client, cluster = dask_client(run_on.workers, run_on.scheduler)
    try:
        workers = len(client.scheduler_info()["workers"])
        log(f"sweep: {len(jobs)} object(s) on {workers} Dask worker(s) "
            f"({'scheduler ' + run_on.scheduler if run_on.scheduler else 'a LocalCluster'}); "
            f"logs in {Path(jobs[0].log).parent}")
        # One task per object. run_object never raises, so retries would never apply; a task
        # whose worker died is run again on another by Dask (resuming the object from its
        # checkpoints) until distributed's allowed-failures (3) gives up: KilledWorker below.
        futures = {client.submit(run_object, job, pure=False): job for job in jobs}
        for future in as_completed(futures):
            job = futures[future]
            try:
                yield job, future.result()
            except Exception as exc:  # the worker died under it (KilledWorker), or was lost
                yield job, {"status": FAILED, "exit": None, "started": 0.0,
                            "cpu_seconds": 0.0, "wall_seconds": 0.0,
                            "reason": f"its Dask worker was lost ({type(exc).__name__}); the "
                                      f"next sweep resumes it"}
    finally:
        close_dask(client, cluster)


def _said(row: dict) -> str:
    if row["status"] != FINISHED:
        return f"{row['status']}: {row['reason']}"
    return (f"finished: {row.get('validated_grasps')} grasps in {row.get('success_cells')} "
            f"cells, {row.get('cpu_seconds')} CPU-s" + (f" ({row['reason']})" if row['reason']
                                                       else ""))
