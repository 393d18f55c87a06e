"""Stage 2, difficulty: N_ed uniform random genomes → outcome and success ratios (Wilson 95 %)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pipeline.atomic import write_json
from pipeline.errors import UserError
from pipeline.executors import EvaluateTask, make_executor
from pipeline.qd.results import Batch
from pipeline.runner import upstream_sha256
from pipeline.sim.robot_config import load_robot_config
from pipeline.stats import wilson_interval
from stages.common import add_executor_arguments, ingested_object

NAME = "difficulty"
HELP = "estimate the domain's outcome and success ratios from uniform random genomes"
REQUIRES = ("ingest",)
OUTPUT = "difficulty.json"
PARTIAL = "difficulty.partial.json"
BATCH = 100


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("difficulty")
    group.add_argument("--n-ed", type=int, default=1000,
                       help="random genomes to evaluate (default %(default)s; the paper: 400k)")
    group.add_argument("--seed", type=int, default=0, help="random seed (default %(default)s)")
    add_executor_arguments(parser)


def config(args: argparse.Namespace) -> dict:
    """The stage's settings; raises UserError for bad ones (checked before any stage runs)."""
    if args.n_ed <= 0:
        raise UserError(f"--n-ed must be positive, got {args.n_ed}")
    return {"robot": args.robot, "object": args.object, "n_ed": args.n_ed, "seed": args.seed}


def outputs(args: argparse.Namespace, folder: Path) -> list[Path]:
    return [folder / OUTPUT]


def run(args: argparse.Namespace, folder: Path, log) -> dict:
    cfg = load_robot_config(args.robot)
    manifest = ingested_object(folder)
    genomes = np.random.default_rng(args.seed).uniform(-1, 1, (args.n_ed, cfg.genome_size))
    partial_path = folder / PARTIAL
    # The upstream hash too: a partial count made on another object must not be resumed.
    upstream = upstream_sha256(folder.parent, REQUIRES)
    counts = {"done": 0, "touched": 0, "successes": 0, "invalid": 0,
              "config": {**config(args), "upstream": upstream}}
    if partial_path.exists() and not getattr(args, "force", False):
        saved = json.loads(partial_path.read_text())
        then = dict(saved.get("config", {}))
        # A partial written before the upstream hash was recorded resumes as before.
        if {**then, "upstream": then.get("upstream", upstream)} == counts["config"]:
            counts = {**saved, "config": counts["config"]}  # resume after an interruption
            log(f"difficulty: resuming at {counts['done']}/{args.n_ed} genomes")
        else:
            log("difficulty: the partial count is of another config or object; starting over")
    executor = make_executor(args.executor, EvaluateTask(args.robot, manifest), args.workers,
                             args.scheduler)
    try:
        with tqdm(total=args.n_ed, initial=counts["done"], unit="eval", desc="difficulty",
                  dynamic_ncols=True) as bar:
            while counts["done"] < args.n_ed:
                chunk = genomes[counts["done"]: counts["done"] + BATCH]
                batch = Batch.from_results(chunk, executor.map(chunk))
                counts["done"] += len(batch)
                counts["touched"] += int(batch.eligible.sum())
                counts["successes"] += int(batch.success.sum())
                counts["invalid"] += int(batch.invalid.sum())
                write_json(partial_path, counts)
                bar.update(len(batch))
                bar.set_postfix(eta_o=f"{counts['touched'] / counts['done']:.3f}",
                                successes=counts["successes"])
    finally:
        executor.close()
    n = counts["done"]
    result = {"robot": args.robot, "object": manifest["name"], "n_ed": n,
              "touched": counts["touched"], "successes": counts["successes"],
              "invalid": counts["invalid"],
              "eta_o": counts["touched"] / n, "eta_o_ci95": wilson_interval(counts["touched"], n),
              "eta_s": counts["successes"] / n,
              "eta_s_ci95": wilson_interval(counts["successes"], n), "seed": args.seed}
    write_json(folder / OUTPUT, result)
    partial_path.unlink(missing_ok=True)
    log(f"difficulty: η_o = {result['eta_o']:.3f}, η_s = {result['eta_s']:.4f} "
        f"({counts['successes']} successes in {n})")
    return {"difficulty": str(folder / OUTPUT), **result}
