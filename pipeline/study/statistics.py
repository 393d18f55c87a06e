"""Statistics of the comparison study: top-10 fitnesses, Mann–Whitney U against ME-scs with
Holm's correction, and coverage curves on a common evaluation grid (as in the paper)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.stats import mannwhitneyu
from statsmodels.stats.multitest import multipletests

from pipeline.qd.metrics import TOP_N

REFERENCE = "me_scs"
CURVE_POINTS = 100
EXACT_UP_TO = 10  #: seeds per method up to which the Mann–Whitney p-value is exact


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
