"""Command line: ``python -m pipeline <command> --robot R --object O [--run-dir D] ...``."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from pipeline.errors import UserError

INTERRUPTED = 130  #: exit status after Ctrl-C or SIGTERM (128 + SIGINT, as shells report it)

# Stages in pipeline order.
BUILT_STAGES = ("ingest", "difficulty", "generate", "replay", "export")


def _stage_module(name: str):
    import importlib

    return importlib.import_module(f"stages.{name}")


def default_run_dir(robot: str, object_spec: str) -> Path:
    return Path("runs") / robot / Path(object_spec).stem


def _common(parser: argparse.ArgumentParser, run_dir: bool = True) -> None:
    parser.add_argument("--robot", default="kuka_wsg50",
                        help="robot domain: kuka_wsg50 or kuka_allegro (default %(default)s)")
    parser.add_argument("--object", required=True,
                        help="catalogue name (power_drill, mug, 025_mug, banana, …) or a mesh "
                             "file (.obj .stl .ply .glb .off)")
    if run_dir:
        parser.add_argument("--run-dir", type=Path, default=None,
                            help="run directory (default runs/<robot>/<object>)")
        parser.add_argument("--force", nargs="?", const=True, default=False,
                            metavar="STAGE[,STAGE]",
                            help="rerun even if outputs are current: alone, this command's "
                                 "stages (dataset: all of them); with names, only those "
                                 "(e.g. --force export keeps the search and redoes the export)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m pipeline",
        description="qd-grasp: generate grasp demonstrations with Quality-Diversity search.",
        epilog="Environment: QDGRASP_ASSETS (offline mirror of YCB meshes), QDGRASP_CACHE "
               "(asset cache, default ~/.cache/qd-grasp).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="command")
    for name in BUILT_STAGES:
        module = _stage_module(name)
        stage_parser = sub.add_parser(name, help=module.HELP, description=module.HELP,
                                      conflict_handler="resolve")
        _common(stage_parser)
        for required in (*getattr(module, "REQUIRES", ()), name):
            _stage_module(required).add_arguments(stage_parser)

    dataset = sub.add_parser("dataset", help="run the whole pipeline, object to dataset",
                             description="Run ingest → difficulty → generate → replay → export "
                                         "with sensible defaults; finished stages are reused. "
                                         "The dataset lands in datasets/<robot>/<object>/.",
                             conflict_handler="resolve")
    _common(dataset)
    for name in BUILT_STAGES:
        _stage_module(name).add_arguments(dataset)

    evaluate = sub.add_parser("evaluate", help="evaluate one genome and print the result",
                              description="Simulate one genome (comma-separated genes in "
                                          "[-1, 1]) and print the evaluation as JSON.")
    _common(evaluate, run_dir=False)
    _stage_module("ingest").add_arguments(evaluate)  # the same asset as the run's
    evaluate.add_argument("--genome", required=True,
                          help="comma-separated genes; write --genome=-0.1,0.2,... when the "
                               "first gene is negative")
    evaluate.add_argument("--schedule", choices=("interpolate", "piecewise"),
                          default="interpolate", help="waypoint schedule (default %(default)s)")

    compare = sub.add_parser(
        "compare", help="run several methods × seeds on one domain and report",
        description="The comparison study: one generate run per (method, seed) in "
                    "OUT/<method>/seed<k> (resumable run by run), then report.md, report.json "
                    "and PNG plots in OUT: cvg(A_s) over evaluations (median, quartiles), "
                    "top-10 fitnesses, cvg(A_o), outcome and success ratios, and a Mann–Whitney "
                    "U test (Holm-corrected) of each method against ME-scs. With --results, "
                    "finished runs are also kept in that folder and the report goes there.")
    _common(compare, run_dir=False)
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
    from stages.common import add_executor_arguments

    add_executor_arguments(compare)

    sub.add_parser("objects", help="list the object catalogue",
                   description="List every catalogue name and the YCB id it resolves to.")
    return parser


def _run_dir(args) -> Path:
    # Stages read their inputs from the run directory, so they get its resolved path.
    args.run_dir = args.run_dir or default_run_dir(args.robot, args.object)
    return args.run_dir


def _check_robot(name: str) -> None:
    from pipeline.sim.robot_config import load_robot_config

    load_robot_config(name)  # raises UserError for unknown robots


def _check_settings(args, names) -> None:
    # Each stage's config() validates its flags: a bad export flag must be reported before the
    # hours of search that come first, not after them.
    for name in names:
        _stage_module(name).config(args)


def _forced(args, own: tuple[str, ...], chain: tuple[str, ...]) -> set[str]:
    """The stages ``--force`` names: ``own`` when it names none. ``chain``: what the command
    runs; naming another stage would be silently ignored, so it is an error."""
    if args.force is True:
        return set(own)
    if args.force is False:
        return set()
    names = {n for n in args.force.split(",") if n}
    unknown = sorted(names - set(BUILT_STAGES))
    if unknown or not names:
        raise UserError(f"--force names unknown stage(s) {', '.join(unknown) or '(none)'}; "
                        f"stages: {', '.join(BUILT_STAGES)}")
    outside = sorted(names - set(chain))
    if outside:
        raise UserError(f"--force {', '.join(outside)}: this command does not run it (it runs "
                        f"{', '.join(chain)})")
    return names


def _run(name: str, args, forced: set[str]) -> dict:
    from pipeline.runner import run_stage

    # Stages read it too: ingest rebuilds the cached asset, generate drops its checkpoint.
    args.force = name in forced
    return run_stage(_stage_module(name), args, args.run_dir, force=args.force)


def cmd_stage(args) -> None:
    _check_robot(args.robot)
    required = getattr(_stage_module(args.command), "REQUIRES", ())
    _run_dir(args)
    forced = _forced(args, (args.command,), (*required, args.command))
    _check_settings(args, (*required, args.command))
    for name in (*required, args.command):
        _run(name, args, forced)


def cmd_dataset(args) -> None:
    _check_robot(args.robot)
    run_dir = _run_dir(args)
    forced = _forced(args, BUILT_STAGES, BUILT_STAGES)
    _check_settings(args, BUILT_STAGES)
    manifest = {}
    for name in BUILT_STAGES:
        manifest = _run(name, args, forced)
    outputs = manifest.get("outputs", {})
    print(f"dataset: {outputs.get('demos', 0)} validated grasps in {outputs.get('dataset')} "
          f"(run directory {run_dir})")
    if not outputs.get("demos"):
        print(f"warning: the dataset has no grasps: no success of the search replayed (see "
              f"{run_dir / 'replay' / 'manifest.json'}); a larger --budget finds more",
              file=sys.stderr)


def _check_kept(runs: list, generate_flags, results: Path) -> None:
    """Refuse a --results folder keeping runs of other settings (another budget, batch size,
    object…): they would be reported as this study's, or overwritten by it."""
    import stages.generate as generate_stage
    from pipeline.comparison import kept_mismatch

    parser = build_parser()
    unchecked = [run for run in runs if run.is_kept and run.kept_config() is None]
    if unchecked:
        print(f"note: {len(unchecked)} runs in {results} were kept without their manifest; "
              f"only their method, seed and budget can be checked", file=sys.stderr)
    for run in runs:
        if not run.is_kept:
            continue
        expected = generate_stage.config(parser.parse_args(generate_flags(run)))
        changes = kept_mismatch(run, expected, generate_stage.normalize)
        if changes:
            raise UserError(f"{results} keeps a {run.method} seed {run.seed} run of other "
                            f"settings ({changes}); give this study its own --results folder")


