"""ME-scs vs ME-rand vs Random on one domain (issue: reproduce the paper's ordering).

Question: does success-first parent selection beat uniform selection and random sampling on
cvg(A_s), successes and success ratio, as the paper reports (ME-scs ≫ ME-rand > Random; ME-scs
reaching η_s ≈ 3.7 % on kuka_allegro)? Each method runs through the generate stage in its own
run directory, so an interrupted study resumes where it stopped.

Usage: python benchmarks/method_comparison.py --robot kuka_allegro --object mug --budget 10000
       [--methods me_scs,me_rand,random] [--seed 0] [--workers 2] [--out runs/comparison]
Output: one JSON object per method (the run's summary.json), then a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_allegro")
    parser.add_argument("--object", default="mug")
    parser.add_argument("--budget", type=int, default=10000)
    parser.add_argument("--methods", default="me_scs,me_rand,random")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("runs/comparison"))
    args = parser.parse_args()
    summaries = []
    for method in args.methods.split(","):
        run_dir = args.out / f"{args.robot}__{args.object}__{method}__seed{args.seed}"
        subprocess.run([sys.executable, "-m", "pipeline", "generate", "--robot", args.robot,
                        "--object", args.object, "--method", method, "--budget",
                        str(args.budget), "--seed", str(args.seed), "--workers",
                        str(args.workers), "--run-dir", str(run_dir)], check=True)
        summary = json.loads((run_dir / "generate" / "summary.json").read_text())
        summaries.append(summary)
        print(json.dumps(summary), flush=True)
    print(f"\n{args.robot} / {args.object}, {args.budget} evaluations, seed {args.seed}\n")
    print("| method | cvg(A_s) | cells | successes | η_s | cvg(A_o) | η_o | first success | "
          "top-10 mean | evals/s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for s in summaries:
        print(f"| {s['method']} | {s['cvg_success']:.4f} | {round(s['cvg_success'] * 15000)} | "
              f"{s['successes']} | {s['success_ratio']:.2%} | {s['cvg_outcome']:.4f} | "
              f"{s['outcome_ratio']:.1%} | {s['first_success_at']} | {s['top10_mean']:.3f} | "
              f"{s['evals_per_second']:.2f} |")


if __name__ == "__main__":
    main()
