"""Genome tables: the archives and successes generate writes as CSV, and genomes read back from
them (``generate --init-from``, QDGset-style seeding from another run's successes).

A table has one row per genome: ``cell``, ``success``, ``fitness``, ``descriptor_x/y/z`` and
``gene_0`` … ``gene_{k-1}`` (successes.csv adds ``evaluation`` first).
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.atomic import write_json, write_text
from pipeline.catalogue import file_sha256
from pipeline.errors import UserError
from pipeline.qd.archives import success_elites
from pipeline.rundir import RunDir


def archive_csv(data: dict, genome_size: int, first: dict | None = None,
                sort: bool = True) -> str:
    """The CSV text of archive ``data`` (pyribs ``data()`` fields), sorted by cell."""
    frame = pd.DataFrame({**(first or {}), "cell": data["index"], "success": data["success"],
                          "fitness": data["fitness"]})
    for k, name in enumerate("xyz"):
        frame[f"descriptor_{name}"] = data["measures"][:, k]
    for k in range(genome_size):
        frame[f"gene_{k}"] = data["solution"][:, k]
    buffer = io.StringIO()
    (frame.sort_values("cell") if sort else frame).to_csv(buffer, index=False,
                                                          float_format="%.17g")
    return buffer.getvalue()


def successes_csv(tracker, genome_size: int) -> str:
    """Every successful evaluation in the order found, with its cell (not only the elites)."""
    found = tracker.found_arrays()
    cells = (tracker.outcome.index_of(found["descriptors"]) if len(found["at"])
             else np.zeros(0, np.int64))
    data = {"index": cells, "success": np.ones(len(cells), bool), "fitness": found["fitness"],
            "measures": found["descriptors"], "solution": found["genomes"]}
    return archive_csv(data, genome_size, first={"evaluation": found["at"]}, sort=False)


@dataclass(frozen=True)
class InitFrom:
    """Successful genomes of another run, to open a search's initial population."""

    path: Path  #: the table read
    sha256: str  #: of that file: a changed file is another search
    genomes: np.ndarray  #: (n, genome_size) distinct successful genomes, table order
    cells: np.ndarray  #: (n,) their cells (-1 where the table has none)

    def settings(self) -> dict:
        """What generate records."""
        return {"path": str(self.path), "sha256": self.sha256, "genomes": len(self.genomes)}

    def initial(self, n: int, seed: int) -> np.ndarray:
        """At most ``n`` of the genomes, one per cell first (cells and the rows within them in
        an order drawn from ``seed``), so a small initial population is as diverse as the
        source run."""
        rng = np.random.default_rng(np.random.SeedSequence([seed, 16]))
        order = rng.permutation(len(self.genomes))
        _, first = np.unique(self.cells[order], return_index=True)
        leaders = order[np.sort(first)]
        rest = order[~np.isin(order, leaders)]
        return self.genomes[np.concatenate([leaders, rest])[:n]]


def _table_path(spec: Path) -> Path:
    if spec.is_dir():
        folder = RunDir(spec).generate
        for table in (folder.successes, folder.success_archive):
            if table.is_file():
                return table
        raise UserError(f"--init-from {spec}: no generate/successes.csv or "
                        f"generate/success_archive.csv there (has its generate stage run?)")
    if not spec.is_file():
        raise UserError(f"--init-from {spec} does not exist (give a run directory or its "
                        f"generate/successes.csv)")
    return spec


def _source_robot(table: Path) -> str | None:
    """The robot of the generate run the table belongs to, when its manifest says."""
    manifest = table.parent / "manifest.json"
    try:
        return json.loads(manifest.read_text())["config"]["robot"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def read_init_from(spec: str | Path, robot: str, genome_size: int) -> InitFrom:
    """The distinct successful genomes of run directory or table ``spec`` for ``robot``.

    Raises:
        UserError: missing, unreadable, of another robot or genome size, genes outside
            [-1, 1], or no successful genome.
    """
    table = _table_path(Path(spec))
    try:
        frame = pd.read_csv(table)
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise UserError(f"--init-from {table} is not a readable CSV "
                        f"({' '.join(str(exc).split())[:120]})") from None
    genes = [c for c in frame.columns if c.startswith("gene_")]
    if not genes:
        raise UserError(f"--init-from {table} is not a genome table (no gene_0 … columns)")
    source = _source_robot(table)
    if source is not None and source != robot:
        raise UserError(f"--init-from {table} was searched with robot {source}, not {robot}")
    if len(genes) != genome_size:
        raise UserError(f"--init-from {table} holds {len(genes)}-gene genomes; {robot} needs "
                        f"{genome_size}")
    if "success" in frame.columns:
        frame = frame[frame["success"].astype(str).str.lower().isin(("true", "1", "1.0"))]
    values = frame[[f"gene_{k}" for k in range(genome_size)]].to_numpy(dtype=float)
    if not np.all(np.isfinite(values)) or np.any(np.abs(values) > 1.0):
        raise UserError(f"--init-from {table} has genes that are not numbers in [-1, 1]")
    if len(values) == 0:
        raise UserError(f"--init-from {table} holds no successful genome")
    _, keep = np.unique(values, axis=0, return_index=True)
    keep = np.sort(keep)
    cells = (frame["cell"].to_numpy(dtype=np.int64)[keep] if "cell" in frame.columns
             else np.full(len(keep), -1, np.int64))
    return InitFrom(table.resolve(), file_sha256(table), values[keep], cells)


def write_results(state, config, files, workers: int, genome_size: int) -> dict:
    """What generate writes from its final ``state`` (a ``GenerationState``) under ``config``
    into ``files`` (its ``RunDir`` folder): metrics, both archives, the successes and the
    summary; returns the summary."""
    write_text(files.metrics, pd.DataFrame(state.rows).to_csv(index=False))
    outcome = state.tracker.outcome
    write_text(files.outcome_archive, archive_csv(outcome.data(), genome_size))
    write_text(files.success_archive, archive_csv(success_elites(outcome), genome_size))
    write_text(files.successes, successes_csv(state.tracker, genome_size))
    summary = {**state.rows[-1], "method": config.method, "seed": config.seed,
               "wall_seconds": state.wall_seconds,
               "evals_per_second": state.evaluations / max(state.wall_seconds, 1e-9),
               "workers": workers, "executor": config.execution.executor}
    if state.extensions:
        summary["extended_from"] = [evaluations for evaluations, _ in state.extensions]
        exact = [e for _, e in state.extensions]
        # None: an older checkpoint that did not record whether its last generation was cut.
        summary["equals_a_fresh_run"] = False if False in exact else (
            None if None in exact else True)
    write_json(files.summary, summary)
    return summary
