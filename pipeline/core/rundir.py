"""The run folder: one object that names every file a run writes, stage by stage.

``run.generate.success_archive`` instead of ``run_dir / "generate" / "success_archive.csv"``
spelled out by hand: the layout lives here, and nowhere else. ::

    <run-dir>/     attempts.jsonl (every command's cost, pipeline.core.attempts)
      ingest/      object.json                          manifest.json
      difficulty/  difficulty.json  difficulty.partial.json    manifest.json
      generate/    metrics.csv  outcome_archive.csv  success_archive.csv  successes.csv
                   summary.json  recorded/ (pipeline.core.search_records)
                   checkpoint (pipeline.qd.generation)  manifest.json
      replay/      grasps.h5  .grasps.h5.chunks/  .grasps.h5.progress.json  summary.json
                   manifest.json
      export/      manifest.json (the dataset itself lives outside: datasets/<robot>/<object>)

Every stage folder ends with ``manifest.json``, written last by the runner.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

MANIFEST = "manifest.json"


@dataclass(frozen=True)
class StageFolder:
    """A stage's folder of the run directory."""

    path: Path

    @property
    def manifest(self) -> Path:
        return self.path / MANIFEST


@dataclass(frozen=True)
class IngestFolder(StageFolder):
    @property
    def object(self) -> Path:
        """The ingested object's manifest (mesh, URDF, mass, resting pose)."""
        return self.path / "object.json"


@dataclass(frozen=True)
class DifficultyFolder(StageFolder):
    @property
    def result(self) -> Path:
        return self.path / "difficulty.json"

    @property
    def partial(self) -> Path:
        """Counts so far; a rerun of the same config resumes from them."""
        return self.path / "difficulty.partial.json"


@dataclass(frozen=True)
class GenerateFolder(StageFolder):
    @property
    def metrics(self) -> Path:
        return self.path / "metrics.csv"

    @property
    def outcome_archive(self) -> Path:
        return self.path / "outcome_archive.csv"

    @property
    def success_archive(self) -> Path:
        return self.path / "success_archive.csv"

    @property
    def successes(self) -> Path:
        """Every successful evaluation, in the order found (each cell's elite and the rest)."""
        return self.path / "successes.csv"

    @property
    def summary(self) -> Path:
        return self.path / "summary.json"

    @property
    def recorded(self) -> Path:
        """The successes' own rollouts, one file per generation (``core.search_records``)."""
        return self.path / "recorded"

    @property
    def checkpoint(self) -> Path:
        from pipeline.qd.generation import CHECKPOINT

        return self.path / CHECKPOINT

    @property
    def outputs(self) -> tuple[Path, ...]:
        return (self.metrics, self.outcome_archive, self.success_archive, self.successes,
                self.summary)


@dataclass(frozen=True)
class ReplayFolder(StageFolder):
    @property
    def grasps(self) -> Path:
        """Every reproduced grasp: trajectory, genome, fitness, robustness (HDF5)."""
        return self.path / "grasps.h5"

    @property
    def chunks(self) -> Path:
        """Grasps so far, one HDF5 file per committed chunk; a rerun of the same config resumes
        from them (``pipeline.validation.grasps_file``)."""
        return self.path / f".{self.grasps.name}.chunks"

    @property
    def partial(self) -> Path:
        """The one partial file of older versions: never resumed, deleted by a fresh start."""
        return self.path / f".{self.grasps.name}.partial"

    @property
    def progress(self) -> Path:
        """How far the partial file got (``pipeline.core.resume``)."""
        return self.path / f".{self.grasps.name}.progress.json"

    @property
    def summary(self) -> Path:
        return self.path / "summary.json"


class RunDir:
    """A run directory and the files of its stages."""

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root)
        self.ingest = IngestFolder(self.root / "ingest")
        self.difficulty = DifficultyFolder(self.root / "difficulty")
        self.generate = GenerateFolder(self.root / "generate")
        self.replay = ReplayFolder(self.root / "replay")
        self.export = StageFolder(self.root / "export")

    def stage(self, name: str) -> StageFolder:
        """The folder of the stage called ``name`` (any name: tests define their own)."""
        folder = getattr(self, name, None)
        return folder if isinstance(folder, StageFolder) else StageFolder(self.root / name)

    @property
    def attempts(self) -> Path:
        """Every command's line: when it ran, its CPU time, how it ended (``core.attempts``)."""
        return self.root / "attempts.jsonl"

    def __repr__(self) -> str:
        return f"RunDir({str(self.root)!r})"

    def __str__(self) -> str:
        return str(self.root)
