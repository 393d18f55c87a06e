"""The comparison study: many methods × seeds on one domain, and the report that ranks them.

Every (method, seed) is an ordinary generate run in its own run directory, so the study
resumes run by run (and inside a run from its checkpoint). The report reads only finished
runs' ``metrics.csv`` and ``summary.json``; the statistics follow the paper: each method's
final cvg(A_s) and its top-10 fitnesses are compared with ME-scs by a two-sided Mann–Whitney
U test, Holm-corrected over the methods.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import mannwhitneyu
from statsmodels.stats.multitest import multipletests

from pipeline.atomic import write_bytes, write_json, write_text
from pipeline.plots import plt, save_png
from pipeline.qd.methods import METHODS
from pipeline.qd.metrics import TOP_N
from pipeline.runner import UPSTREAM, describe_changes

REFERENCE = "me_scs"
CURVE_POINTS = 100
EXACT_UP_TO = 10  #: seeds per method up to which the Mann–Whitney p-value is exact


# What the report needs of a run, kept beside a study's report by ``--results``; the summary
# last, since it marks the run as kept.
KEPT_FILES = ("metrics.csv", "manifest.json", "summary.json")


@dataclass(frozen=True)
class StudyRun:
    method: str
    seed: int
    run_dir: Path
    budget: int
    # A folder keeping finished runs' files (``<method>_seed<k>_<file>``), e.g. under version
    # control: the run counts as finished if kept there, even with its run directory gone.
    results: Path | None = None

    @property
    def finished_here(self) -> bool:
        """Finished at the study's budget in its run directory (a run still to be extended
        to it is not)."""
        path = self.run_dir / "generate" / "manifest.json"
        if not path.exists():
            return False
        return json.loads(path.read_text()).get("config", {}).get("budget") == self.budget

    def kept(self, name: str) -> Path:
        return Path(self.results) / f"{self.method}_seed{self.seed}_{name}"

    @property
    def is_kept(self) -> bool:
        """A complete copy of the run is in ``results`` (at whatever budget)."""
        return self.results is not None and all(
            self.kept(name).exists() for name in ("summary.json", "metrics.csv"))

    def kept_config(self) -> dict | None:
        """The kept run's generate config; None for runs kept without their manifest."""
        path = self.kept("manifest.json")
        return json.loads(path.read_text()).get("config") if path.exists() else None

    @property
    def finished_kept(self) -> bool:
        return self.is_kept and json.loads(
            self.kept("summary.json").read_text()).get("evaluations") == self.budget

    @property
    def finished(self) -> bool:
        return self.finished_here or self.finished_kept

    def files(self) -> tuple[Path, Path]:
        """(summary.json, metrics.csv) of the finished run, the run directory's first."""
        if self.finished_here:
            return self.run_dir / "generate" / "summary.json", self.run_dir / "generate" / \
                "metrics.csv"
        return self.kept("summary.json"), self.kept("metrics.csv")

    def keep(self) -> None:
        """Copy the finished run's report files (and its manifest, for provenance) into
        ``results``."""
        for name in KEPT_FILES:
            write_bytes(self.kept(name), (self.run_dir / "generate" / name).read_bytes())


def kept_mismatch(run: StudyRun, expected: dict,
                  normalize: Callable[[dict], dict] = lambda config: config) -> str | None:
    """How the run kept for ``run`` differs from the generate config ``expected`` (old → new),
    or None if it matches or nothing is kept. A run kept without its manifest is checked on
    what its summary holds: method, seed and budget. ``normalize`` rewrites a kept config as
    the current code writes it (the generate stage's ``normalize``)."""
    if not run.is_kept:
        return None
    kept = run.kept_config()
    if kept is None:
        summary = json.loads(run.kept("summary.json").read_text())
        kept = {"method": summary.get("method"), "seed": summary.get("seed"),
                "budget": summary.get("evaluations")}
        expected = {k: expected.get(k) for k in kept}
    kept = {k: v for k, v in normalize(kept).items() if k != UPSTREAM}
    changed = sorted(k for k in kept.keys() | expected.keys() if kept.get(k) != expected.get(k))
    return describe_changes(changed, kept, expected) if changed else None


def kept_methods(methods: list[str], results: Path | None) -> list[str]:
    """Those of ``methods`` (in their order) with at least one run kept in ``results``."""
    if results is None:
        return []
    return [m for m in methods if any(Path(results).glob(f"{m}_seed*_summary.json"))]


def study_runs(methods: list[str], seeds: list[int], out: Path, budget: int,
               results: Path | None = None) -> list[StudyRun]:
    """The study's runs, method-major: ``out/<method>/seed<k>``."""
    return [StudyRun(m, s, Path(out) / m / f"seed{s}", budget, results)
            for m in methods for s in seeds]


