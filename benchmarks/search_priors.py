"""Does search find more validated, diverse grasps per evaluation with an object-aware prior,
seeding from another object's run, or a smaller σ for children of successes? (issue 16, item 4)

Question: at a fixed small budget of ME-scs evaluations, how do the paper's uniform genomes
(``--prior uniform``) compare with the object prior (``--prior object``, approaches to the
object's surface, ``pipeline/seeding/priors.py``), with the object prior plus
``--success-sigma``, with
``--fill fresh``, and with ``--init-from`` (the initial population opened with another
object's successes, QDGset-style)? Per configuration: η_o (touch share), η_s (success share),
successes, distinct success cells, evaluations to the first success, and per origin of the
genomes (initial population, fresh, child of a successful parent, child of a failed one) how
many succeeded and how many *new* success cells they found.

It runs the library's ask → evaluate → tell loop itself (``make_method`` with the seeding
generate would build, serial executor: one process), so it can tell each child's parent.
Configurations run in order; each finished one is one JSON line of ``results.jsonl`` (and its
successes a genome table, which later configurations can ``--init-from``): rerunning the
command skips the finished ones.

Usage: QDGRASP_ASSETS=../shared/assets python -m benchmarks.search_priors
       [--budget 400] [--only NAME,...] [--table]
Output: benchmarks/results/search_priors/results.jsonl, <config>__successes.csv; --table
        prints the markdown table of results.jsonl.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from pipeline.core.executors import EvaluateTask, make_executor
from pipeline.objects.assets import ingest_object
from pipeline.qd.archives import grid_archive, success_elites
from pipeline.qd.methods import MethodParams, make_method
from pipeline.qd.metrics import Tracker
from pipeline.qd.results import Batch
from pipeline.seeding.genome_tables import read_init_from, successes_csv
from pipeline.seeding.options import make_seeding
from pipeline.sim.robot_config import load_robot_config
from pipeline.util.atomic import write_text
from pipeline.util.paths import REPO_ROOT

OUT = REPO_ROOT / "benchmarks" / "results" / "search_priors"
DRILL, MUG = ("kuka_wsg50", "power_drill"), ("kuka_wsg50", "mug")
A_MUG, A_DRILL = ("kuka_allegro", "mug"), ("kuka_allegro", "power_drill")
#: (name, (robot, object), generate options); in the order they run: the uniform/object pair
#: of each domain first, then the variants
CONFIGS = [
    ("object", DRILL, {"prior": "object"}),
    ("uniform", DRILL, {}),
    ("object", MUG, {"prior": "object"}),
    ("uniform", MUG, {}),
    ("object", A_MUG, {"prior": "object"}),
    ("uniform", A_MUG, {}),
    ("object", A_DRILL, {"prior": "object"}),
    ("uniform", A_DRILL, {}),
    ("object_ssigma0.1", DRILL, {"prior": "object", "success_sigma": 0.1}),
    ("init_from_drill", MUG, {"init_from": "kuka_wsg50__power_drill__object"}),
    ("object_fill_fresh", DRILL, {"prior": "object", "fill": "fresh"}),
    ("object_fresh_ssigma0.1", DRILL, {"prior": "object", "fill": "fresh",
                                       "success_sigma": 0.1}),
    ("object_fresh_ssigma0.1", MUG, {"prior": "object", "fill": "fresh", "success_sigma": 0.1}),
]
ORIGINS = ("initial", "fresh", "child_of_success", "child_of_failure")


def _key(name: str, domain: tuple[str, str]) -> str:
    return f"{domain[0]}__{domain[1]}__{name}"


def _origins(method, genomes: np.ndarray, first: bool) -> list[str]:
    """Where each asked genome came from (ME emitters tell their parents' archive rows)."""
    emitter = getattr(method, "emitter", None)
    if first or emitter is None or emitter.last_parents is None:
        return ["initial" if first else "fresh"] * len(genomes)
    success = method.archive.data("success")[emitter.last_parents]
    kinds = ["child_of_success" if s else "child_of_failure" for s in success]
    return kinds + ["fresh"] * (len(genomes) - len(kinds))


def _count(stats: dict, origins: list[str], batch: Batch, tracker: Tracker) -> None:
    """Add the batch to the per-origin counts; a success cell is new when A_s lacked it before
    this batch (and no earlier genome of the batch filled it)."""
    known = set(success_elites(tracker.outcome)["index"].tolist())
    cells = np.full(len(batch), -1)
    if batch.success.any():
        cells[batch.success] = tracker.outcome.index_of(batch.descriptors[batch.success])
    for i, origin in enumerate(origins):
        row = stats[origin]
        row["n"] += 1
        row["touched"] += int(batch.eligible[i])
        row["successes"] += int(batch.success[i])
        if batch.success[i] and cells[i] not in known:
            row["new_success_cells"] += 1
            known.add(int(cells[i]))


def run_config(name: str, domain: tuple[str, str], options: dict, budget: int) -> dict:
    robot, obj = domain
    cfg = load_robot_config(robot)
    manifest = ingest_object(obj, robot=cfg, log=lambda *a: None)
    params = MethodParams(success_sigma=options.get("success_sigma"),
                          fill=options.get("fill", "elites"))
    init_from = options.get("init_from")
    seeds = None if init_from is None else read_init_from(
        OUT / f"{init_from}__successes.csv", robot, cfg.genome_size)
    seeding = make_seeding(options.get("prior", "uniform"), seeds, cfg, manifest,
                           params.initial_population, 0, log=lambda *a: None)
    method = make_method("me_scs", cfg, 0, params, seeding)
    tracker = Tracker(grid_archive(cfg, seed=0))
    stats = {o: {"n": 0, "touched": 0, "successes": 0, "new_success_cells": 0}
             for o in ORIGINS}
    started, first = time.perf_counter(), True
    with make_executor("serial", EvaluateTask(robot, manifest), 1) as executor:
        while tracker.evaluations < budget:
            genomes = method.ask()[: budget - tracker.evaluations]
            origins = _origins(method, genomes, first)[: len(genomes)]
            batch = Batch.from_results(genomes, executor.map(genomes))
            _count(stats, origins, batch, tracker)
            method.tell(batch)
            tracker.add(batch)
            first = False
    wall = time.perf_counter() - started
    write_text(OUT / f"{_key(name, domain)}__successes.csv",
               successes_csv(tracker, cfg.genome_size))
    row = tracker.row()
    return {"config": name, "robot": robot, "object": obj, "options": options,
            "method": "me_scs", "seed": 0, "budget": budget,
            "eta_o": row["outcome_ratio"], "eta_s": row["success_ratio"],
            "successes": row["successes"],
            "success_cells": len(success_elites(tracker.outcome)["index"]),
            "outcome_cells": len(tracker.outcome), "first_success_at": row["first_success_at"],
            "invalid": row["invalid"], "by_origin": stats,
            "init_from_genomes": None if seeds is None else len(seeds.genomes),
            "wall_seconds": round(wall, 1), "seconds_per_eval": round(wall / budget, 3)}


def table(rows: list[dict]) -> str:
    lines = ["| domain | config | η_o | η_s | successes | success cells | first success | "
             "children of successes: succ./n (new cells) | s/eval |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        child = r["by_origin"]["child_of_success"]
        lines.append(
            f"| {r['robot']}/{r['object']} | {r['config']} | {r['eta_o']:.3f} | "
            f"{r['eta_s']:.4f} | {r['successes']} | {r['success_cells']} | "
            f"{r['first_success_at'] or '—'} | {child['successes']}/{child['n']} "
            f"({child['new_success_cells']}) | {r['seconds_per_eval']} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=400)
    parser.add_argument("--only", default=None, help="comma-separated config keys to run")
    parser.add_argument("--table", action="store_true", help="print the table and stop")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    results = OUT / "results.jsonl"
    done = [json.loads(line) for line in results.read_text().splitlines()] \
        if results.exists() else []
    if not args.table:
        finished = {_key(r["config"], (r["robot"], r["object"])) for r in done}
        wanted = None if args.only is None else set(args.only.split(","))
        for name, domain, options in CONFIGS:
            key = _key(name, domain)
            if key in finished or (wanted is not None and key not in wanted):
                continue
            print(f"{key}: running {args.budget} evaluations", flush=True)
            row = run_config(name, domain, options, args.budget)
            with Path(results).open("a") as f:
                f.write(json.dumps(row) + "\n")
            done.append(row)
            print(json.dumps(row), flush=True)
    print(table(done))


if __name__ == "__main__":
    main()
