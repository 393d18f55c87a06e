"""The ``compare`` command: one generate run per (method, seed) on one domain, then a report.

Runs are made by calling the stages as functions (``pipeline.cli.run_chain``) with configs built
here, not by re-entering the command line; ``pipeline.study.comparison`` writes the report.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.util.errors import UserError

COMPARE_HELP = ("The comparison study: one generate run per (method, seed) in "
                "OUT/<method>/seed<k> (resumable run by run), then report.md, report.json and PNG "
                "plots in OUT: cvg(A_s) over evaluations (median, quartiles), top-10 fitnesses, "
                "cvg(A_o), outcome and success ratios, and a Mann–Whitney U test "
                "(Holm-corrected) of each method against ME-scs. With --results, finished runs "
                "are also kept in that folder and the report goes there.")


def add_compare_parser(sub, common) -> None:
    """Add the ``compare`` command to the subparsers ``sub`` (``common`` adds --robot/--object)."""
    from pipeline.stages.arguments import add_executor_arguments

    compare = sub.add_parser("compare", help="run several methods × seeds on one domain and "
                                             "report", description=COMPARE_HELP)
    common(compare, run_dir=False)
    compare.add_argument("--methods", default="all",
                         help="comma-separated method names, or 'all' for the paper's 15")
    compare.add_argument("--budget", type=int, default=3000,
                         help="evaluations per run (default %(default)s)")
    compare.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    compare.add_argument("--out", type=Path, default=None,
                         help="study folder (default runs/compare/<robot>/<object>/budget<N>)")
    compare.add_argument("--results", type=Path, default=None,
                         help="also keep each finished run's summary, metrics and manifest in "
                              "this folder (e.g. one under version control) and write the "
                              "report there, over every method kept there too; a run kept "
                              "there counts as finished and is not run again, even once its "
                              "run directory is gone. One folder per study: kept runs of "
                              "other settings (e.g. another --budget) are refused")
    compare.add_argument("--report-only", action="store_true",
                         help="write the report from the runs finished so far; run nothing")
    compare.add_argument("--extend", action="store_true",
                         help="continue finished runs in --out to this larger --budget instead "
                              "of refusing them (see generate --extend)")
    compare.add_argument("--checkpoint-every", type=int, default=500,
                         help="evaluations between checkpoints (default %(default)s)")
    compare.add_argument("--batch-size", type=int, default=None,
                         help="λ of the ME, population and SERENE methods (default: the "
                              "paper's 100; CMA methods always ask 15 × 36)")
    compare.add_argument("--initial-population", type=int, default=None,
                         help="uniform random genomes first, ME methods (default: the "
                              "paper's 100)")
    add_executor_arguments(compare)


def _methods_and_seeds(args: argparse.Namespace) -> tuple[list[str], list[int]]:
    from pipeline.core.protocols import check_seed
    from pipeline.qd.methods import METHODS, method_key

    methods = (list(METHODS) if args.methods == "all"
               else [method_key(m) for m in args.methods.split(",") if m])
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    except ValueError:
        raise UserError(f"--seeds must be comma-separated integers, got {args.seeds!r}") from None
    if not methods or not seeds:
        raise UserError("--methods and --seeds must name at least one each")
    for seed in seeds:
        check_seed(seed, "--seeds")
    return methods, seeds


def _configs(args: argparse.Namespace, method: str, seed: int) -> dict:
    """The ingest and generate configs of one run of the study."""
    from pipeline.objects.ingestion import IngestConfig
    from pipeline.qd.methods import MethodParams
    from pipeline.seeding.search_config import generate_config
    from pipeline.stages.arguments import execution

    sizes = {k: v for k, v in (("batch_size", args.batch_size),
                               ("initial_population", args.initial_population)) if v is not None}
    sizes = {"batch_size": MethodParams.batch_size,
             "initial_population": MethodParams.initial_population, **sizes}
    generate = generate_config(args.robot, args.object, method, args.budget, seed, **sizes,
                               checkpoint_every=args.checkpoint_every, extend=args.extend,
                               execution=execution(args))
    return {"ingest": IngestConfig(args.robot, args.object), "generate": generate}


def _check_kept(runs: list, args: argparse.Namespace, results: Path) -> None:
    """Refuse a --results folder keeping runs of other settings (another budget, batch size,
    object…): they would be reported as this study's, or overwritten by it."""
    import sys

    from pipeline.core import compat
    from pipeline.core.rundir import RunDir
    from pipeline.stages import BY_NAME
    from pipeline.study.comparison import kept_mismatch

    unchecked = [run for run in runs if run.is_kept and run.kept_config() is None]
    if unchecked:
        print(f"note: {len(unchecked)} runs in {results} were kept without their manifest; "
              f"only their method, seed and budget can be checked", file=sys.stderr)
    for run in runs:
        if not run.is_kept:
            continue
        expected = BY_NAME["generate"].settings(_configs(args, run.method, run.seed)["generate"],
                                                RunDir(run.run_dir))
        changes = kept_mismatch(run, expected, compat.generate_settings)
        if changes:
            raise UserError(f"{results} keeps a {run.method} seed {run.seed} run of other "
                            f"settings ({changes}); give this study its own --results folder")


