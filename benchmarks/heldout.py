"""Does the default path's yield carry to objects nothing was tuned on? (issue 31)

Question: per catalogue object, what does ``python -m pipeline dataset`` ship at one budget:
search successes, validated grasps, distinct success cells, mean robustness and validated grasps
per CPU-hour (the command's and its workers' CPU time), with the median and the worst object?
Objects are listed in two sets: ``TUNING`` (looked at while the prior, the closing rule and
their settings were chosen) and ``HELDOUT`` (used only here, to measure). An object the robot's
hand cannot hold is refused by the command before any search (exit 2, one line): it is listed
apart with that line, never counted in the median.

Each object runs the real command in its own run folder (``runs/heldout/…``), one after the
other, with the configuration's flags (``--config NAME="FLAGS"``; ``default``: none, the
product's defaults). A rerun resumes: finished and refused objects are not run again; an
unfinished one, or one whose command failed (an object ingest could not settle, say), starts
over (its CPU time must be the whole run's).

Usage: python -m benchmarks.heldout [--robot kuka_wsg50] [--set heldout|tuning|all]
           [--objects a,b,…] [--budget 1500] [--n-ed 200] [--workers 2]
           [--config NAME="FLAGS"] [--table]
Output: benchmarks/results/heldout/<robot>__<config>__budget<N>.json (one row per object, the
        summary with the median and the worst), then a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import time

import numpy as np

from benchmarks.dataset_cost import cost
from benchmarks.throughput import _cpu_seconds
from pipeline.util.atomic import write_json
from pipeline.util.errors import NOTHING_SEARCHED
from pipeline.util.paths import REPO_ROOT
from pipeline.util.provenance import code_version

#: looked at while choosing the grasp prior and the waypoint closing (issue 31's diagnosis):
#: flat fruit, flat tool, small box, tall bottle, the paper's drill; and the foam brick, first
#: held out, then used to choose the prior's hull-cover filter (1 cm, for its holes)
TUNING = ("banana", "hammer", "rubiks_cube", "mustard_bottle", "power_drill", "foam_brick")
#: never looked at before this benchmark: flat, long, round, small, boxy, with handles
#: (in this order: the first few already span the classes)
HELDOUT = ("knife", "tuna_fish_can", "apple", "pudding_box", "large_marker", "tomato_soup_can",
           "sponge", "scissors", "medium_clamp", "lemon", "bleach_cleanser", "windex_bottle")
OUT = REPO_ROOT / "benchmarks" / "results" / "heldout"
WORK = REPO_ROOT / "runs" / "heldout"
REFUSED = 2  #: the command's exit code for a refusal (one ``error:`` line)
#: what ingest's refusal to search says; every other exit 2 (an object that fails ingestion,
#: say) is a failure of the product, not a hand that cannot hold
REFUSAL_TEXT = NOTHING_SEARCHED


def object_set(obj: str) -> str:
    """Which list ``obj`` is in: ``tuning``, ``heldout``, or ``other`` (a paper object such as
    the mug, run beside them to check it does not get worse, in neither median)."""
    return "tuning" if obj in TUNING else "heldout" if obj in HELDOUT else "other"


def run_object(obj: str, flags: list[str], args: argparse.Namespace) -> dict:
    """``dataset`` on one object: what it shipped and what it cost, or why it refused."""
    folder = WORK / f"{args.robot}__{args.config_name}__budget{args.budget}" / obj
    # A run cut short earlier would resume from its checkpoints and count only the CPU time
    # of its end: start the object over.
    shutil.rmtree(folder, ignore_errors=True)
    command = [sys.executable, "-m", "pipeline", "dataset", "--robot", args.robot,
               "--object", obj, "--budget", str(args.budget), "--n-ed", str(args.n_ed),
               "--workers", str(args.workers), "--run-dir", str(folder / "run"),
               "--dataset-dir", str(folder / "dataset"), *flags]
    print("+ " + shlex.join(command), file=sys.stderr, flush=True)
    cpu0, wall0 = _cpu_seconds(), time.perf_counter()
    done = subprocess.run(command, stderr=subprocess.PIPE, text=True)
    cpu, wall = _cpu_seconds() - cpu0, time.perf_counter() - wall0
    sys.stderr.write(done.stderr[-2000:])
    row = {"object": obj, "set": object_set(obj),
           "command": shlex.join(command), "code_version": code_version(),
           "cpu_seconds": cpu, "wall_seconds": wall}
    if done.returncode != 0:
        lines = [x for x in done.stderr.splitlines() if x.startswith("error:")]
        reason = lines[-1] if lines else "\n".join(done.stderr.strip().splitlines()[-1:])
        return {**row, "exit": done.returncode,
                "refused": done.returncode == REFUSED and REFUSAL_TEXT in reason,
                "reason": reason}
    generate = json.loads((folder / "run" / "generate" / "manifest.json").read_text())
    replay = json.loads((folder / "run" / "replay" / "manifest.json").read_text())["outputs"]
    grasps = cost(folder / "run")["validated_grasps"]
    return {**row, "exit": 0, "refused": False, "settings": generate["config"],
            "search_successes": generate["outputs"]["summary"]["successes"],
            "validated_grasps": grasps, "success_cells": replay.get("cells"),
            "mean_robustness": replay.get("mean_robustness"),
            "grasps_per_cpu_hour": grasps / (cpu / 3600.0) if cpu > 0 else None}


def summary(rows: list[dict]) -> dict:
    """Median and worst grasps per CPU-hour, per set, over the objects that were searched."""
    out = {}
    for name in ("tuning", "heldout"):
        ran = [r for r in rows if r["set"] == name and not r.get("refused") and r["exit"] == 0]
        rates = [r["grasps_per_cpu_hour"] for r in ran]
        worst = min(ran, key=lambda r: r["grasps_per_cpu_hour"]) if ran else None
        out[name] = {"objects": len(ran),
                     "median_grasps_per_cpu_hour": float(np.median(rates)) if rates else None,
                     "worst": None if worst is None else
                     {"object": worst["object"], "grasps_per_cpu_hour":
                      worst["grasps_per_cpu_hour"]},
                     "refused": [r["object"] for r in rows if r["set"] == name
                                 and r.get("refused")],
                     "failed": [r["object"] for r in rows if r["set"] == name
                                and r["exit"] != 0 and not r.get("refused")]}
    return out


def table(rows: list[dict]) -> str:
    lines = ["| set | object | search successes | validated grasps | cells | robustness | "
             "CPU-s | grasps / CPU-h |", "|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["set"], r["object"])):
        if r["exit"] != 0:
            what = "refused" if r.get("refused") else f"failed (exit {r['exit']})"
            lines.append(f"| {r['set']} | {r['object']} | {what}: {r['reason']} |||||")
            continue
        lines.append(f"| {r['set']} | {r['object']} | {r['search_successes']} | "
                     f"{r['validated_grasps']} | {r['success_cells']} | "
                     f"{(r['mean_robustness'] or 0):.2f} | {r['cpu_seconds']:.0f} | "
                     f"{r['grasps_per_cpu_hour']:.0f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_wsg50")
    parser.add_argument("--set", choices=("heldout", "tuning", "all"), default="heldout")
    parser.add_argument("--objects", default=None, help="comma-separated (default: the set)")
    parser.add_argument("--budget", type=int, default=1500)
    parser.add_argument("--n-ed", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--config", default="default", metavar='NAME[="FLAGS"]',
                        help="a name for the configuration and its dataset flags")
    parser.add_argument("--table", action="store_true", help="print the table and stop")
    args = parser.parse_args()
    args.config_name, _, flags = args.config.partition("=")
    chosen = {"heldout": HELDOUT, "tuning": TUNING, "all": TUNING + HELDOUT}[args.set]
    objects = args.objects.split(",") if args.objects else list(chosen)
    path = OUT / f"{args.robot}__{args.config_name}__budget{args.budget}.json"
    done = json.loads(path.read_text()) if path.exists() else {"rows": []}
    rows = {r["object"]: r for r in done["rows"]}
    for r in rows.values():  # rows written before refusals and failures were told apart
        if r["exit"] != 0:
            r["refused"] = r["exit"] == REFUSED and REFUSAL_TEXT in str(r["reason"])
    for obj in [] if args.table else objects:
        # A failure is the product's, and may be fixed since: run it again at a newer commit
        # (at the same one it would only fail again).
        if obj not in rows or (rows[obj]["exit"] != 0 and not rows[obj]["refused"]
                               and rows[obj].get("code_version") != code_version()):
            rows[obj] = run_object(obj, shlex.split(flags), args)
            write_json(path, {"robot": args.robot, "config": args.config_name, "flags": flags,
                              "budget": args.budget, "n_ed": args.n_ed,
                              "workers": args.workers, "machine_cores": os.cpu_count(),
                              "tuning_objects": list(TUNING), "heldout_objects": list(HELDOUT),
                              "rows": list(rows.values()),
                              "summary": summary(list(rows.values()))})
    print(json.dumps(summary(list(rows.values()))))
    print(table(list(rows.values())))


if __name__ == "__main__":
    main()
