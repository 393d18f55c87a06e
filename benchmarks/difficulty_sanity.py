"""Random-sampling sanity check of the ten grasping domains (paper §5.1, not a test).

Question: do our domains have the paper's difficulty? N uniform random genomes per domain give
the outcome ratio η_o = touched/N and success ratio η_s = successes/N. The paper found η_o
31-54 % for kuka_allegro, 9-19 % for kuka_wsg50, and η_s at most ≈ 0.06 %.

Usage: python -m benchmarks.difficulty_sanity [--n 2000] [--workers 2]
       [--out benchmarks/results/difficulty_sanity] [--robots R1,R2] [--objects O1,...]
Resumable: every evaluation is appended to <out>/<robot>__<object>.jsonl; a rerun skips what is
there. Prints one JSON object per domain, then a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
from pathlib import Path

import numpy as np

from pipeline.util.stats import wilson_interval

PAPER_OBJECTS = ("power_drill", "chips_can", "cracker_box", "mug", "bowl")


def genomes(robot: str, n: int, seed: int) -> np.ndarray:
    from pipeline.sim.robot_config import load_robot_config

    size = load_robot_config(robot).genome_size
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, size))


def run_domain(job: tuple[str, str, int, int, str, str]) -> str:
    robot, obj, n, seed, out, schedule = job
    from pipeline.objects.assets import asset_from_manifest, ingest_object
    from pipeline.sim.evaluation import evaluate
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    path = Path(out) / f"{robot}__{obj}.jsonl"
    done = _load_rows(path)
    if len(done) >= n:
        return str(path)
    cfg = load_robot_config(robot)
    world = World(cfg, asset_from_manifest(ingest_object(obj, robot=cfg, log=lambda *a: None)))
    batch = genomes(robot, n, seed)
    with open(path, "a") as handle:
        for i in (i for i in range(n) if i not in done):
            result = evaluate(world, batch[i], schedule=schedule)
            row = {"i": i, "touched": result.touched and result.valid, "success": result.success,
                   "invalid": result.invalid_reason, "fitness": result.fitness,
                   "touched_any": result.touched, "sim_steps": result.sim_steps}
            handle.write(json.dumps(row) + "\n")
            handle.flush()
            if i % 100 == 0:
                print(f"{robot}/{obj}: {i}/{n}", file=sys.stderr, flush=True)
    world.close()
    return str(path)


def _load_rows(path: Path) -> dict[int, dict]:
    """Rows by genome index; a cut last line (killed run) or a repeated index is ignored."""
    rows: dict[int, dict] = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            rows.setdefault(row["i"], row)
    return rows


def summarise(path: Path, n: int) -> dict:
    rows = [row for i, row in sorted(_load_rows(path).items()) if i < n]
    n = len(rows)
    touched = sum(r["touched"] for r in rows)
    successes = sum(r["success"] for r in rows)
    invalid: dict[str, int] = {}
    for r in rows:
        if r["invalid"]:
            key = r["invalid"].split(" at ")[0]
            invalid[key] = invalid.get(key, 0) + 1
    robot, obj = path.stem.split("__")
    return {"robot": robot, "object": obj, "n": n, "touched": touched, "successes": successes,
            "eta_o": touched / n, "eta_o_ci95": wilson_interval(touched, n),
            "eta_s": successes / n, "eta_s_ci95": wilson_interval(successes, n), "invalid": invalid}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=2000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/difficulty_sanity"))
    parser.add_argument("--robots", default="kuka_wsg50,kuka_allegro")
    parser.add_argument("--objects", default=",".join(PAPER_OBJECTS))
    parser.add_argument("--schedule", choices=("interpolate", "piecewise"), default="interpolate",
                        help="waypoint schedule (use another --out for each)")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"seed": args.seed, "schedule": args.schedule}
    meta_path = args.out / "meta.json"
    if meta_path.exists() and json.loads(meta_path.read_text()) != meta:
        sys.exit(f"error: {args.out} holds a study with {meta_path.read_text().strip()}; "
                 f"use another --out")
    meta_path.write_text(json.dumps(meta))
    jobs = [(r, o, args.n, args.seed, str(args.out), args.schedule) for r in args.robots.split(",")
            for o in args.objects.split(",")]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        paths = pool.map(run_domain, jobs, chunksize=1)
    summaries = [summarise(Path(p), args.n) for p in paths]
    for s in summaries:
        print(json.dumps(s))
    print("\n| robot | object | N | η_o | 95 % CI | η_s | 95 % CI | invalid |")
    print("|---|---|---|---|---|---|---|---|")
    for s in summaries:
        lo, hi = s["eta_o_ci95"]
        slo, shi = s["eta_s_ci95"]
        print(f"| {s['robot']} | {s['object']} | {s['n']} | {s['eta_o']:.1%} | "
              f"{lo:.1%}–{hi:.1%} | {s['eta_s']:.3%} | {slo:.3%}–{shi:.3%} | "
              f"{sum(s['invalid'].values())} |")


if __name__ == "__main__":
    main()
