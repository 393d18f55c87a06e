"""The paper's findings, checked against a comparison study's report (``pipeline compare``).

Question: which of the paper's findings (§5.2, the 11 methods of its 100k study; §5.3, its
400k study of the ME variants) does our reduced study reproduce, on the medians over seeds
(methods whose every seed finished)? The verdicts compare medians only;
with few seeds per method none of them is significant (report.md gives the Mann–Whitney
p-values), so read them as the direction of the effect, not as evidence.

``benchmarks/paper_findings.py REPORT_JSON`` writes findings.md beside a report.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path

from pipeline.qd.archives import GRID_DIMS

NOT_YET = "not measured yet"


#: Methods that choose parents as ME-scs does until the archive holds λ successful elites: with
#: the same seed their run should repeat ME-scs's exactly (same metrics.csv) while it has fewer.
REPEATS_ME_SCS = ("me_nov_scs", "me_nov_fit")
LAMBDA = 100  #: offspring per generation (SPEC §4)

#: The methods of the paper's first study (§4.2, §5.2), where its "ME-scs first, CMA-MAE and
#: ME-rand next" ranking was measured. The 400k study (§5.3) added ME-fit, ME-nov, ME-nov-fit
#: and ME-nov-scs and found ME-nov-scs on a par with ME-scs and both fitness-first variants
#: ahead of CMA-MAE, so ranking the first study's findings among all 15 would contradict the
#: paper itself.
FIRST_STUDY = ("random", "ns", "fit", "me_rand", "me_scs", "nslc", "nsmbs", "serene",
               "cma_es", "cma_me", "cma_mae")
SUCCESS_OR_FITNESS_FIRST = ("me_scs", "me_nov_scs", "me_fit", "me_nov_fit")

LARGE_MARGIN = 1.5  #: "by a large margin": at least this times the runner-up's cvg(A_s)
ALIKE = 2.0  #: "≈": the larger of two cvg(A_s) medians at most this times the smaller


def _same(a: float, b: float) -> bool:
    """Equal up to float rounding: medians are cell counts / 15,000, so an exact ×1.5 or ×2
    between two of them (9 cells against 6) can miss by one ulp."""
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _above(a: float, b: float) -> bool:
    return a > b and not _same(a, b)


def _at_least(a: float, b: float) -> bool:
    return a > b or _same(a, b)


def _rank(values: dict[str, float], method: str) -> tuple[int, int]:
    """(best, worst) rank of ``method``: 1 + the methods strictly ahead, and its ties."""
    ahead = sum(_above(v, values[method]) for v in values.values())
    tied = sum(_same(v, values[method]) for v in values.values()) - 1
    return ahead + 1, ahead + 1 + tied


def _show(rank: tuple[int, int]) -> str:
    return f"{rank[0]}" if rank[0] == rank[1] else f"{rank[0]}–{rank[1]}"


def _verdict(holds: bool, tie: bool = False) -> str:
    return "tie" if tie else ("agrees" if holds else "disagrees")


def _complete(row: dict) -> bool:
    done, _, total = str(row.get("runs", "")).partition("/")
    return row.get("cvg_success_median") is not None and done == total


def findings(report: dict) -> list[tuple[str, str, str]]:
    """(finding, our numbers, verdict) for each of the paper's findings: §5.2's first, then
    §5.3's.

    A finding is judged only on methods whose every seed finished; the two rankings of
    §5.2 are among the methods of ``FIRST_STUDY`` and need all of them (the first is given
    early, marked provisional).
    """
    rows = {r["method"]: r for r in report["summary"] if _complete(r)}
    partial = {r["method"]: r.get("runs", "0") for r in report["summary"]
               if r["method"] not in rows}
    cvg = {m: r["cvg_success_median"] for m, r in rows.items()}
    top10 = {m: r["top10_median"] for m, r in rows.items()}
    first = {m: v for m, v in cvg.items() if m in FIRST_STUDY}
    every = all(m in rows for m in FIRST_STUDY)

    def missing(*methods: str) -> str | None:
        lacking = [f"{m} {partial.get(m, '0')} runs" for m in methods if m not in rows]
        return f"{NOT_YET} ({', '.join(lacking)})" if lacking else None

    return (_ranking_findings(cvg, first, every, missing)
            + _pair_findings(rows, cvg, top10, missing)
            + _selection_findings(cvg, top10, missing))


def _ranking_findings(cvg: dict, first: dict, every: bool, missing) -> list[tuple]:
    """§5.2's two rankings on cvg(A_s): ME-scs first by a margin, CMA-MAE and ME-rand next."""
    out = []
    claim = f"ME-scs first on cvg(A_s) by a large margin (≥ ×{LARGE_MARGIN})"
    if missing("me_scs") or len(first) < 2:
        out.append((claim, "", missing("me_scs") or NOT_YET))
    else:
        best, runner_up = cvg["me_scs"], max((v, m) for m, v in first.items() if m != "me_scs")
        margin = best / runner_up[0] if runner_up[0] else float("inf")
        large = _at_least(best, LARGE_MARGIN * runner_up[0])
        verdict = _verdict(_above(best, runner_up[0]) and large, _same(best, runner_up[0]))
        if _above(best, runner_up[0]) and not large:
            verdict = "first, small margin"
        if not every:
            verdict += f" (provisional: {len(first)} of {len(FIRST_STUDY)} methods)"
        out.append((claim, f"ME-scs {best:.5f}, rank {_show(_rank(first, 'me_scs'))} of "
                           f"{len(first)}; best other {runner_up[1]} {runner_up[0]:.5f} "
                           f"(×{margin:.1f})", verdict))

    claim = "CMA-MAE and ME-rand next (ranks 2–3)"
    if not every:
        out.append((claim, "", missing("cma_mae", "me_rand") or
                    f"{NOT_YET} (needs all {len(FIRST_STUDY)} methods of the first study)"))
    else:
        ranks = {m: _rank(first, m) for m in ("cma_mae", "me_rand")}
        inside = all(lo >= 2 and hi <= 3 for lo, hi in ranks.values())
        straddle = not inside and all(lo <= 3 and hi >= 2 for lo, hi in ranks.values())
        out.append((claim, f"CMA-MAE rank {_show(ranks['cma_mae'])}, ME-rand rank "
                           f"{_show(ranks['me_rand'])} of {len(first)}",
                    _verdict(inside, straddle)))
    return out


