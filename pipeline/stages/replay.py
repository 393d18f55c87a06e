"""Stage 4, replay: re-simulate every distinct success the search found (``--grasps all``, the
default) or each success-archive elite (``--grasps elites``), keep those that reproduce, record
their trajectories and score their robustness under perturbations."""

from __future__ import annotations

import argparse
import shutil
from dataclasses import dataclass
from pathlib import Path

from pipeline.core import compat
from pipeline.core.chunks import evaluate_in_chunks
from pipeline.core.protocols import PROTOCOLS, closing_settings
from pipeline.core.resume import Progress
from pipeline.core.rundir import RunDir
from pipeline.core.runner import config_hash, upstream_sha256
from pipeline.core.stage import Execution, Stage, StageContext
from pipeline.formats.robot_layout import warn_without_view
from pipeline.objects.catalogue import file_sha256
from pipeline.objects.ingestion import ingested_object
from pipeline.sim.evaluation import EVALUATION_VERSION
from pipeline.sim.robot_check import robot_identity
from pipeline.sim.robot_config import load_robot_config
from pipeline.stages.arguments import (
    add_executor_arguments,
    add_protocol_arguments,
    execution,
    protocol_option,
)
from pipeline.util.atomic import write_json
from pipeline.validation.candidates import GRASPS, replay_candidates, screen_verdict, search_closing
from pipeline.validation.grasps_file import append_chunk, merge_chunks, open_partial, summary_line
from pipeline.validation.poses import DEFAULT_REGION, PoseOptions, pose_options
from pipeline.validation.validate import ReplayTask, RobustnessOptions, robustness_options

CHUNK = 20  #: grasps between two commits of the partial file


@dataclass(frozen=True)
class ReplayConfig:
    robot: str
    object: str
    robustness: RobustnessOptions = RobustnessOptions()
    grasps: str = "all"  #: every distinct success the search found, or only the archive elites
    execution: Execution = Execution()
    poses: PoseOptions = PoseOptions()  #: pose-diverse demos of every kept grasp (count 0: none)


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
        robustness = robustness_options(protocol_option(args, "robustness_trials"),
                                        args.cameras, args.image_size)
        return ReplayConfig(args.robot, args.object, robustness, grasps=args.grasps,
                            execution=execution(args),
                            poses=pose_options(args.poses, args.pose_region, args.pose_seed))

    def settings(self, config: ReplayConfig, run: RunDir) -> dict:
        source = (run.generate.success_archive if config.grasps == "elites"
                  else run.generate.successes)
        ours = {"robot": config.robot, "object": config.object,
                "robustness": vars(config.robustness),
                "success_archive_sha256": file_sha256(source) if source.exists() else None,
                "evaluation_version": EVALUATION_VERSION, **robot_identity(config.robot),
                **closing_settings(search_closing(run))}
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
        manifest = ingested_object(run.ingest.object)
        warn_without_view(load_robot_config(config.robot), options.cameras)
        items = replay_candidates(run, config.grasps, options.cameras)
        # The upstream stages too: a partial file made on another object must not be resumed.
        digest = config_hash({**self.settings(config, run),
                              "upstream": upstream_sha256(run, self.requires, context.stages)})
        progress = Progress(run.replay.progress, digest)
        folder = run.replay.chunks
        state = open_partial(folder, progress, context.forced(self.name), log, run.replay.partial)
        state = _replay(folder, state, progress, items, config, manifest, search_closing(run), log)
        attrs = {"robot": config.robot, "object": manifest["name"],
                 "cameras": ",".join(options.cameras)}
        summary = merge_chunks(folder, state, run.replay.grasps, attrs, config)
        write_json(run.replay.summary, summary)
        # Last: until the summary is written, a rerun merges the same chunks again.
        progress.clear()
        shutil.rmtree(folder)
        log(summary_line(summary))
        verdict = screen_verdict(run, summary)
        if verdict is not None:
            log(verdict)
        return {"grasps": str(run.replay.grasps), **summary}


def _replay(folder: Path, state: dict, progress: Progress, items: list, config: ReplayConfig,
            manifest: dict, closing: str, log) -> dict:
    """Replay the items not yet in ``folder``'s chunk files under the search's ``closing``
    rule, chunk by chunk, each committed as it comes; returns the final progress."""
    if state["done"]:
        log(f"replay: resuming at {state['done']}/{len(items)} grasps")
    task = ReplayTask(config.robot, manifest, config.robustness, config.poses, closing)

    def commit(_, records) -> None:
        nonlocal state
        state = append_chunk(folder, records, state)  # written, then forgotten: one chunk
        progress.save(state)

    evaluate_in_chunks(config.execution, task, items, done=state["done"], size=CHUNK,
                       after=commit, unit="grasp", desc="replay")
    return state
