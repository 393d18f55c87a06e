"""Stage 4, replay: re-simulate every distinct success the search found (``--grasps all``, the
default) or each success-archive elite (``--grasps elites``), keep those that reproduce, record
their trajectories and score their robustness under perturbations."""

from __future__ import annotations

import argparse
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from pipeline.core import compat
from pipeline.core.executors import make_executor
from pipeline.core.resume import Progress
from pipeline.core.rundir import RunDir
from pipeline.core.runner import config_hash, read_manifest, upstream_sha256
from pipeline.core.stage import Execution, Stage, StageContext
from pipeline.objects.catalogue import file_sha256
from pipeline.sim.cameras import check_cameras
from pipeline.sim.evaluation import EVALUATION_VERSION
from pipeline.sim.robot_check import robot_identity
from pipeline.stages.arguments import (
    PROTOCOLS,
    add_executor_arguments,
    add_protocol_arguments,
    execution,
    ingested_object,
    protocol_option,
)
from pipeline.util.atomic import write_json
from pipeline.util.errors import UserError
from pipeline.validation.grasps_file import (
    append_chunk,
    merge_chunks,
    open_partial,
)
from pipeline.validation.poses import DEFAULT_REGION, PoseOptions, PoseRegion
from pipeline.validation.validate import ReplayTask, RobustnessOptions

CHUNK = 20  #: grasps between two commits of the partial file


@dataclass(frozen=True)
class ReplayConfig:
    robot: str
    object: str
    robustness: RobustnessOptions = RobustnessOptions()
    grasps: str = "all"  #: every distinct success the search found, or only the archive elites
    execution: Execution = Execution()
    poses: PoseOptions = PoseOptions()  #: pose-diverse demos of every kept grasp (count 0: none)


def _options(args: argparse.Namespace) -> RobustnessOptions:
    trials = protocol_option(args, "robustness_trials")
    if trials < 0:
        raise UserError(f"--robustness-trials must be ≥ 0, got {trials}")
    names = tuple(n for n in args.cameras.split(",") if n)
    try:
        cameras = check_cameras(names)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if not 16 <= args.image_size <= 1024:
        raise UserError(f"--image-size must be between 16 and 1024, got {args.image_size}")
    return RobustnessOptions(trials=trials, cameras=cameras,
                             image_size=args.image_size)


GRASPS = ("all", "elites")
MAX_POSES = 1000  #: --poses: each pose is one more full evaluation of every kept grasp


def _poses(args: argparse.Namespace) -> PoseOptions:
    if not 0 <= args.poses <= MAX_POSES:
        raise UserError(f"--poses must be between 0 and {MAX_POSES}, got {args.poses}")
    if args.pose_seed < 0:
        raise UserError(f"--pose-seed must be ≥ 0, got {args.pose_seed}")
    try:
        region = PoseRegion.parse(args.pose_region)
    except ValueError as exc:
        raise UserError(f"--pose-region: {exc}") from None
    return PoseOptions(args.poses, region, args.pose_seed)


def _checked_csv(path: Path, recorded: str | None, rows: int | None) -> pd.DataFrame:
    """A CSV generate wrote, once checked against its recorded hash and row count.

    Raises:
        UserError: it is missing, or not the file generate wrote (edited, truncated, damaged).
    """
    if not path.exists():
        raise UserError(f"no {path.name} at {path.parent}; run the generate stage first")
    damaged = UserError(f"{path} is not the file generate wrote (edited or damaged); delete "
                        f"it and rerun to have generate rewrite it from its checkpoint, or "
                        f"pass --force generate to search again")
    if recorded is not None and file_sha256(path) != recorded:
        raise damaged
    try:
        frame = pd.read_csv(path)
    except (ValueError, pd.errors.ParserError):
        raise damaged from None
    genes = [c for c in frame.columns if c.startswith("gene_")]
    if "cell" not in frame or not genes or frame[genes].isna().any().any():
        raise damaged
    if rows is not None and rows != len(frame):
        raise damaged
    return frame


def _candidates(run: RunDir, grasps: str) -> list[tuple[int, int, np.ndarray]]:
    """(key, cell, genome) of every grasp to replay: each success-archive elite (key: its
    cell), or every distinct successful genome the search found (key: its evaluation).

    Raises:
        UserError: the archive or the successes file is missing or damaged.
    """
    outputs = (read_manifest(run, "generate") or {}).get("outputs", {})
    if grasps == "elites":
        frame = _checked_csv(run.generate.success_archive,
                             compat.recorded_archive_hash(outputs), outputs.get("success_cells"))
        keys = frame["cell"]
    else:
        frame = _checked_csv(run.generate.successes, outputs.get("successes_sha256"),
                             outputs.get("successes"))
        keys = frame["evaluation"]
    genes = frame[[c for c in frame.columns if c.startswith("gene_")]].to_numpy()
    items, seen = [], set()
    for key, cell, genome in zip(keys.astype(int), frame["cell"].astype(int), genes,
                                 strict=True):
        # The same genome found twice is one demonstration (elites are one per cell already).
        if grasps == "elites" or genome.tobytes() not in seen:
            seen.add(genome.tobytes())
            items.append((int(key), int(cell), genome))
    return items


