"""The search's own rollouts of its successes, kept so that replay need not simulate them again.

A success found at the paper's physics (full solver iterations) is what replay's validation
would simulate: the same world, genome and closing rule give the same result and trajectory,
bit for bit (``tests/stages/test_replay_reuse.py``). Early stops do not change that: ``exact``
never ends a touched rollout, and ``outcome`` ends one only once success is impossible
(``pipeline.sim.stopping``), so a success always runs to its end. What it saves: one of the
four simulations per grasp that the fast protocol's replay spends (``benchmarks/record_cost.py``
measured recording at 1.7 % of search CPU).

Generate records the successes of a search whose fidelity is ``outcome`` (the fast protocol's;
the paper's protocol, at ``full``, keeps its files as they were), and writes each generation's
as one state file (``pipeline.qd.state``: data, never code) in ``generate/recorded/`` before
that generation can be checkpointed; a search that starts or resumes first removes the files
past its checkpoint. The manifest lists every file with its hash, and replay reads a grasp's
record only from a listed file that still matches; without them it simulates.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.objects.catalogue import file_sha256
from pipeline.qd.state import StateError, pack, unpack
from pipeline.sim.fidelity import FULL_SOLVER_ITERATIONS, Fidelity
from pipeline.util.atomic import write_bytes
from pipeline.util.errors import UserError


def records_successes(fidelity: Fidelity) -> bool:
    """Whether a search at ``fidelity`` keeps its successes' rollouts for replay."""
    return fidelity.solver_iterations == FULL_SOLVER_ITERATIONS and fidelity.stopping == "outcome"


def _path(folder: Path, first: int) -> Path:
    return Path(folder) / f"{first:09d}.npz"


def write_generation(folder: Path, first: int, results: list) -> None:
    """Write the successes among ``results`` (evaluations ``first``, ``first + 1``, …, each an
    ``EvalResult`` carrying its trajectory) as one file; nothing when none succeeded."""
    kept = [(first + i, r) for i, r in enumerate(results) if r.success]
    if not kept:
        return
    Path(folder).mkdir(parents=True, exist_ok=True)
    write_bytes(_path(folder, first), pack({
        "evaluations": np.array([e for e, _ in kept], dtype=np.int64),
        "results": [r.to_dict() for _, r in kept],
        "trajectories": [r.trajectory for _, r in kept]}, compress=True))


def prune(folder: Path, evaluations: int) -> None:
    """Remove what a search at ``evaluations`` has not reached: files of later generations
    (written before an interrupt cut their checkpoint) and temporary files."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    for path in folder.iterdir():
        if not (path.suffix == ".npz" and path.stem.isdigit() and int(path.stem) <= evaluations):
            path.unlink()


def listing(folder: Path) -> dict[str, str]:
    """File name → SHA-256 of every record file: what generate's manifest records."""
    folder = Path(folder)
    return {p.name: file_sha256(p) for p in sorted(folder.glob("*.npz"))} if folder.is_dir() \
        else {}


class SearchRecords:
    """Evaluation number → (result dict, trajectory) of the successes ``listed`` in generate's
    manifest, read from ``folder`` one file at a time, each checked against its hash first."""

    def __init__(self, folder: Path, listed: dict[str, str]) -> None:
        self.folder, self.listed = Path(folder), dict(listed)
        # Generations are disjoint ranges named by their first evaluation.
        self._starts = sorted(int(Path(name).stem) for name in self.listed)
        self._open: tuple[int, dict] | None = None

    def get(self, evaluation: int) -> tuple[dict, dict] | None:
        """The record of ``evaluation``, or None where the search kept none.

        Raises:
            UserError: a listed file is missing, damaged or not the one generate wrote.
        """
        i = int(np.searchsorted(self._starts, evaluation, side="right")) - 1
        if i < 0:
            return None
        start = self._starts[i]
        if self._open is None or self._open[0] != start:
            self._open = (start, self._read(_path(self.folder, start)))
        return self._open[1].get(evaluation)

    def _read(self, path: Path) -> dict[int, tuple[dict, dict]]:
        damaged = UserError(f"{path} is not the file generate wrote (missing, edited or "
                            f"damaged); pass --force generate to search again")
        if not path.is_file() or file_sha256(path) != self.listed[path.name]:
            raise damaged
        try:
            tree = unpack(path.read_bytes())
            return {int(e): (result, trajectory) for e, result, trajectory in
                    zip(tree["evaluations"], tree["results"], tree["trajectories"], strict=True)}
        except (StateError, KeyError, TypeError, ValueError):
            raise damaged from None