def seeds_on_disk(methods: list[str], out: Path, results: Path | None = None) -> list[int]:
    """Seeds with a run directory under ``out`` (or kept in ``results``) for any of
    ``methods``: another process's share of the same study (one ``compare`` per core) belongs
    in the report too."""
    found = set()
    for method in methods:
        names = [f.name[4:] for f in (Path(out) / method).glob("seed*")]
        if results is not None:
            names += [f.name[len(method) + 5:-len("_summary.json")]
                      for f in Path(results).glob(f"{method}_seed*_summary.json")]
        found.update(int(name) for name in names if name.isdigit())
    return sorted(found)


def load_results(runs: list[StudyRun]) -> tuple[pd.DataFrame, dict]:
    """Final metrics of the finished runs (one row each) and their metrics tables."""
    finals, curves = [], {}
    for run in runs:
        if not run.finished:
            continue
        summary, metrics = run.files()
        finals.append({"method": run.method, "seed": run.seed,
                       **json.loads(summary.read_text())})
        curves[(run.method, run.seed)] = pd.read_csv(metrics)
    return pd.DataFrame(finals), curves


def _top10_cells(final: pd.DataFrame, method: str) -> list[list[float]]:
    """Per seed of ``method``, its best fitnesses (summary.json keeps them ';'-joined)."""
    cells = final[final["method"] == method]["top10"].fillna("")
    return [[float(v) for v in str(cell).split(";") if v] for cell in cells]


def top10(final: pd.DataFrame, method: str, padded: bool = False) -> np.ndarray:
    """The ten best fitnesses of every seed of ``method``, pooled (for plots); ``padded``:
    a seed's missing ones count 0, as in ``top10_per_seed``, so a seed with one success does
    not plot as well as one with ten."""
    return np.array([v for cell in _top10_cells(final, method)
                     for v in (cell + [0.0] * (TOP_N - len(cell)) if padded else cell)])


def top10_per_seed(final: pd.DataFrame, method: str) -> np.ndarray:
    """One value per seed: the mean of its ten best fitnesses, a missing one counting 0.

    A seed with fewer than ten successes must not look better than one with ten, and the ten
    values of one seed are not independent samples, so the tests use this, not the pool.
    """
    return np.array([sum(cell) / TOP_N for cell in _top10_cells(final, method)])


def significance(final: pd.DataFrame, methods: list[str]) -> pd.DataFrame:
    """Mann–Whitney U of each method against ME-scs, Holm-corrected over methods.

    Both tests compare one value per seed: the final cvg(A_s), and the mean of the ten best
    fitnesses (``top10_per_seed``). Methods with no finished run, or ME-scs absent, get no
    p-value.
    """
    rows = []
    reference = final[final["method"] == REFERENCE]
    for method in methods:
        if method == REFERENCE:
            continue
        ours = final[final["method"] == method]
        row = {"method": method, "p_cvg_success": np.nan, "p_top10": np.nan}
        if len(ours) and len(reference):
            row["p_cvg_success"] = mann_whitney(ours["cvg_success"], reference["cvg_success"])
            row["p_top10"] = mann_whitney(top10_per_seed(final, method),
                                          top10_per_seed(final, REFERENCE))
        rows.append(row)
    table = pd.DataFrame(rows, columns=["method", "p_cvg_success", "p_top10"])
    for column in ("p_cvg_success", "p_top10"):
        table[f"{column}_holm"] = _holm(table[column].to_numpy(dtype=float))
    return table


def mann_whitney(a, b) -> float:
    """Two-sided Mann–Whitney U p-value, exact for study-sized samples.

    scipy's default falls back to the normal approximation whenever values tie, and ties are
    common here (equal cell counts, zero fitnesses); with few seeds that approximation gives
    p below the smallest exact one (3 seeds against 3: 0.047 instead of 0.1).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    method = "exact" if max(len(a), len(b)) <= EXACT_UP_TO else "asymptotic"
    return float(mannwhitneyu(a, b, alternative="two-sided", method=method).pvalue)


def _holm(p: np.ndarray) -> np.ndarray:
    adjusted = np.full(len(p), np.nan)
    valid = np.isfinite(p)
    if valid.any():
        adjusted[valid] = multipletests(p[valid], method="holm")[1]
    return adjusted


def curve_quartiles(curves: dict, method: str, column: str, budget: int) -> pd.DataFrame:
    """Quartiles over seeds of ``column`` on a common evaluation grid.

    Runs log after each batch (100 evaluations for most methods, 540 for the CMA family), so
    each run's curve is interpolated linearly from (0, 0) through its logged points: holding
    the last logged value would draw the rarely-logging methods late.
    """
    grid = np.linspace(budget / CURVE_POINTS, budget, CURVE_POINTS)
    values = []
    for (m, _seed), table in curves.items():
        if m != method:
            continue
        evaluations = np.concatenate([[0.0], table["evaluations"].to_numpy(dtype=float)])
        series = np.concatenate([[0.0], table[column].to_numpy(dtype=float)])
        values.append(np.interp(grid, evaluations, series))
    if not values:
        return pd.DataFrame(columns=["evaluations", "q25", "median", "q75"])
    q25, median, q75 = np.percentile(np.array(values), [25, 50, 75], axis=0)
    return pd.DataFrame({"evaluations": grid, "q25": q25, "median": median, "q75": q75})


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
