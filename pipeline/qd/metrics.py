"""The paper's evaluation framework: every evaluation of any method goes to the outcome archive.

A_o = cells reached by eligible evaluations; A_s = cells of A_o holding a success. Coverage is
filled cells over *all* cells (15,000; the reference code divided by the wrong number).
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np
from ribs.archives import GridArchive

from pipeline.qd.archives import archive_objective, n_cells, success_elites
from pipeline.qd.results import Batch
from pipeline.qd.ribs_state import archive_state, load_archive_state

TOP_N = 10


@dataclass
class Tracker:
    """Outcome archive plus running counters; ``row()`` is one line of the metrics table."""

    outcome: GridArchive
    evaluations: int = 0
    touched: int = 0
    successes: int = 0
    invalid: int = 0
    first_success_at: int | None = None
    top: list = field(default_factory=list)  #: min-heap of the TOP_N best fitnesses
    #: Every successful evaluation in the order found: (evaluation number, genome, descriptor,
    #: fitness). Not only each cell's elite: each one can become a demonstration.
    found: list = field(default_factory=list)

    def add(self, batch: Batch) -> None:
        """Count ``batch`` and offer its eligible evaluations to the outcome archive."""
        mask = batch.eligible
        if mask.any():
            self.outcome.add(batch.genomes[mask],
                             archive_objective(batch.success[mask], batch.fitness[mask]),
                             batch.descriptors[mask], success=batch.success[mask],
                             fitness=batch.fitness[mask])
        for i in range(len(batch)):
            self.evaluations += 1
            if batch.success[i]:
                self.successes += 1
                self.found.append((self.evaluations, batch.genomes[i].copy(),
                                   batch.descriptors[i].copy(), float(batch.fitness[i])))
                if self.first_success_at is None:
                    self.first_success_at = self.evaluations
                heapq.heappush(self.top, float(batch.fitness[i]))
                if len(self.top) > TOP_N:
                    heapq.heappop(self.top)
        self.touched += int(mask.sum())
        self.invalid += int(batch.invalid.sum())

    def state_dict(self) -> dict:
        """The outcome archive and counters as plain data."""
        found = self.found_arrays()
        return {"outcome": archive_state(self.outcome), "evaluations": self.evaluations,
                "touched": self.touched, "successes": self.successes, "invalid": self.invalid,
                "first_success_at": self.first_success_at, "top": list(self.top),
                **{f"found_{key}": value for key, value in found.items()}}

    def load_state_dict(self, state: dict) -> None:
        """Continue from ``state_dict()``'s data (into a tracker with an empty outcome archive).

        Raises:
            StateError: a malformed state.
        """
        load_archive_state(self.outcome, state["outcome"])
        for name in ("evaluations", "touched", "successes", "invalid"):
            setattr(self, name, int(state[name]))
        first = state["first_success_at"]
        self.first_success_at = None if first is None else int(first)
        self.top = [float(f) for f in state["top"]]
        if "found_at" in state:  # checkpoints of the first npz format did not keep them
            self.found = [(int(at), np.asarray(g, float), np.asarray(d, float), float(f))
                          for at, g, d, f in zip(state["found_at"], state["found_genomes"],
                                                 state["found_descriptors"],
                                                 state["found_fitness"], strict=True)]

    def found_arrays(self) -> dict:
        """``found`` as arrays: at (n,), genomes (n, genome size), descriptors (n, 3), fitness."""
        size = self.outcome.solution_dim
        return {"at": np.array([f[0] for f in self.found], dtype=np.int64),
                "genomes": np.array([f[1] for f in self.found], float).reshape(-1, size),
                "descriptors": np.array([f[2] for f in self.found], float).reshape(-1, 3),
                "fitness": np.array([f[3] for f in self.found], float)}

    def row(self) -> dict:
        """The metrics now: coverages, QD-score of A_s, ratios, top-10 (JSON values)."""
        cells = n_cells(self.outcome)
        a_s = success_elites(self.outcome)
        top = sorted(self.top, reverse=True)
        return {
            "evaluations": self.evaluations,
            "cvg_outcome": len(self.outcome) / cells,
            "cvg_success": len(a_s["fitness"]) / cells,
            "qd_score_success": float(np.sum(a_s["fitness"])),
            "outcome_ratio": self.touched / max(self.evaluations, 1),
            "success_ratio": self.successes / max(self.evaluations, 1),
            "successes": self.successes,
            "invalid": self.invalid,
            "first_success_at": self.first_success_at,
            # Mean of the (at most ten) successes found so far. The study's top-10 fitness
            # counts missing ones as 0 instead and computes it from "top10"; this column
            # stays as it is so runs kept by earlier versions remain comparable byte for byte.
            "top10_mean": float(np.mean(top)) if top else 0.0,
            "top10": ";".join(f"{f:.6f}" for f in top),
        }
