"""Evaluation results as arrays, in the order the genomes were asked for."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from pipeline.sim.evaluation import EvalResult


@dataclass(frozen=True)
class Batch:
    genomes: np.ndarray  #: (n, genome_size)
    eligible: np.ndarray  #: touched and valid: only these have a descriptor in the archives
    descriptors: np.ndarray  #: (n, 3); NaN where not eligible
    success: np.ndarray
    fitness: np.ndarray
    invalid: np.ndarray
    sim_steps: np.ndarray

    @classmethod
    def from_results(cls, genomes: np.ndarray, results: list[EvalResult]) -> Batch:
        """The batch of ``results`` (one per row of ``genomes``, in order)."""
        eligible = np.array([r.touched and r.valid for r in results], dtype=bool)
        descriptors = np.full((len(results), 3), np.nan)
        for i, r in enumerate(results):
            if eligible[i]:
                descriptors[i] = r.descriptor
        return cls(np.asarray(genomes, float), eligible, descriptors,
                   np.array([r.success for r in results], dtype=bool),
                   np.array([r.fitness for r in results], dtype=float),
                   np.array([not r.valid for r in results], dtype=bool),
                   np.array([r.sim_steps for r in results], dtype=np.int64))

    def __len__(self) -> int:
        return len(self.genomes)

    def concat(self, other: Batch) -> Batch:
        """This batch's rows followed by ``other``'s."""
        return Batch(*(np.concatenate([getattr(self, f.name), getattr(other, f.name)])
                       for f in fields(Batch)))

    def take(self, rows: np.ndarray) -> Batch:
        """The batch of ``rows`` (indices or a mask), in that order."""
        return Batch(*(getattr(self, f.name)[rows] for f in fields(Batch)))

    def to_dict(self) -> dict[str, np.ndarray]:
        """The batch's arrays by field name (plain data for state files)."""
        return {f.name: getattr(self, f.name) for f in fields(Batch)}

    @classmethod
    def from_dict(cls, data: dict) -> Batch:
        """The batch ``to_dict`` gave.

        Raises:
            ValueError: a field is missing, not an array, or of another length.
        """
        names = [f.name for f in fields(Batch)]
        if set(data) != set(names):
            raise ValueError(f"batch fields {sorted(data)}, expected {sorted(names)}")
        arrays = [data[name] for name in names]
        if not all(isinstance(a, np.ndarray) for a in arrays) or \
                len({len(a) for a in arrays}) != 1:
            raise ValueError("batch fields must be arrays of one length")
        return cls(*arrays)
