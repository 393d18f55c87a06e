"""Stage 3, generate: QD search (ME-scs by default) → outcome and success archives, metrics."""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from pipeline.atomic import write_json, write_text
from pipeline.errors import UserError
from pipeline.executors import EvaluateTask, make_executor
from pipeline.qd.archives import success_elites
from pipeline.qd.generation import (
    Checkpoint,
    GenerationState,
    extend,
    load_checkpoint,
    new_state,
    remove_checkpoints,
    run_generation,
)
from pipeline.qd.methods import METHODS, MethodParams, make_method, method_key
from pipeline.runner import config_hash, upstream_sha256
from pipeline.sim.robot_config import load_robot_config
from stages.common import add_executor_arguments, ingested_object

NAME = "generate"
HELP = "run Quality-Diversity search and write the outcome and success archives"
REQUIRES = ("ingest",)
METRICS, SUMMARY = "metrics.csv", "summary.json"
OUTCOME_ARCHIVE, SUCCESS_ARCHIVE = "outcome_archive.csv", "success_archive.csv"
OUTPUTS = (METRICS, OUTCOME_ARCHIVE, SUCCESS_ARCHIVE, SUMMARY)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("generate")
    group.add_argument("--method", default="me_scs",
                       help=f"QD method: {', '.join(sorted(METHODS))} (default %(default)s)")
    group.add_argument("--budget", type=int, default=5000,
                       help="number of evaluations (default %(default)s)")
    group.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
    group.add_argument("--batch-size", type=int, default=MethodParams.batch_size,
                       help="λ: offspring per generation (default %(default)s, the paper's)")
    group.add_argument("--initial-population", type=int,
                       default=MethodParams.initial_population,
                       help="uniform random genomes first (default %(default)s)")
    group.add_argument("--checkpoint-every", type=int, default=500,
                       help="evaluations between checkpoints (default %(default)s)")
    group.add_argument("--extend", action="store_true",
                       help="continue the finished run in --run-dir to a larger --budget, keeping "
                            "its evaluations; the result equals a run started with that budget "
                            "when the old budget ended on a generation boundary")
    add_executor_arguments(parser)


def config(args: argparse.Namespace) -> dict:
    """The stage's settings; raises UserError for bad ones (checked before any stage runs)."""
    if args.budget <= 0:
        raise UserError(f"--budget must be positive, got {args.budget}")
    # The registry key, so "CMA-MAE" and "cma_mae" name the same run.
    return {"robot": args.robot, "object": args.object, "method": method_key(args.method),
            "budget": args.budget, "seed": args.seed, "params": vars(_params(args))}


def normalize(previous: dict) -> dict:
    """A manifest's config as this code writes it: older code kept the method as typed."""
    try:
        return {**previous, "method": method_key(previous["method"])}
    except (KeyError, UserError):
        return previous


def _same(digest: str, ours: dict, args: argparse.Namespace) -> bool:
    """Whether a checkpoint's config hash is that of ``ours``, also as older code hashed it
    (with the method spelled as on the command line, e.g. "CMA-MAE")."""
    return digest in (config_hash(ours), config_hash({**ours, "method": args.method}))


def continues(previous: dict, config: dict, args: argparse.Namespace, folder: Path) -> bool:
    """Whether the finished run ``previous`` may be continued instead of replaced (--extend).

    Checked before the runner touches the folder: extending needs the finished run's checkpoint.

    Raises:
        UserError: not --extend, or no usable checkpoint of the finished run.
    """
    old_budget = previous.get("budget", 0)
    if {**previous, "budget": config["budget"]} != config or old_budget >= config["budget"]:
        return False
    if not args.extend:
        raise _finished_run(folder, old_budget, config["budget"])
    saved = load_checkpoint(folder)  # a damaged or pickled one raises its own line
    if (saved is None or saved.evaluations != old_budget
            or not _same(saved.config_hash, previous, args)):
        raise UserError(f"{folder} has no checkpoint of its finished run to extend (missing or "
                        f"from an older format); pass --force generate to start over")
    return True


def _finished_run(folder: Path, done: int, budget: int) -> UserError:
    return UserError(f"{folder} holds a finished {done}-evaluation run of this config; pass "
                     f"--extend to continue it to {budget}, --force generate to replace it, "
                     f"or choose another --run-dir")


def _params(args: argparse.Namespace) -> MethodParams:
    for flag in ("batch_size", "initial_population"):
        if getattr(args, flag) <= 0:
            name = flag.replace("_", "-")
            raise UserError(f"--{name} must be positive, got {getattr(args, flag)}")
    return MethodParams(batch_size=args.batch_size, initial_population=args.initial_population)


def _saved_checkpoint(args: argparse.Namespace, folder: Path, fresh: GenerationState,
                      upstream: str | None, log) -> Checkpoint | None:
    """The checkpoint this run may go on from, or None to search afresh.

    Raises:
        CheckpointError: a pickled, damaged or foreign checkpoint (--force generate removes it).
    """
    if getattr(args, "force", False):  # --force generate searches again, whatever is there
        remove_checkpoints(folder)
        return None
    saved = load_checkpoint(folder)
    if saved is not None and not saved.current(fresh.method):
        log("generate: the checkpoint was written by an older version of the search code; "
            "starting over")
        return None
    if saved is not None and saved.upstream not in (None, upstream):
        log("generate: the object changed since the checkpoint was written; starting over")
        return None
    return saved


