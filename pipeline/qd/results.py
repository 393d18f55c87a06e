"""Evaluation results as arrays, in the order the genomes were asked for."""

from __future__ import annotations

from dataclasses import dataclass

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