def _pair_findings(rows: dict, cvg: dict, top10: dict, missing) -> list[tuple]:
    """§5.2's comparisons of pairs: NSMBS ≈ SERENE > NS, NS and Fit no better than Random."""
    out = []
    claim = f"NSMBS ≈ SERENE on cvg(A_s) (within ×{ALIKE})"
    if missing("nsmbs", "serene"):
        out.append((claim, "", missing("nsmbs", "serene")))
    else:
        low, high = sorted((cvg["nsmbs"], cvg["serene"]))
        alike = _at_least(ALIKE * low, high)
        out.append((claim, f"NSMBS {cvg['nsmbs']:.5f}, SERENE {cvg['serene']:.5f}",
                    _verdict(alike)))

    claim = "NSMBS and SERENE above NS on cvg(A_s)"
    if missing("nsmbs", "serene", "ns"):
        out.append((claim, "", missing("nsmbs", "serene", "ns")))
    else:
        low = min(cvg["nsmbs"], cvg["serene"])
        out.append((claim, f"NSMBS {cvg['nsmbs']:.5f}, SERENE {cvg['serene']:.5f}, "
                           f"NS {cvg['ns']:.5f}",
                    _verdict(_above(low, cvg["ns"]), _same(low, cvg["ns"]))))

    claim = "NS no better than Random on cvg(A_o)"
    if missing("ns", "random"):
        out.append((claim, "", missing("ns", "random")))
    else:
        ns, rnd = rows["ns"]["cvg_outcome_median"], rows["random"]["cvg_outcome_median"]
        out.append((claim, f"NS {ns:.4f}, Random {rnd:.4f}", _verdict(_at_least(rnd, ns))))

    claim = "Fit no better than Random on top-10 fitness"
    if missing("fit", "random"):
        out.append((claim, "", missing("fit", "random")))
    else:
        out.append((claim, f"Fit {top10['fit']:.3f}, Random {top10['random']:.3f}",
                    _verdict(_at_least(top10["random"], top10["fit"]))))
    return out


