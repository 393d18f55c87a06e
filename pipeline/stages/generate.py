"""Stage 3, generate: QD search (ME-scs by default) → outcome and success archives, metrics."""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

from pipeline.core import compat, search_records
from pipeline.core.chunks import evaluating
from pipeline.core.executors import EvaluateTask
from pipeline.core.rundir import RunDir
from pipeline.core.runner import config_hash, upstream_sha256
from pipeline.core.search_resume import checkpoint_digest, may_extend, starting_state
from pipeline.core.stage import Stage, StageContext
from pipeline.objects.catalogue import file_sha256
from pipeline.objects.ingestion import ingested_object
from pipeline.qd.archives import success_elites
from pipeline.qd.generation import GenerationState, new_state, run_generation
from pipeline.qd.methods import METHODS, MethodParams, make_method
from pipeline.seeding.genome_tables import write_results
from pipeline.seeding.options import make_seeding
from pipeline.seeding.search_config import GenerateConfig, generate_config, search_settings
from pipeline.sim.robot_check import robot_identity
from pipeline.sim.robot_config import load_robot_config
from pipeline.stages.arguments import (
    add_executor_arguments,
    add_protocol_arguments,
    add_search_arguments,
    execution,
    protocol_closing,
    protocol_fidelity,
    search_options,
)


class Generate(Stage):
    name = "generate"
    help = "run Quality-Diversity search and write the outcome and success archives"
    requires = ("ingest",)

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        group = parser.add_argument_group("generate")
        group.add_argument("--method", default=GenerateConfig.method,
                           help=f"QD method: {', '.join(sorted(METHODS))} (default %(default)s)")
        group.add_argument("--budget", type=int, default=None,
                           help="number of evaluations (default: the robot YAML's "
                                f"default_budget, sized for about 30 min on 2 cores; "
                                f"{GenerateConfig.budget} where it has none)")
        group.add_argument("--seed", type=int, default=GenerateConfig.seed,
                           help="random seed (default %(default)s)")
        group.add_argument("--batch-size", type=int, default=MethodParams.batch_size,
                           help="λ: offspring per generation (default %(default)s, the paper's)")
        group.add_argument("--initial-population", type=int,
                           default=MethodParams.initial_population,
                           help="uniform random genomes first (default %(default)s)")
        add_search_arguments(group)
        group.add_argument("--checkpoint-every", type=int,
                           default=GenerateConfig.checkpoint_every,
                           help="evaluations between checkpoints (default %(default)s)")
        group.add_argument("--extend", action="store_true",
                           help="continue the finished run in --run-dir to a larger --budget, "
                                "keeping its evaluations; the result equals a run started with "
                                "that budget when the old budget ended on a generation boundary")
        add_protocol_arguments(parser)
        add_executor_arguments(parser)

    def configure(self, args: argparse.Namespace) -> GenerateConfig:
        search = search_options(args)
        return generate_config(args.robot, args.object, args.method, args.budget, args.seed,
                               args.batch_size, args.initial_population,
                               search["success_sigma"], search["fill"], args.init_from,
                               approach_shares=search["approach_shares"],
                               prior=search["prior"],
                               checkpoint_every=args.checkpoint_every, extend=args.extend,
                               execution=execution(args), fidelity=protocol_fidelity(args),
                               closing=protocol_closing(args))

    def settings(self, config: GenerateConfig, run: RunDir) -> dict:
        # The robot's content is an input: checkpoints are keyed by the search's settings
        # and carry it in their upstream hash (``pipeline.core.search_resume``).
        return {**search_settings(config), **robot_identity(config.robot)}

    def normalize(self, settings: dict) -> dict:
        return compat.generate_settings(settings)

    def outputs(self, config: GenerateConfig, run: RunDir) -> list[Path]:
        return list(run.generate.outputs)

    def continues(self, previous: dict, current: dict, config: GenerateConfig,
                  context: StageContext) -> bool:
        """Whether the finished run ``previous`` may be continued (--extend); checked before
        the runner touches the folder (``pipeline.core.search_resume``)."""
        return may_extend(previous, current, config.budget, config.extend,
                          context.run.generate.path)

    def _state(self, config: GenerateConfig, context: StageContext, method) -> GenerationState:
        """The checkpointed state to go on from under this config, or a new one."""
        ours = search_settings(config)
        stages_hash = upstream_sha256(context.run, self.requires, context.stages)
        # What the search ran on: the object (ingest) and the robot's content.
        upstream = config_hash({"stages": stages_hash, **robot_identity(config.robot)})
        fresh = new_state(checkpoint_digest(ours), method, load_robot_config(config.robot),
                          config.seed)
        return starting_state(context.run.generate.path, fresh, ours, config.budget,
                              config.extend, context.forced(self.name),
                              (upstream, stages_hash), context.log)

    def run(self, config: GenerateConfig, context: StageContext) -> dict:
        cfg, files = load_robot_config(config.robot), context.run.generate
        manifest = ingested_object(context.run.ingest.object)
        seeding = make_seeding(config.prior, config.init_from, cfg, manifest,
                               config.params.initial_population, config.seed, context.log)
        method = make_method(config.method, cfg, config.seed, config.params, seeding)
        state = self._state(config, context, method)
        recording = search_records.records_successes(config.fidelity)
        recorded = files.recorded
        search_records.prune(recorded, state.evaluations)
        task = EvaluateTask(config.robot, manifest, config.fidelity, config.closing, recording)
        with evaluating(config.execution, task, total=config.budget, done=state.evaluations,
                        desc=config.method) as (executor, bar):
            def progress(s, rate: float) -> None:
                row = s.rows[-1]
                # The postfix first, shown by the update's redraw: one line per redraw in a log
                bar.set_postfix(evals_s=f"{rate:.1f}", successes=row["successes"],
                                cvg_As=f"{row['cvg_success']:.4f}", refresh=False)
                bar.update(s.evaluations - bar.n)

            # The search's generations are the chunks, checkpointed between them.
            state = run_generation(
                state, executor, config.budget, files.path,
                checkpoint_every=config.checkpoint_every, progress=progress,
                evaluated=partial(search_records.write_generation, recorded) if recording
                else None)
        summary = write_results(state, config, files, executor.workers, cfg.genome_size)
        context.log(f"generate: {state.evaluations} evaluations, {summary['successes']} "
                    f"successes, cvg(A_s) = {summary['cvg_success']:.4f}, "
                    f"{summary['evals_per_second']:.2f} evals/s")
        # What replay checks the archive and the successes against before trusting them.
        return {"summary": summary, "success_archive": str(files.success_archive),
                "success_archive_sha256": file_sha256(files.success_archive),
                "success_cells": int(len(success_elites(state.tracker.outcome)["fitness"])),
                "successes_sha256": file_sha256(files.successes),
                "successes": len(state.tracker.found),
                **({"recorded": search_records.listing(recorded)} if recording else {})}
