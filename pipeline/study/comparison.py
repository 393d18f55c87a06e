"""The comparison study's runs: many methods × seeds on one domain, finished or kept.

Every (method, seed) is an ordinary generate run in its own run directory, so the study
resumes run by run (and inside a run from its checkpoint). The report (``study_report``) reads
only finished runs' ``metrics.csv`` and ``summary.json``; its statistics are in
``study_stats``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from pipeline.core.runner import UPSTREAM, describe_changes
from pipeline.util.atomic import write_bytes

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