def _selection_findings(cvg: dict[str, float], top10: dict[str, float],
                        missing: Callable[..., str | None]) -> list[tuple[str, str, str]]:
    """The findings of §5.3, the selection operator among the ME variants (400k)."""
    out = []

    def show(values: dict[str, float], methods: tuple[str, ...], digits: int) -> str:
        return ", ".join(f"{m} {values[m]:.{digits}f}" for m in methods)

    for fit, scs, names in (("me_fit", "me_scs", ("ME-fit", "ME-scs")),
                            ("me_nov_fit", "me_nov_scs", ("ME-nov-fit", "ME-nov-scs"))):
        claim = f"{names[0]} slightly better top-10 fitness than {names[1]}"
        if missing(fit, scs):
            out.append((claim, "", missing(fit, scs)))
        else:
            a, b = top10[fit], top10[scs]
            out.append((claim, show(top10, (fit, scs), 3),
                        _verdict(_above(a, b), _same(a, b))))

    claim = f"ME-scs ≈ ME-nov-scs on cvg(A_s) (within ×{ALIKE})"
    if missing("me_scs", "me_nov_scs"):
        out.append((claim, "", missing("me_scs", "me_nov_scs")))
    else:
        low, high = sorted((cvg["me_scs"], cvg["me_nov_scs"]))
        out.append((claim, show(cvg, ("me_scs", "me_nov_scs"), 5),
                    _verdict(_at_least(ALIKE * low, high))))

    claim = "ME-fit and ME-nov-fit above ME-rand and ME-nov on cvg(A_s)"
    methods = ("me_fit", "me_nov_fit", "me_rand", "me_nov")
    if missing(*methods):
        out.append((claim, "", missing(*methods)))
    else:
        low, high = min(cvg["me_fit"], cvg["me_nov_fit"]), max(cvg["me_rand"], cvg["me_nov"])
        out.append((claim, show(cvg, methods, 5),
                    _verdict(_above(low, high), _same(low, high))))

    # ME-nov: "poor performances on both cvg(A_s) and top-10". CMA-MAE: "outperformed by all
    # success or fitness-guided ME variants", judged on cvg(A_s) as the caption of the §5.3
    # coverage figure puts it ("all ME variants that select non-null fitness solution in
    # priority outperform other methods").
    for low, metric, values, digits in (("me_nov", "cvg(A_s)", cvg, 5),
                                        ("me_nov", "top-10 fitness", top10, 3),
                                        ("cma_mae", "cvg(A_s)", cvg, 5)):
        name = {"me_nov": "ME-nov", "cma_mae": "CMA-MAE"}[low]
        claim = f"{name} below ME-scs, ME-nov-scs, ME-fit and ME-nov-fit on {metric}"
        methods = (low, *SUCCESS_OR_FITNESS_FIRST)
        if missing(*methods):
            out.append((claim, "", missing(*methods)))
        else:
            high = min(values[m] for m in SUCCESS_OR_FITNESS_FIRST)
            out.append((claim, show(values, methods, digits),
                        _verdict(_above(high, values[low]), _same(high, values[low]))))

    return out


def repeat_checks(results: Path, seeds: list[int]) -> list[str]:
    """One line per (method of ``REPEATS_ME_SCS``, seed) kept in ``results`` beside ME-scs:
    whether its metrics.csv equals ME-scs's byte for byte, when it is expected to."""
    lines = []
    for method in REPEATS_ME_SCS:
        for seed in seeds:
            mine = results / f"{method}_seed{seed}_metrics.csv"
            scs = results / f"me_scs_seed{seed}_metrics.csv"
            if not (mine.exists() and scs.exists()):
                continue
            # ME-scs's archive and A_s hold the same successful cells (same grid and rule).
            cvg = float(list(csv.DictReader(scs.open()))[-1]["cvg_success"])
            cells = round(cvg * math.prod(GRID_DIMS))
            same = mine.read_bytes() == scs.read_bytes()
            expected = cells < LAMBDA
            status = ("identical, as expected" if same and expected else
                      "DIFFERS though ME-scs stayed below λ: a bug" if expected else
                      "identical" if same else "differs (ME-scs reached λ successful cells)")
            lines.append(f"- {method} seed {seed} vs me_scs seed {seed} ({cells} successful "
                         f"cells, λ = {LAMBDA}): metrics.csv {status}")
    return lines


def markdown(report: dict, results: Path | None = None) -> str:
    lines = [f"# The paper's findings on {report['robot']} / {report['object']}", "",
             f"{report['budget']} evaluations per run, seeds "
             f"{', '.join(map(str, report['seeds']))}; medians over seeds from report.md. "
             "A verdict compares medians only; with this few seeds none is significant "
             "(see the p-values in report.md). The first six rows are the paper's first "
             f"study (§5.2: {len(FIRST_STUDY)} methods, 100k evaluations; its rankings are "
             "among those methods), the rest its study of the selection operator (§5.3: the "
             "ME variants, 400k).", "",
             "| paper's finding | ours | verdict |", "|---|---|---|"]
    lines += [f"| {claim} | {ours} | {verdict} |" for claim, ours, verdict in findings(report)]
    checks = repeat_checks(results, report["seeds"]) if results else []
    if checks:
        lines += ["", f"{' and '.join(REPEATS_ME_SCS)} choose parents as ME-scs does until "
                  f"the archive holds λ successful elites, so with the same seed they must "
                  f"repeat ME-scs's run exactly while it has fewer:", ""] + checks
    return "\n".join(lines) + "\n"
