"""The paper's findings, checked against a comparison study's report.

Question: which of the paper's five findings (§5) does our reduced study reproduce, on the
medians over seeds? The verdicts compare medians only; with few seeds per method none of
them is significant (report.md gives the Mann–Whitney p-values), so read them as the
direction of the effect, not as evidence.

Usage: python benchmarks/paper_findings.py [REPORT_JSON]
       (default: benchmarks/results/method_comparison/kuka_allegro__mug__budget3000/report.json)
Output: findings.md beside the report, also printed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pipeline.atomic import write_text
from pipeline.paths import REPO_ROOT

DEFAULT_REPORT = (REPO_ROOT / "benchmarks" / "results" / "method_comparison"
                  / "kuka_allegro__mug__budget3000" / "report.json")
NOT_YET = "not measured yet"


def _rank(values: dict[str, float], method: str) -> str:
    """1 + the number of methods strictly ahead; 'a–b' when tied with others."""
    ahead = sum(v > values[method] for v in values.values())
    tied = sum(v == values[method] for v in values.values()) - 1
    return f"{ahead + 1}" if not tied else f"{ahead + 1}–{ahead + 1 + tied}"


def _verdict(holds: bool, tie: bool = False) -> str:
    return "tie" if tie else ("agrees" if holds else "disagrees")


def findings(report: dict) -> list[tuple[str, str, str]]:
    """(finding, our numbers, verdict) for each of the paper's findings."""
    rows = {r["method"]: r for r in report["summary"] if r.get("cvg_success_median") is not None}
    cvg = {m: r["cvg_success_median"] for m, r in rows.items()}
    out = []

    def have(*methods: str) -> bool:
        return all(m in rows for m in methods)

    claim = "ME-scs first on cvg(A_s) by a large margin"
    if have("me_scs") and len(rows) > 1:
        runner_up = max((v, m) for m, v in cvg.items() if m != "me_scs")
        margin = cvg["me_scs"] / runner_up[0] if runner_up[0] else float("inf")
        out.append((claim, f"ME-scs {cvg['me_scs']:.5f}, rank {_rank(cvg, 'me_scs')} of "
                           f"{len(cvg)}; next {runner_up[1]} {runner_up[0]:.5f} "
                           f"(×{margin:.1f})",
                    _verdict(cvg["me_scs"] > runner_up[0], cvg["me_scs"] == runner_up[0])))
    else:
        out.append((claim, "", NOT_YET))

    claim = "CMA-MAE and ME-rand next (ranks 2–3)"
    if have("cma_mae", "me_rand") and len(rows) == len(report["summary"]):
        ranks = {m: _rank(cvg, m) for m in ("cma_mae", "me_rand")}
        second = sorted(v for m, v in cvg.items() if m != "me_scs")[-2:]
        holds = all(cvg[m] >= second[0] for m in ranks)
        out.append((claim, f"CMA-MAE rank {ranks['cma_mae']}, ME-rand rank {ranks['me_rand']} "
                           f"of {len(cvg)}", _verdict(holds)))
    else:
        out.append((claim, "", NOT_YET + " (needs every method)"))

    claim = "NSMBS ≈ SERENE > NS on cvg(A_s)"
    if have("nsmbs", "serene", "ns"):
        low = min(cvg["nsmbs"], cvg["serene"])
        out.append((claim, f"NSMBS {cvg['nsmbs']:.5f}, SERENE {cvg['serene']:.5f}, "
                           f"NS {cvg['ns']:.5f}", _verdict(low > cvg["ns"], low == cvg["ns"])))
    else:
        out.append((claim, "", NOT_YET))

    claim = "NS no better than Random on cvg(A_o)"
    if have("ns", "random"):
        ns, rnd = rows["ns"]["cvg_outcome_median"], rows["random"]["cvg_outcome_median"]
        out.append((claim, f"NS {ns:.5f}, Random {rnd:.5f}", _verdict(ns <= rnd)))
    else:
        out.append((claim, "", NOT_YET))

    for fit, scs in (("me_fit", "me_scs"), ("me_nov_fit", "me_nov_scs")):
        claim = f"{fit} slightly better top-10 fitness than {scs}"
        if have(fit, scs):
            a, b = rows[fit]["top10_median"], rows[scs]["top10_median"]
            out.append((claim, f"{fit} {a:.3f}, {scs} {b:.3f}", _verdict(a > b, a == b)))
        else:
            out.append((claim, "", NOT_YET))
    return out


def markdown(report: dict) -> str:
    lines = [f"# The paper's findings on {report['robot']} / {report['object']}", "",
             f"{report['budget']} evaluations per run, seeds "
             f"{', '.join(map(str, report['seeds']))}; medians over seeds from report.md. "
             "A verdict compares medians only; with this few seeds none is significant "
             "(see the p-values in report.md).", "",
             "| paper's finding | ours | verdict |", "|---|---|---|"]
    lines += [f"| {claim} | {ours} | {verdict} |" for claim, ours, verdict in findings(report)]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else DEFAULT_REPORT
    if not path.exists():
        print(f"paper_findings: no report at {path}; run benchmarks/paper_study.py first",
              file=sys.stderr)
        return 2
    text = markdown(json.loads(path.read_text()))
    write_text(path.parent / "findings.md", text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