class Replay(Stage):
    name = "replay"
    help = "re-simulate the success archive, keep grasps that reproduce, score their robustness"
    requires = ("ingest", "generate")

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        group = parser.add_argument_group("replay")
        group.add_argument("--robustness-trials", type=int, default=None,
                           help="perturbed re-runs per grasp (default: the protocol's, "
                                f"{PROTOCOLS['paper']['robustness_trials']} for paper and "
                                f"{PROTOCOLS['fast']['robustness_trials']} for fast; 0 "
                                "disables)")
        group.add_argument("--cameras", default="",
                           help="record RGB images from these cameras, e.g. front,wrist "
                                "(TinyRenderer; default none)")
        group.add_argument("--image-size", type=int, default=RobustnessOptions.image_size,
                           help="image width and height in pixels (default %(default)s)")
        group.add_argument("--grasps", choices=GRASPS, default=ReplayConfig.grasps,
                           help="replay every distinct successful genome the search found "
                                "(all, the default: several per cell) or only each cell's "
                                "elite of the success archive (elites, the paper's A_s)")
        group.add_argument("--poses", type=int, default=PoseOptions.count,
                           help="also re-target every kept grasp to this many object poses "
                                "and keep the ones that grasp there (default 0: none)")
        group.add_argument("--pose-region", default=DEFAULT_REGION,
                           help="offsets of those poses from the resting pose, uniform: "
                                "dx, dy in m, dyaw in rad (default %(default)s)")
        group.add_argument("--pose-seed", type=int, default=PoseOptions.seed,
                           help="seed of the pose draws (default %(default)s)")
        add_protocol_arguments(parser)
        add_executor_arguments(parser)

    def configure(self, args: argparse.Namespace) -> ReplayConfig:
        return ReplayConfig(args.robot, args.object, _options(args), grasps=args.grasps,
                            execution=execution(args), poses=_poses(args))

    def settings(self, config: ReplayConfig, run: RunDir) -> dict:
        source = (run.generate.success_archive if config.grasps == "elites"
                  else run.generate.successes)
        ours = {"robot": config.robot, "object": config.object,
                "robustness": vars(config.robustness),
                "success_archive_sha256": file_sha256(source) if source.exists() else None,
                "evaluation_version": EVALUATION_VERSION, **robot_identity(config.robot)}
        if config.poses.count:  # without poses, the settings read as before they existed
            ours["poses"] = {"count": config.poses.count, "seed": config.poses.seed,
                             "region": vars(config.poses.region)}
        # Replaying only the elites is what replay always did: its settings read as before.
        return ours if config.grasps == "elites" else {**ours, "grasps": config.grasps}

    def normalize(self, settings: dict) -> dict:
        return compat.evaluation_settings(settings)

    def outputs(self, config: ReplayConfig, run: RunDir) -> list[Path]:
        return [run.replay.grasps, run.replay.summary]

    def run(self, config: ReplayConfig, context: StageContext) -> dict:
        run, options, log = context.run, config.robustness, context.log
        manifest = ingested_object(run)
        items = _candidates(run, config.grasps)
        # The upstream stages too: a partial file made on another object must not be resumed.
        digest = config_hash({**self.settings(config, run),
                              "upstream": upstream_sha256(run, self.requires, context.stages)})
        progress = Progress(run.replay.progress, digest)
        folder = run.replay.chunks
        state = open_partial(folder, progress, context.forced(self.name), log, run.replay.partial)
        state = _replay(folder, state, progress, items, config, manifest, log)
        attrs = {"robot": config.robot, "object": manifest["name"],
                 "cameras": ",".join(options.cameras)}
        summary = merge_chunks(folder, state, run.replay.grasps, attrs, config)
        write_json(run.replay.summary, summary)
        # Last: until the summary is written, a rerun merges the same chunks again.
        progress.clear()
        shutil.rmtree(folder)
        rate, robust = summary["reproduction_rate"], summary["mean_robustness"]
        log(f"replay: {summary['reproduced']}/{summary['candidates']} grasps reproduced"
            + (f" ({rate:.1%})" if rate is not None else "")
            + (f", mean robustness {robust:.2f}" if robust is not None else ""))
        screen = ((read_manifest(run, "generate") or {}).get("config", {})
                  .get("fidelity") or {}).get("name", "full")
        if screen != "full" and summary["candidates"] > summary["reproduced"]:
            log(f"replay: {summary['candidates'] - summary['reproduced']} successes of the "
                f"search's {screen} screen did not hold at full fidelity and were dropped")
        elif rate is not None and rate < 0.99:
            log("replay: WARNING reproduction below 99 % — evaluation is meant to be "
                "deterministic")
        return {"grasps": str(run.replay.grasps), **summary}


def _replay(folder: Path, state: dict, progress: Progress, items: list, config: ReplayConfig,
            manifest: dict, log) -> dict:
    """Replay the items not yet in ``folder``'s chunk files, chunk by chunk, each committed as
    it comes; returns the final progress."""
    done = state["done"]
    if done:
        log(f"replay: resuming at {done}/{len(items)} grasps")
    ex = config.execution
    task = ReplayTask(config.robot, manifest, config.robustness, config.poses)
    executor = make_executor(ex.executor, task, ex.workers, ex.scheduler)
    try:
        with tqdm(total=len(items), initial=done, unit="grasp", desc="replay",
                  dynamic_ncols=True) as bar:
            for start in range(done, len(items), CHUNK):
                chunk = executor.map(items[start:start + CHUNK])
                # Written, then forgotten: memory stays one chunk.
                state = append_chunk(folder, chunk, state)
                progress.save(state)
                bar.update(len(chunk))
    finally:
        executor.close()
    return state
