"""Genome tables: the archives and successes generate writes as CSV, and genomes read back from
them (``generate --init-from``, QDGset-style seeding from another run's successes).

A table has one row per genome: ``cell``, ``success``, ``fitness``, ``descriptor_x/y/z`` and
``gene_0`` … ``gene_{k-1}`` (successes.csv adds ``evaluation`` first).
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.core.rundir import RunDir
from pipeline.objects.catalogue import file_sha256
from pipeline.qd.archives import success_elites
from pipeline.util.atomic import write_json, write_text
from pipeline.util.errors import UserError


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


def _table_rows(table: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The header of CSV ``table`` and its non-blank rows, each with its line number (read
    with the csv module, not pandas: a user's file gets a line to look at, not a traceback).

    Raises:
        UserError: unreadable, not text, empty, not CSV, or a row of another width.
    """
    try:
        text = table.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise UserError(f"--init-from {table} is not a text file (a genome table is CSV text "
                        f"as generate writes it)") from None
    except OSError as exc:
        raise UserError(f"--init-from {table} cannot be read ({exc.strerror})") from None
    reader = csv.reader(io.StringIO(text))
    try:
        rows = [(reader.line_num, row) for row in reader if any(f.strip() for f in row)]
    except csv.Error as exc:
        raise UserError(f"--init-from {table}: line {reader.line_num} is not CSV "
                        f"({exc})") from None
    if not rows:
        raise UserError(f"--init-from {table} is empty (a genome table has a header line, then "
                        f"one row per genome)")
    header = [name.strip() for name in rows[0][1]]
    other = [sep for sep in (";", "\t") if len(header) == 1 and sep in header[0]]
    if other:
        raise UserError(f"--init-from {table} is not comma-separated (its header is separated "
                        f"by {other[0]!r}); generate writes comma-separated tables")
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise UserError(f"--init-from {table}: line {line} has {len(row)} fields, its "
                            f"header {len(header)}")
    return header, rows[1:]


def _gene_columns(table: Path, header: list[str]) -> list[int]:
    """The positions of ``gene_0`` … ``gene_{k-1}``, each there once.

    Raises:
        UserError: no gene column, or a gap or a duplicate among them.
    """
    genes = [name for name in header if name.startswith("gene_")]
    if not genes:
        raise UserError(f"--init-from {table} is not a genome table (no gene_0 … columns; its "
                        f"header starts {','.join(header[:4])[:60]})")
    expected = [f"gene_{k}" for k in range(len(genes))]
    if sorted(genes) != sorted(expected):
        twice = sorted({g for g in genes if genes.count(g) > 1})
        missing = [g for g in expected if g not in genes]
        raise UserError(f"--init-from {table}: its gene columns must be gene_0 … "
                        f"gene_{len(genes) - 1}, once each; " +
                        (f"{twice[0]} is there twice" if twice else f"{missing[0]} is missing"))
    return [header.index(name) for name in expected]


def _column(table: Path, header: list[str], rows: list, index: int, parse, what: str) -> list:
    """Column ``index`` of every row through ``parse``; the first value it refuses is named."""
    values = []
    for line, row in rows:
        text = row[index].strip()
        try:
            values.append(parse(text))
        except ValueError:
            raise UserError(f"--init-from {table} has {what}: {header[index]} on line {line} "
                            f"is {text!r}") from None
    return values


def _gene(text: str) -> float:
    value = float(text)
    if not (np.isfinite(value) and abs(value) <= 1.0):
        raise ValueError(text)
    return value


FLAGS = {"true": True, "1": True, "1.0": True, "false": False, "0": False, "0.0": False}


def _success(text: str) -> bool:
    try:
        return FLAGS[text.lower()]
    except KeyError:
        raise ValueError(text) from None


def _genome_rows(table: Path, robot: str, genome_size: int
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(genes, success flags or None, cells or None) of every row of ``table``, checked.

    Raises:
        UserError: see ``read_init_from``; the first bad value is named with its line.
    """
    header, rows = _table_rows(table)
    genes = _gene_columns(table, header)
    source = _source_robot(table)
    if source is not None and source != robot:
        raise UserError(f"--init-from {table} was searched with robot {source}, not {robot}")
    if len(genes) != genome_size:
        raise UserError(f"--init-from {table} holds {len(genes)}-gene genomes; {robot} needs "
                        f"{genome_size}")
    values = np.array([_column(table, header, rows, g, _gene,
                               "genes that are not numbers in [-1, 1]") for g in genes],
                      dtype=float).T.reshape(len(rows), genome_size)
    flags = cells = None
    if "success" in header:
        flags = np.array(_column(table, header, rows, header.index("success"), _success,
                                 "a success that is not True or False"), dtype=bool)
    if "cell" in header:
        cells = np.array(_column(table, header, rows, header.index("cell"), int,
                                 "a cell that is not a whole number"), dtype=np.int64)
    return values, flags, cells


def read_init_from(spec: str | Path, robot: str, genome_size: int) -> InitFrom:
    """The distinct successful genomes of run directory or table ``spec`` for ``robot``.

    Raises:
        UserError: missing, unreadable, empty, not CSV, of another robot or genome size, a
            gene that is not a number in [-1, 1] (words, NaN, ∞, blank), a malformed success
            or cell, or no successful genome.
    """
    table = _table_path(Path(spec))
    values, flags, cells = _genome_rows(table, robot, genome_size)
    if flags is not None:
        values, cells = values[flags], None if cells is None else cells[flags]
    if len(values) == 0:
        raise UserError(f"--init-from {table} holds no successful genome")
    _, keep = np.unique(values, axis=0, return_index=True)
    keep = np.sort(keep)
    cells = cells[keep] if cells is not None else np.full(len(keep), -1, np.int64)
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
