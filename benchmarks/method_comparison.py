"""ME-scs vs ME-rand vs Random on one domain, one seed (the paper's headline ordering).

Question: does success-first parent selection beat uniform selection and random sampling on
cvg(A_s), successes and success ratio, as the paper reports (ME-scs ≫ ME-rand > Random; ME-scs
reaching η_s ≈ 3.7 % on kuka_allegro)? This is ``python -m pipeline compare`` restricted to the
three methods: one resumable run directory per method, then report.md / report.json / plots.

Usage: python -m benchmarks.method_comparison --robot kuka_allegro --object mug --budget 10000
       [--methods me_scs,me_rand,random] [--seed 0] [--workers 2] [--out DIR]
Output: the study folder (default runs/compare/<robot>/<object>/budget<N>) with report.md.
"""

from __future__ import annotations

import argparse
import sys

from pipeline.cli import main as cli


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_allegro")
    parser.add_argument("--object", default="mug")
    parser.add_argument("--budget", type=int, default=10000)
    parser.add_argument("--methods", default="me_scs,me_rand,random")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    flags = ["compare", "--robot", args.robot, "--object", args.object, "--methods",
             args.methods, "--budget", str(args.budget), "--seeds", str(args.seed),
             "--workers", str(args.workers)]
    return cli(flags + (["--out", args.out] if args.out else []))


if __name__ == "__main__":
    sys.exit(main())