def cmd_compare(args: argparse.Namespace) -> None:
    """Run every (method, seed) of the study that has not finished, then write the report.

    Raises:
        UserError: bad methods, seeds or settings, or a run that fails or conflicts.
    """
    from pipeline.cli import run_chain
    from pipeline.qd.methods import METHODS
    from pipeline.sim.robot_check import check_model
    from pipeline.study.comparison import kept_methods, seeds_on_disk, study_runs
    from pipeline.study.report import write_report

    check_model(args.robot)
    methods, seeds = _methods_and_seeds(args)
    _configs(args, methods[0], seeds[0])  # validates budget and sizes before anything runs
    out = args.out or (Path("runs") / "compare" / args.robot / Path(args.object).stem
                       / f"budget{args.budget}")
    runs = study_runs(methods, seeds, out, args.budget, args.results)

    def shown_runs() -> list:
        # With --results, every method kept there too; while running, every seed found in
        # --out or --results (a second process's share); --report-only, the seeds asked for.
        shown = list(dict.fromkeys([*methods, *kept_methods(list(METHODS), args.results)]))
        shown_seeds = seeds if args.report_only else sorted(
            {*seeds, *seeds_on_disk(shown, out, args.results)})
        return study_runs(shown, shown_seeds, out, args.budget, args.results)

    def report() -> Path:
        shown = shown_runs()
        if args.results is not None:
            for run in shown:
                if run.finished_here:
                    run.keep()
        return write_report(shown, args.results or out, robot=args.robot,
                            object_name=args.object, budget=args.budget)

    if args.results is not None:  # before anything runs: kept runs must be of this study
        _check_kept(shown_runs(), args, args.results)

    for k, run in enumerate(runs, 1):
        if args.report_only:
            break
        if run.finished_kept and not run.finished_here:
            print(f"compare: run {k}/{len(runs)}: {run.method}, seed {run.seed}: kept in "
                  f"{args.results}; not run again", flush=True)
            continue
        was_finished = run.finished
        # Finished runs are skipped by the stage runner, which also refuses a run directory
        # holding a different config (e.g. another budget) instead of mixing it in.
        print(f"compare: run {k}/{len(runs)}: {run.method}, seed {run.seed}", flush=True)
        try:
            run_chain(("ingest", "generate"), _configs(args, run.method, run.seed), run.run_dir)
        except UserError as exc:
            raise UserError(f"the {run.method} seed {run.seed} run failed or conflicts: "
                            f"{exc}") from None
        if not was_finished and k < len(runs):  # a partial report while the study goes on
            report()
    path = report()
    done = sum(r.finished for r in runs)
    print(f"compare: {done}/{len(runs)} runs finished; report in {path}")