def _resumable_state(saved: Checkpoint | None, fresh: GenerationState,
                     args: argparse.Namespace, folder: Path, log) -> GenerationState | None:
    """``fresh`` restored from the checkpoint to go on from under this config, or None to
    start afresh.

    Raises:
        UserError: the checkpoint is of another config, or of a finished run and no --extend.
    """
    if saved is None:
        return None
    ours = config(args)
    digest = config_hash(ours)
    if _same(saved.config_hash, ours, args):
        state = saved.restore(fresh)
        state.config_hash = digest
        if state.evaluations > 0:
            log(f"generate: resuming at {state.evaluations}/{args.budget} evaluations")
        return state
    # A finished run of budget B holds exactly B evaluations, which identifies its config.
    finished = _same(saved.config_hash, {**ours, "budget": saved.evaluations}, args)
    if finished and saved.evaluations < args.budget:
        if not args.extend:
            raise _finished_run(folder, saved.evaluations, args.budget)
        log(f"generate: extending the finished {saved.evaluations}-evaluation run to "
            f"{args.budget}" + {True: " (its last generation was cut short, so the result will "
                                      "differ from a run started with this budget)",
                                None: " (an older checkpoint: whether the result equals a run "
                                      "started with this budget is unknown)",
                                False: ""}[saved.truncated])
        state = saved.restore(fresh)
        extend(state, digest)
        return state
    heading_for = saved.budget
    if heading_for is not None and _same(saved.config_hash, {**ours, "budget": heading_for},
                                         args):
        raise UserError(f"{folder} holds an unfinished run of this config to --budget "
                        f"{heading_for} ({saved.evaluations} evaluations done); rerun with "
                        f"--budget {heading_for} to finish it, or pass --force generate to "
                        f"discard it")
    raise UserError(f"{folder} holds an unfinished run with another config; pass --force "
                    f"generate to discard it or choose another --run-dir")


def _archive_csv(data: dict, genome_size: int) -> str:
    frame = pd.DataFrame({"cell": data["index"], "success": data["success"],
                          "fitness": data["fitness"]})
    for k, name in enumerate("xyz"):
        frame[f"descriptor_{name}"] = data["measures"][:, k]
    for k in range(genome_size):
        frame[f"gene_{k}"] = data["solution"][:, k]
    buffer = io.StringIO()
    frame.sort_values("cell").to_csv(buffer, index=False, float_format="%.17g")
    return buffer.getvalue()


def outputs(args: argparse.Namespace, folder: Path) -> list[Path]:
    return [folder / name for name in OUTPUTS]


def run(args: argparse.Namespace, folder: Path, log) -> dict:
    cfg = load_robot_config(args.robot)
    method = make_method(args.method, cfg, args.seed, _params(args))  # validates first
    manifest = ingested_object(folder)
    digest = config_hash(config(args))
    upstream = upstream_sha256(folder.parent, REQUIRES)
    fresh = new_state(digest, method, cfg, args.seed)
    saved = _saved_checkpoint(args, folder, fresh, upstream, log)
    state = _resumable_state(saved, fresh, args, folder, log) or fresh
    state.budget = args.budget  # lets a later rerun name the budget it was heading for
    state.upstream = upstream
    executor = make_executor(args.executor, EvaluateTask(args.robot, manifest), args.workers,
                             args.scheduler)
    bar = tqdm(total=args.budget, initial=state.evaluations, unit="eval", desc=args.method,
               dynamic_ncols=True)

    def progress(s, rate: float) -> None:
        row = s.rows[-1]
        bar.update(s.evaluations - bar.n)
        bar.set_postfix(evals_s=f"{rate:.1f}", successes=row["successes"],
                        cvg_As=f"{row['cvg_success']:.4f}")

    try:
        state = run_generation(state, executor, args.budget, folder,
                               checkpoint_every=args.checkpoint_every, progress=progress)
    finally:
        bar.close()
        executor.close()
    rows = pd.DataFrame(state.rows)
    write_text(folder / METRICS, rows.to_csv(index=False))
    outcome = state.tracker.outcome.data()
    write_text(folder / OUTCOME_ARCHIVE, _archive_csv(outcome, cfg.genome_size))
    write_text(folder / SUCCESS_ARCHIVE,
               _archive_csv(success_elites(state.tracker.outcome), cfg.genome_size))
    summary = {**state.rows[-1], "method": method_key(args.method), "seed": args.seed,
               "wall_seconds": state.wall_seconds,
               "evals_per_second": state.evaluations / max(state.wall_seconds, 1e-9),
               "workers": executor.workers, "executor": args.executor}
    if state.extensions:
        summary["extended_from"] = [evaluations for evaluations, _ in state.extensions]
        exact = [e for _, e in state.extensions]
        # None: an older checkpoint that did not record whether its last generation was cut.
        summary["equals_a_fresh_run"] = False if False in exact else (
            None if None in exact else True)
    write_json(folder / SUMMARY, summary)
    log(f"generate: {state.evaluations} evaluations, {summary['successes']} successes, "
        f"cvg(A_s) = {summary['cvg_success']:.4f}, {summary['evals_per_second']:.2f} evals/s")
    return {"summary": summary, "success_archive": str(folder / SUCCESS_ARCHIVE)}
