"""Command line: ``python -m pipeline <command> --robot R --object O [--run-dir D] ...``.

The entry point: the only module of the library that knows the concrete stages (``stages``).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from pipeline.sim.fidelity import CLOSINGS
from pipeline.util.errors import UserError

INTERRUPTED = 130  #: exit status after Ctrl-C or SIGTERM (128 + SIGINT, as shells report it)


def default_run_dir(robot: str, object_spec: str) -> Path:
    """``runs/<robot>/<object>``: where a command works unless given ``--run-dir``."""
    from pipeline.sim.robot_config import robot_name

    return Path("runs") / robot_name(robot) / Path(object_spec).stem


def _registry():
    from pipeline import stages

    return stages.STAGES, stages.BY_NAME


def _common(parser: argparse.ArgumentParser, run_dir: bool = True) -> None:
    add_robot_argument(parser)
    parser.add_argument("--object", required=True,
                        help="catalogue name (power_drill, mug, 025_mug, banana, …) or a mesh "
                             "file (.obj .stl .ply .glb .off)")
    if run_dir:
        parser.add_argument("--run-dir", type=Path, default=None,
                            help="run directory (default runs/<robot>/<object>)")
        add_force_argument(parser)


def add_robot_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", default="kuka_wsg50",
                        help="robot: a name in configs/robots/ (kuka_wsg50, kuka_allegro, "
                             "franka_panda, so101) or a robot .yaml path (default %(default)s)")


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--force", nargs="?", const=True, default=False,
                        metavar="STAGE[,STAGE]",
                        help="rerun even if outputs are current: alone, this command's "
                             "stages (dataset: all of them); with names, only those "
                             "(e.g. --force export keeps the search and redoes the export)")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command: one per stage (with its required stages' flags), dataset,
    evaluate, compare and objects."""
    from pipeline.cli.compare import add_compare_parser
    from pipeline.cli.multi_object import add_merge_parser
    from pipeline.cli.policy import add_policy_parser
    from pipeline.cli.probe import add_robot_check_parser
    from pipeline.cli.sweep import add_sweep_parser

    all_stages, by_name = _registry()
    parser = argparse.ArgumentParser(
        prog="python -m pipeline",
        description="qd-grasp: generate grasp demonstrations with Quality-Diversity search.",
        epilog="Environment: QDGRASP_ASSETS (offline mirror of YCB meshes), QDGRASP_CACHE "
               "(asset cache, default ~/.cache/qd-grasp).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="command")
    for stage in all_stages:
        stage_parser = sub.add_parser(stage.name, help=stage.help, description=stage.help,
                                      conflict_handler="resolve")
        _common(stage_parser)
        for name in (*stage.requires, stage.name):
            by_name[name].add_arguments(stage_parser)

    dataset = sub.add_parser("dataset", help="run the whole pipeline, object to dataset",
                             description="Run ingest → difficulty → generate → replay → export "
                                         "with sensible defaults; finished stages are reused. "
                                         "The dataset lands in datasets/<robot>/<object>/.",
                             conflict_handler="resolve")
    _common(dataset)
    for stage in all_stages:
        stage.add_arguments(dataset)

    evaluate = sub.add_parser("evaluate", help="evaluate one genome and print the result",
                              description="Simulate one genome (comma-separated genes in "
                                          "[-1, 1]) and print the evaluation as JSON.")
    _common(evaluate, run_dir=False)
    by_name["ingest"].add_arguments(evaluate, search=False)  # the same asset as the run's
    evaluate.add_argument("--genome", required=True,
                          help="comma-separated genes; write --genome=-0.1,0.2,... when the "
                               "first gene is negative")
    evaluate.add_argument("--schedule", choices=("interpolate", "piecewise"),
                          default="interpolate", help="waypoint schedule (default %(default)s)")
    evaluate.add_argument("--closing", choices=CLOSINGS, default="touch",
                          help="what closes the hand: touch (the palmar reflex alone, the "
                               "paper's; default) or waypoint (the fast protocol's: also at "
                               "waypoint 2 untouched); a run's genome replays under its own "
                               "(generate's manifest records closing when not touch)")
    add_compare_parser(sub, _common)
    add_sweep_parser(sub)
    add_merge_parser(sub)
    add_policy_parser(sub, _common)
    add_robot_check_parser(sub)
    sub.add_parser("objects", help="list the object catalogue",
                   description="List every catalogue name and the YCB id it resolves to.")
    return parser


def _forced(args, own: tuple[str, ...], chain: tuple[str, ...]) -> frozenset[str]:
    """The stages ``--force`` names: ``own`` when it names none. ``chain``: what the command
    runs; naming another stage would be silently ignored, so it is an error."""
    if args.force is True:
        return frozenset(own)
    if args.force is False:
        return frozenset()
    names = {n for n in args.force.split(",") if n}
    known = [stage.name for stage in _registry()[0]]
    unknown = sorted(names - set(known))
    if unknown or not names:
        raise UserError(f"--force names unknown stage(s) {', '.join(unknown) or '(none)'}; "
                        f"stages: {', '.join(known)}")
    outside = sorted(names - set(chain))
    if outside:
        raise UserError(f"--force {', '.join(outside)}: this command does not run it (it runs "
                        f"{', '.join(chain)})")
    return frozenset(names)


def run_chain(names: tuple[str, ...], configs: dict, run_dir: Path,
              force: frozenset[str] = frozenset(), log=print) -> dict[str, dict]:
    """Run the named stages in order with their configs, holding the run folder's lock; returns
    every stage's manifest, by name.

    Raises:
        UserError: another command holds the run folder, or a stage refused to run.
    """
    from pipeline.core.attempts import recorded_attempt
    from pipeline.core.rundir import RunDir
    from pipeline.core.runner import run_stage
    from pipeline.core.stage import StageContext
    from pipeline.util.lock import exclusive

    _, by_name = _registry()
    context = StageContext(RunDir(run_dir), force, log, by_name)
    manifests: dict[str, dict] = {}
    # The journal line is written inside the lock: an attempt that found the folder busy did
    # nothing to it.
    with exclusive(Path(run_dir), "run folder"), recorded_attempt(Path(run_dir), names):
        for name in names:  # every refusal that can be known now, before the first stage runs
            by_name[name].preflight(configs[name], context)
        for name in names:
            manifests[name] = run_stage(by_name[name], configs[name], context)
    return manifests


def _configs(args, names: tuple[str, ...]) -> dict:
    # Every stage's flags are checked before the first one runs: a bad export flag must be
    # reported before the hours of search that come first, not after them.
    from pipeline.sim.robot_check import check_model

    check_model(args.robot)  # an unknown robot, a bad YAML, indices its model does not have
    _, by_name = _registry()
    return {name: by_name[name].configure(args) for name in names}


def cmd_stage(args) -> None:
    """Run one stage and the stages it requires (finished ones are skipped)."""
    chain = (*_registry()[1][args.command].requires, args.command)
    configs = _configs(args, chain)
    forced = _forced(args, (args.command,), chain)
    run_chain(chain, configs, args.run_dir or default_run_dir(args.robot, args.object), forced)


def cmd_dataset(args) -> None:
    """Run the whole pipeline, object to dataset, and say where the dataset is."""
    chain = tuple(stage.name for stage in _registry()[0])
    configs = _configs(args, chain)
    forced = _forced(args, chain, chain)
    import time

    from pipeline.cli.summary import summary_table

    run_dir = args.run_dir or default_run_dir(args.robot, args.object)
    started = time.time()
    manifests = run_chain(chain, configs, run_dir, forced)
    outputs = manifests["export"].get("outputs", {})
    print(summary_table(manifests, started))
    print(f"dataset: {outputs.get('demos', 0)} validated grasps in {outputs.get('dataset')} "
          f"(run directory {run_dir})")
    if not outputs.get("demos"):
        print(f"warning: the dataset has no grasps: no success of the search replayed (see "
              f"{Path(run_dir) / 'replay' / 'manifest.json'}); a larger --budget finds more",
              file=sys.stderr)


def cmd_evaluate(args) -> None:
    """Simulate one genome and print its result as JSON.

    Raises:
        UserError: a malformed genome, or genes outside [-1, 1].
    """
    import numpy as np

    from pipeline.objects.assets import asset_from_manifest
    from pipeline.objects.ingestion import ingest
    from pipeline.sim.evaluation import evaluate
    from pipeline.sim.robot_check import check_model
    from pipeline.sim.scene import World

    cfg = check_model(args.robot)
    try:
        genome = np.array([float(x) for x in args.genome.replace(" ", "").split(",") if x])
    except ValueError:
        raise UserError("--genome must be comma-separated numbers") from None
    if genome.shape != (cfg.genome_size,) or not np.isfinite(genome).all():
        raise UserError(f"--genome needs {cfg.genome_size} finite genes for {cfg.name}, "
                        f"got {genome.size}")
    if np.abs(genome).max() > 1.0:
        raise UserError(f"genes must lie in [-1, 1]; gene {int(np.abs(genome).argmax())} is "
                        f"{genome[np.abs(genome).argmax()]}")
    config = _registry()[1]["ingest"].configure(args)
    asset = asset_from_manifest(ingest(config, log=lambda *a: None))
    with World(cfg, asset) as world:
        result = evaluate(world, genome, schedule=args.schedule, closing=args.closing)
    print(json.dumps(result.to_dict(), indent=2))


def cmd_objects(_args) -> None:
    """Print the catalogue: every object name and the YCB id it resolves to."""
    from pipeline.objects.catalogue import catalogue_names

    for name, ycb_id in sorted(catalogue_names().items()):
        if name != ycb_id:
            print(f"{name:28s} {ycb_id}")


def _interrupt(_signum, _frame) -> None:
    # Later SIGTERMs are ignored, or they would cut short the last generation's save and the
    # journal line: a sweep's object gets one per exiting thread of its Dask worker
    # (PR_SET_PDEATHSIG; measured: 2, 1 ms apart). main() puts the caller's handler back.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit status (0; what the command returns, robot-check's
    1 when a check failed, sweep's 1 when an object failed; 2 for a UserError, 130 when
    interrupted)."""
    from pipeline.cli.compare import cmd_compare
    from pipeline.cli.multi_object import cmd_merge
    from pipeline.cli.policy import cmd_policy_eval
    from pipeline.cli.probe import cmd_robot_check
    from pipeline.cli.sweep import cmd_sweep
    from pipeline.util.provenance import code_version

    code_version()  # pinned now: manifests written hours later name the code that ran
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    handlers = {"dataset": cmd_dataset, "evaluate": cmd_evaluate, "objects": cmd_objects,
                "compare": cmd_compare, "merge": cmd_merge, "policy-eval": cmd_policy_eval,
                "robot-check": cmd_robot_check,
                # the sweep hands its dataset flags on to each object's command as given
                "sweep": lambda parsed: cmd_sweep(parsed, argv)}
    # SIGTERM (kill, CI timeouts, schedulers) stops a run the way Ctrl-C does: the last
    # completed generation is saved, so a rerun resumes from there.
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if in_main_thread else None
    # Past a file size limit (ulimit -f) a write fails with EFBIG, which is reported as one
    # line like a full disk, instead of SIGXFSZ killing the process in mid-write.
    size_limit = signal.signal(signal.SIGXFSZ, signal.SIG_IGN) if in_main_thread else None
    try:
        status = handlers.get(args.command, cmd_stage)(args)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        # A disk that filled up, turned read-only or went away under a writer that did not
        # catch it (pipeline.util.disk); any other OSError is a bug and keeps its traceback.
        from pipeline.util.disk import disk_error

        error = disk_error(exc, exc.filename2 or exc.filename)  # a copy's destination
        if error is None:
            raise
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; rerun the same command to resume", file=sys.stderr)
        return INTERRUPTED
    finally:
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGXFSZ, size_limit)
    return status or 0
