"""Stage 2, difficulty: N_ed uniform random genomes → outcome and success ratios (Wilson 95 %)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.core import compat
from pipeline.core.chunks import evaluate_in_chunks
from pipeline.core.executors import EvaluateTask
from pipeline.core.protocols import (
    check_count,
    check_precision,
    check_seed,
    closing_settings,
    fidelity_settings,
)
from pipeline.core.resume import Progress
from pipeline.core.rundir import RunDir
from pipeline.core.runner import config_hash, upstream_sha256
from pipeline.core.stage import Execution, Stage, StageContext
from pipeline.objects.ingestion import ingested_object
from pipeline.qd.results import Batch
from pipeline.sim.evaluation import EVALUATION_VERSION
from pipeline.sim.fidelity import FULL, Fidelity
from pipeline.sim.robot_check import robot_identity
from pipeline.sim.robot_config import load_robot_config
from pipeline.stages.arguments import (
    add_executor_arguments,
    add_protocol_arguments,
    execution,
    protocol_closing,
    protocol_fidelity,
    protocol_option,
)
from pipeline.util.atomic import write_json
from pipeline.util.stats import wilson_interval, within

BATCH = 100  #: genomes between two saves of the partial counts
MIN_GENOMES = 200  #: evaluated before --ed-precision may stop the stage


@dataclass(frozen=True)
class DifficultyConfig:
    robot: str
    object: str
    n_ed: int = 1000
    seed: int = 0
    execution: Execution = Execution()
    fidelity: Fidelity = FULL  #: of the evaluations (the protocol's)
    closing: str = "touch"  #: what closes the hand (the protocol's)
    #: stop once η_o's 95 % interval is at most ± this (after MIN_GENOMES); None: all n_ed
    precision: float | None = None


class Difficulty(Stage):
    name = "difficulty"
    help = "estimate the domain's outcome and success ratios from uniform random genomes"
    requires = ("ingest",)

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        group = parser.add_argument_group("difficulty")
        group.add_argument("--n-ed", type=int, default=DifficultyConfig.n_ed,
                           help="random genomes to evaluate (default %(default)s; the paper: "
                                "400k)")
        group.add_argument("--seed", type=int, default=DifficultyConfig.seed,
                           help="random seed (default %(default)s)")
        group.add_argument("--ed-precision", type=float, default=None, metavar="H",
                           help=f"stop once η_o's 95 %% interval is within ±H (every {BATCH} "
                                f"genomes, after {MIN_GENOMES}); 0: all of --n-ed. Default: "
                                f"the protocol's (fast 0.03, paper all)")
        add_protocol_arguments(parser)
        add_executor_arguments(parser)

    def configure(self, args: argparse.Namespace) -> DifficultyConfig:
        precision = check_precision(protocol_option(args, "ed_precision"))
        return DifficultyConfig(args.robot, args.object, check_count("--n-ed", args.n_ed),
                                check_seed(args.seed), execution(args), protocol_fidelity(args),
                                protocol_closing(args), precision)

    def settings(self, config: DifficultyConfig, run: RunDir) -> dict:
        return {"robot": config.robot, "object": config.object, "n_ed": config.n_ed,
                "seed": config.seed, "evaluation_version": EVALUATION_VERSION,
                **fidelity_settings(config.fidelity), **closing_settings(config.closing),
                # absent for all of n_ed: runs made before the option keep their hashes
                **({} if config.precision is None else {"ed_precision": config.precision}),
                **robot_identity(config.robot)}

    def normalize(self, settings: dict) -> dict:
        return compat.evaluation_settings(settings)

    def outputs(self, config: DifficultyConfig, run: RunDir) -> list[Path]:
        return [run.difficulty.result]

    def _progress(self, config: DifficultyConfig, context: StageContext) -> Progress:
        # The upstream hash too: a partial count made on another object must not be resumed.
        upstream = upstream_sha256(context.run, self.requires, context.stages)
        digest = config_hash({**self.settings(config, context.run), "upstream": upstream})
        return Progress(context.run.difficulty.partial, digest)

    def run(self, config: DifficultyConfig, context: StageContext) -> dict:
        cfg, run = load_robot_config(config.robot), context.run
        manifest = ingested_object(run.ingest.object)
        genomes = np.random.default_rng(config.seed).uniform(-1, 1,
                                                             (config.n_ed, cfg.genome_size))
        progress = self._progress(config, context)
        counts = None if context.forced(self.name) else progress.load(context.log)
        if counts is not None:
            context.log(f"difficulty: resuming at {counts['done']}/{config.n_ed} genomes")
        counts = counts or {"done": 0, "touched": 0, "successes": 0, "invalid": 0}

        def count(chunk, results) -> dict:
            batch = Batch.from_results(chunk, results)
            counts["done"] += len(batch)
            counts["touched"] += int(batch.eligible.sum())
            counts["successes"] += int(batch.success.sum())
            counts["invalid"] += int(batch.invalid.sum())
            progress.save(counts)
            return {"eta_o": f"{counts['touched'] / counts['done']:.3f}",
                    "successes": counts["successes"]}

        def precise() -> bool:
            return (config.precision is not None and counts["done"] >= MIN_GENOMES
                    and within(counts["touched"], counts["done"], config.precision))

        # Chunks go out in order, so where it stops does not depend on the executor.
        evaluate_in_chunks(config.execution, EvaluateTask(config.robot, manifest,
                                                          config.fidelity, config.closing),
                           genomes, done=counts["done"], size=BATCH, after=count,
                           desc="difficulty", until=precise)
        result = _ratios(config, manifest["name"], counts)
        write_json(run.difficulty.result, result)
        progress.clear()
        context.log(f"difficulty: η_o = {result['eta_o']:.3f}, η_s = {result['eta_s']:.4f} "
                    f"({counts['successes']} successes in {result['n_ed']})")
        return {"difficulty": str(run.difficulty.result), **result}


def _ratios(config: DifficultyConfig, object_name: str, counts: dict) -> dict:
    n = counts["done"]
    return {"robot": config.robot, "object": object_name, "n_ed": n,
            "n_ed_asked": config.n_ed, "ed_precision": config.precision,
            "touched": counts["touched"], "successes": counts["successes"],
            "invalid": counts["invalid"],
            "eta_o": counts["touched"] / n, "eta_o_ci95": wilson_interval(counts["touched"], n),
            "eta_s": counts["successes"] / n,
            "eta_s_ci95": wilson_interval(counts["successes"], n), "seed": config.seed}
