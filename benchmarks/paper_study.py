"""The paper's comparison study, reduced: 15 methods × seeds on one domain, a process per core.

Question: at a budget this machine affords, do the paper's findings hold (ME-scs first on
cvg(A_s) by a large margin; CMA-MAE and ME-rand next; NSMBS ≈ SERENE > NS; NS no better than
Random on cvg(A_o); ME-fit variants slightly better top-10 fitness than ME-scs variants)?

Runs ``python -m pipeline compare`` once per process, each with its share of the seeds and one
worker (on 2 cores, two 1-worker processes evaluate faster than one 2-worker process), all into
the same study folder, then writes the report over every method and seed with
``compare --report-only``. Methods run in ORDER, the paper's headline methods first, so a study
stopped early still answers the main questions. Everything resumes: rerun the same command.
Ctrl-C or SIGTERM stops every process after saving its last generation.

Usage: python -m benchmarks.paper_study [--robot kuka_allegro] [--object mug] [--budget 3000]
       [--seeds 0,1] [--processes 2] [--methods serene,ns,...] [--results DIR]
Output (then benchmarks/paper_findings.py's findings.md beside the report):
benchmarks/results/method_comparison/<robot>__<object>__budget<N>/report.md (and
report.json, plots, and every finished run's summary, metrics and manifest, so the study resumes
from a fresh clone); run folders and one log per process (compare_seed<k>.log) in
runs/compare/<robot>/<object>/budget<N>/.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

from benchmarks import paper_findings
from pipeline.cli import main as cli
from pipeline.qd.methods import method_key
from pipeline.util.errors import UserError
from pipeline.util.paths import REPO_ROOT

# ME-nov-scs and ME-nov-fit last: while a run holds fewer than λ = 100 successful elites they
# draw exactly ME-scs's parents (same seed, same fill), so at small budgets they repeat ME-scs.
ORDER = ("random", "me_scs", "cma_mae", "me_rand", "nsmbs", "serene", "ns", "me_fit",
         "cma_me", "me_nov", "cma_es", "nslc", "fit", "me_nov_scs", "me_nov_fit")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_allegro")
    parser.add_argument("--object", default="mug")
    parser.add_argument("--budget", type=int, default=3000)
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--processes", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--methods", default=",".join(ORDER),
                        help="comma-separated subset of the study's methods, run in ORDER "
                             "(default: all 15)")
    parser.add_argument("--results", type=Path, default=None,
                        help="where finished runs are kept and the report is written (default "
                             "benchmarks/results/method_comparison/<robot>__<object>__budget<N>)")
    args = parser.parse_args()
    try:
        methods = {method_key(m) for m in args.methods.split(",") if m}
    except UserError as error:
        parser.error(str(error))
    methods = [m for m in ORDER if m in methods]
    seeds = [s for s in args.seeds.split(",") if s]
    out = (Path("runs") / "compare" / args.robot / Path(args.object).stem
           / f"budget{args.budget}").resolve()
    out.mkdir(parents=True, exist_ok=True)
    # Finished runs are kept (and the report written) under version control: run folders
    # are scratch, and a study spans sessions.
    results = (args.results or REPO_ROOT / "benchmarks" / "results" / "method_comparison"
               / f"{args.robot}__{Path(args.object).stem}__budget{args.budget}").resolve()
    shares = [seeds[k::args.processes] for k in range(min(args.processes, len(seeds)))]
    common = ["--robot", args.robot, "--object", args.object, "--budget", str(args.budget),
              "--out", str(out), "--results", str(results)]
    children = []

    def stop(_signum, _frame) -> None:
        for child in children:
            child.send_signal(signal.SIGTERM)  # each saves its last generation, then exits

    signal.signal(signal.SIGTERM, stop)
    # Ctrl-C reaches the children from the terminal already; a second interrupt could land
    # while they save.
    signal.signal(signal.SIGINT, lambda _signum, _frame: None)
    with contextlib.ExitStack() as logs:
        for share in shares:
            log = logs.enter_context(open(out / f"compare_seed{'_'.join(share)}.log", "a"))
            children.append(subprocess.Popen(
                [sys.executable, "-m", "pipeline", "compare", *common, "--methods",
                 ",".join(methods), "--seeds", ",".join(share), "--workers", "1"],
                cwd=REPO_ROOT, stdout=log, stderr=subprocess.STDOUT))
        print(f"paper_study: {len(children)} processes, seeds {shares}; logs in {out}",
              flush=True)
        codes = [child.wait() for child in children]
    if any(codes):
        print(f"paper_study: exit codes {codes}; rerun the same command to resume",
              file=sys.stderr)
        return 1
    # Every method of the study, also after a --methods subset: the report is the study's.
    status = cli(["compare", *common, "--methods", ",".join(ORDER), "--seeds", ",".join(seeds),
                  "--report-only"])
    return status or paper_findings.main([str(results / "report.json")])


if __name__ == "__main__":
    sys.exit(main())