def cmd_compare(args) -> None:
    from pipeline.comparison import kept_methods, seeds_on_disk, study_runs, write_report
    from pipeline.qd.methods import METHODS, method_key

    _check_robot(args.robot)
    methods = (list(METHODS) if args.methods == "all"
               else [method_key(m) for m in args.methods.split(",") if m])
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    except ValueError:
        raise UserError(f"--seeds must be comma-separated integers, got {args.seeds!r}") from None
    if not methods or not seeds:
        raise UserError("--methods and --seeds must name at least one each")
    if args.budget <= 0:
        raise UserError(f"--budget must be positive, got {args.budget}")
    out = args.out or (Path("runs") / "compare" / args.robot / Path(args.object).stem
                       / f"budget{args.budget}")
    runs = study_runs(methods, seeds, out, args.budget, args.results)

    def generate_flags(run) -> list[str]:
        flags = ["generate", "--robot", args.robot, "--object", args.object, "--method",
                 run.method, "--seed", str(run.seed), "--budget", str(args.budget),
                 "--checkpoint-every", str(args.checkpoint_every), "--executor", args.executor,
                 "--run-dir", str(run.run_dir)]
        for flag in ("workers", "scheduler", "batch_size", "initial_population"):
            if getattr(args, flag) is not None:
                flags += [f"--{flag.replace('_', '-')}", str(getattr(args, flag))]
        return flags + (["--extend"] if args.extend else [])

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
        _check_kept(shown_runs(), generate_flags, args.results)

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
        status = main(generate_flags(run))
        if status == INTERRUPTED:
            raise _ReportedInterrupt  # the run said so already
        if status != 0:
            raise UserError(f"the {run.method} seed {run.seed} run failed or conflicts; "
                            f"see above")
        if not was_finished and k < len(runs):  # a partial report while the study goes on
            report()
    path = report()
    done = sum(r.finished for r in runs)
    print(f"compare: {done}/{len(runs)} runs finished; report in {path}")


def cmd_evaluate(args) -> None:
    import numpy as np

    from pipeline.objects import asset_from_manifest
    from pipeline.sim.evaluation import evaluate
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    cfg = load_robot_config(args.robot)
    try:
        genome = np.array([float(x) for x in args.genome.replace(" ", "").split(",") if x])
    except ValueError:
        raise UserError("--genome must be comma-separated numbers") from None
    if genome.shape != (cfg.genome_size,) or not np.isfinite(genome).all():
        raise UserError(f"--genome needs {cfg.genome_size} finite genes for {cfg.name}, "
                        f"got {genome.size}")
    asset = asset_from_manifest(_stage_module("ingest").ingest(args, log=lambda *a: None))
    with World(cfg, asset) as world:
        result = evaluate(world, genome, schedule=args.schedule)
    print(json.dumps(result.to_dict(), indent=2))


def cmd_objects(_args) -> None:
    from pipeline.catalogue import catalogue_names

    for name, ycb_id in sorted(catalogue_names().items()):
        if name != ycb_id:
            print(f"{name:28s} {ycb_id}")


class _ReportedInterrupt(KeyboardInterrupt):
    """An interrupt a nested command has already reported."""


def _interrupt(_signum, _frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    from pipeline.provenance import code_version

    code_version()  # pinned now: manifests written hours later name the code that ran
    args = build_parser().parse_args(argv)
    handlers = {"dataset": cmd_dataset, "evaluate": cmd_evaluate, "objects": cmd_objects,
                "compare": cmd_compare}
    # SIGTERM (kill, CI timeouts, schedulers) stops a run the way Ctrl-C does: the last
    # completed generation is saved, so a rerun resumes from there.
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if in_main_thread else None
    try:
        handlers.get(args.command, cmd_stage)(args)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        if not isinstance(exc, _ReportedInterrupt):
            print("interrupted; rerun the same command to resume", file=sys.stderr)
        return INTERRUPTED
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)
    return 0
