"""The comparison study's report: report.md, report.json and its plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.card.plots import plt, save_png
from pipeline.qd.methods import METHODS
from pipeline.study.comparison import StudyRun, load_results
from pipeline.study.statistics import (
    curve_quartiles,
    mann_whitney,
    significance,
    top10,
    top10_per_seed,
)
from pipeline.util.atomic import write_json, write_text


def write_report(runs: list[StudyRun], out: Path, *, robot: str, object_name: str,
                 budget: int) -> Path:
    """report.md, report.json and PNG plots in ``out``; returns the Markdown path."""
    methods = list(dict.fromkeys(r.method for r in runs))
    seeds = sorted({r.seed for r in runs})
    final, curves = load_results(runs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if final.empty:  # report.json too, so nothing reads an older study's numbers
        write_json(out / "report.json", {"robot": robot, "object": object_name,
                                         "budget": budget, "seeds": seeds, "summary": [],
                                         "tests": []})
        text = f"# Method comparison: {robot} / {object_name}\n\nNo run has finished yet.\n"
        write_text(out / "report.md", text)
        return out / "report.md"
    tests = significance(final, methods)
    summary = _summary_table(final, methods, seeds)
    _plots(final, curves, methods, budget, out)
    write_json(out / "report.json", {"robot": robot, "object": object_name, "budget": budget,
                                     "seeds": seeds, "summary": _json_records(summary),
                                     "tests": _json_records(tests)})
    write_text(out / "report.md", _markdown(summary, tests, robot, object_name, budget, seeds))
    return out / "report.md"


def _json_records(frame: pd.DataFrame) -> list[dict]:
    # NaN (no finished run) and inf (never succeeded) are not JSON: null.
    return [{k: None if isinstance(v, float) and not np.isfinite(v) else v
             for k, v in row.items()} for row in frame.to_dict("records")]


def _summary_table(final: pd.DataFrame, methods: list[str], seeds: list[int]) -> pd.DataFrame:
    rows = []
    for method in methods:
        ours = final[final["method"] == method]
        if ours.empty:
            rows.append({"method": method, "runs": f"0/{len(seeds)}"})
            continue
        fitness = top10_per_seed(final, method)
        rows.append({
            "method": method, "runs": f"{len(ours)}/{len(seeds)}",
            "cvg_success_median": ours["cvg_success"].median(),
            "cvg_success_q25": ours["cvg_success"].quantile(0.25),
            "cvg_success_q75": ours["cvg_success"].quantile(0.75),
            "cvg_outcome_median": ours["cvg_outcome"].median(),
            "success_ratio_median": ours["success_ratio"].median(),
            "outcome_ratio_median": ours["outcome_ratio"].median(),
            "successes_median": ours["successes"].median(),
            "top10_median": float(np.median(fitness)),
            # A seed that never succeeded counts as later than any that did.
            "first_success_median": float(np.median(
                ours["first_success_at"].astype(float).fillna(np.inf))),
            "evals_per_second": ours["evals_per_second"].median(),
        })
    return pd.DataFrame(rows)


def _fmt(value, spec: str) -> str:
    if isinstance(value, float) and np.isinf(value):
        return "none"
    return "–" if value is None or (isinstance(value, float) and np.isnan(value)) \
        else format(value, spec)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _markdown(summary: pd.DataFrame, tests: pd.DataFrame, robot: str, object_name: str,
              budget: int, seeds: list[int]) -> str:
    pvalues = tests.set_index("method").to_dict("index")
    lines = [f"# Method comparison: {robot} / {object_name}", "",
             f"{budget} evaluations per run, seeds {', '.join(map(str, seeds))}. Median over "
             "seeds (quartiles for cvg(A_s)); cvg = filled cells / 15,000; top-10 fitness = "
             "mean of a seed's ten best fitnesses, a missing one counting 0; first success = "
             "evaluations until the first success (none: the median seed never succeeded). "
             "p: two-sided "
             "Mann–Whitney U (exact) against ME-scs over seeds, Holm-corrected over the "
             f"{_count(int(np.isfinite(tests['p_cvg_success']).sum()), 'comparison')} "
             "with finished runs. With "
             f"{_count(len(seeds), 'seed')} per method the "
             f"smallest attainable p is {_min_p(len(seeds))} before the correction, so only "
             "studies with enough seeds (the paper used 10) can show significance.", "",
             "| method | runs | cvg(A_s) median [q25, q75] | cvg(A_o) | η_s | η_o | successes "
             "| first success | top-10 fitness | p cvg(A_s) | p top-10 | evals/s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    order = summary.sort_values("cvg_success_median", ascending=False, na_position="last") \
        if "cvg_success_median" in summary else summary
    for row in order.to_dict("records"):
        p = pvalues.get(row["method"], {})
        lines.append(
            f"| {row['method']} | {row['runs']} | "
            f"{_fmt(row.get('cvg_success_median'), '.4f')} "
            f"[{_fmt(row.get('cvg_success_q25'), '.4f')}, "
            f"{_fmt(row.get('cvg_success_q75'), '.4f')}] | "
            f"{_fmt(row.get('cvg_outcome_median'), '.4f')} | "
            f"{_fmt(row.get('success_ratio_median'), '.2%')} | "
            f"{_fmt(row.get('outcome_ratio_median'), '.1%')} | "
            f"{_fmt(row.get('successes_median'), '.0f')} | "
            f"{_fmt(row.get('first_success_median'), '.0f')} | "
            f"{_fmt(row.get('top10_median'), '.3f')}"
            f" | {_fmt(p.get('p_cvg_success_holm'), '.3g')} | {_fmt(p.get('p_top10_holm'), '.3g')}"
            f" | {_fmt(row.get('evals_per_second'), '.2f')} |")
    lines += ["", "Plots: `cvg_success.png` (cvg(A_s) over evaluations, median and quartiles), "
              "`cvg_outcome.png`, `top10_fitness.png`.", ""]
    return "\n".join(lines)


def _min_p(n: int) -> str:
    if n < 1:
        return "undefined"
    return f"{mann_whitney(np.arange(n), np.arange(n) + n):.3g}"


def method_style(method: str) -> dict:
    """Line colour and style of ``method`` in every study plot: one of tab20's colours per
    method in registry order (matplotlib's default cycle repeats after 10, which drew Random
    and ME-scs alike), dashes for the population methods and SERENE, dots for the CMA ones, and
    ME-scs, the method the others are tested against, thicker."""
    dash = "-" if method.startswith("me_") else ":" if method.startswith("cma_") else "--"
    return {"color": plt.get_cmap("tab20")(list(METHODS).index(method)), "linestyle": dash,
            "linewidth": 2.2 if method == "me_scs" else 1.3}


def _plots(final: pd.DataFrame, curves: dict, methods: list[str], budget: int,
           out: Path) -> None:
    for column, name, label in [("cvg_success", "cvg_success.png", "cvg(A_s)"),
                                ("cvg_outcome", "cvg_outcome.png", "cvg(A_o)")]:
        figure, axis = plt.subplots(figsize=(7, 4.5))
        for method in methods:
            q = curve_quartiles(curves, method, column, budget)
            if q.empty:
                continue
            style = method_style(method)
            axis.plot(q["evaluations"], q["median"], label=method, **style)
            axis.fill_between(q["evaluations"], q["q25"], q["q75"], alpha=0.15,
                              color=style["color"])
        axis.set_xlabel("evaluations")
        axis.set_ylabel(label)
        axis.legend(fontsize=7, ncol=3)
        save_png(figure, out / name)
    figure, axis = plt.subplots(figsize=(8, 4.5))
    present = [m for m in methods if len(top10(final, m))]
    if present:
        axis.boxplot([top10(final, m, padded=True) for m in present], tick_labels=present)
    axis.set_ylabel("top-10 fitness")
    axis.tick_params(axis="x", rotation=45)
    save_png(figure, out / "top10_fitness.png")
