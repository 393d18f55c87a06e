"""What replay replays: the search's successes, read back from the tables generate wrote and
checked against what its manifest recorded (hash, rows), as (key, cell, genome) items; and
what the replay's verdict says of the search's screen."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.core import compat
from pipeline.core.rundir import RunDir
from pipeline.core.runner import read_manifest
from pipeline.core.search_records import SearchRecords
from pipeline.objects.catalogue import file_sha256
from pipeline.util.errors import UserError

#: every distinct success the search found (all), or only each cell's elite of A_s (elites)
GRASPS = ("all", "elites")


def checked_csv(path: Path, recorded: str | None, rows: int | None) -> pd.DataFrame:
    """A CSV generate wrote, once checked against its recorded hash and row count.

    Raises:
        UserError: it is missing, or not the file generate wrote (edited, truncated, damaged).
    """
    if not path.exists():
        raise UserError(f"no {path.name} at {path.parent}; run the generate stage first")
    damaged = UserError(f"{path} is not the file generate wrote (edited or damaged); delete "
                        f"it and rerun to have generate rewrite it from its checkpoint, or "
                        f"pass --force generate to search again")
    if recorded is not None and file_sha256(path) != recorded:
        raise damaged
    try:
        frame = pd.read_csv(path)
    except (ValueError, pd.errors.ParserError):
        raise damaged from None
    genes = [c for c in frame.columns if c.startswith("gene_")]
    if "cell" not in frame or not genes or frame[genes].isna().any().any():
        raise damaged
    if rows is not None and rows != len(frame):
        raise damaged
    return frame


class WithRecords(Sequence):
    """Replay's items as ``(key, cell, genome, recorded)``: the search's own rollout of each
    success where generate kept one (``pipeline.core.search_records``), read as a chunk asks
    for it; None elsewhere (the elites, whose keys are cells; runs that kept none; replays
    that record camera images, which the search did not)."""

    def __init__(self, run: RunDir, items: list[tuple[int, int, np.ndarray]], grasps: str,
                 cameras: tuple) -> None:
        listed = (read_manifest(run, "generate") or {}).get("outputs", {}).get("recorded")
        self.items = items
        self.records = (SearchRecords(run.generate.recorded, listed)
                        if listed is not None and grasps == "all" and not cameras else None)

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self._with(item) for item in self.items[index]]
        return self._with(self.items[index])

    def _with(self, item: tuple) -> tuple:
        key, cell, genome = item
        return key, cell, genome, None if self.records is None else self.records.get(key)


def replay_candidates(run: RunDir, grasps: str, cameras: tuple = ()) -> WithRecords:
    """(key, cell, genome, recorded) of every grasp to replay: each success-archive elite
    (key: its cell), or every distinct successful genome the search found (key: its
    evaluation); ``recorded``: see :class:`WithRecords`.

    Raises:
        UserError: the archive or the successes file is missing or damaged.
    """
    outputs = (read_manifest(run, "generate") or {}).get("outputs", {})
    if grasps == "elites":
        frame = checked_csv(run.generate.success_archive,
                            compat.recorded_archive_hash(outputs), outputs.get("success_cells"))
        keys = frame["cell"]
    else:
        frame = checked_csv(run.generate.successes, outputs.get("successes_sha256"),
                            outputs.get("successes"))
        keys = frame["evaluation"]
    genes = frame[[c for c in frame.columns if c.startswith("gene_")]].to_numpy()
    items, seen = [], set()
    for key, cell, genome in zip(keys.astype(int), frame["cell"].astype(int), genes,
                                 strict=True):
        # The same genome found twice is one demonstration (elites are one per cell already).
        if grasps == "elites" or genome.tobytes() not in seen:
            seen.add(genome.tobytes())
            items.append((int(key), int(cell), genome))
    return WithRecords(run, items, grasps, cameras)


def search_closing(run: RunDir) -> str:
    """What closed the hand in the search's evaluations (``pipeline.sim.fidelity.CLOSINGS``):
    replay validates every grasp under the same rule."""
    return ((read_manifest(run, "generate") or {}).get("config", {}).get("closing")
            or "touch")


def screen_verdict(run: RunDir, summary: dict) -> str | None:
    """What the replay's ``summary`` says of the search: how many successes of a reduced-fidelity
    screen did not hold at full fidelity, or a warning that a full-fidelity search's successes
    did not all reproduce (evaluation is meant to be deterministic); None: nothing to say."""
    screen = ((read_manifest(run, "generate") or {}).get("config", {})
              .get("fidelity") or {}).get("name", "full")
    rate = summary["reproduction_rate"]
    if screen != "full" and summary["candidates"] > summary["reproduced"]:
        return (f"replay: {summary['candidates'] - summary['reproduced']} successes of the "
                f"search's {screen} screen did not hold at full fidelity and were dropped")
    if rate is not None and rate < 0.99:
        return ("replay: WARNING reproduction below 99 % — evaluation is meant to be "
                "deterministic")
    return None
