"""The contract every pipeline stage fulfils, and the context a stage runs in.

A stage (modelled on datatrove's ``PipelineStep`` and pyribs' emitter base) has a name, the
stages it requires, command-line arguments, a typed, frozen config built and validated once from
those arguments (``configure``), the settings its manifest records (``settings``: what a rerun
compares to decide whether the outputs are current), and ``run(config, context)``. The optional
hooks have defaults. Stages never import each other: they meet through the run directory, and
only the command-line entry point knows the concrete stages (``pipeline.stages.STAGES``).
"""

from __future__ import annotations

import argparse
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from pipeline.core.rundir import RunDir, StageFolder


@dataclass(frozen=True)
class Execution:
    """Where evaluations run. Results never depend on these, so no manifest records them."""

    executor: str = "processes"
    workers: int | None = None  #: None: one per core
    scheduler: str | None = None  #: Dask scheduler address; None: a local cluster


@dataclass(frozen=True)
class StageContext:
    """What a running stage may use besides its config: the run directory, which stages the
    user forced to rerun, a logger, and the stage registry (for upstream identities)."""

    run: RunDir
    force: frozenset[str] = frozenset()
    log: Callable[[str], None] = print
    stages: Mapping[str, Stage] = field(default_factory=dict)

    def forced(self, name: str) -> bool:
        return name in self.force


class Stage(ABC):
    """One step of the pipeline. Subclasses set ``name``, ``help`` and ``requires`` and
    implement ``add_arguments``, ``configure`` and ``run``."""

    name: ClassVar[str]
    help: ClassVar[str]
    requires: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Add this stage's own flags (the common --robot/--object/--run-dir are the CLI's)."""

    @abstractmethod
    def configure(self, args: argparse.Namespace) -> Any:
        """The stage's frozen config from parsed arguments.

        Raises:
            UserError: a bad setting (checked for every stage before the first one runs).
        """

    @abstractmethod
    def run(self, config: Any, context: StageContext) -> dict:
        """Do the work into ``self.folder(context.run)``; returns the manifest's ``outputs``."""

    def folder(self, run: RunDir) -> StageFolder:
        return run.stage(self.name)

    @abstractmethod
    def settings(self, config: Any, run: RunDir) -> dict:
        """What the manifest records and a rerun compares: the results' settings (never where
        or how they ran: no ``Execution``), as JSON-able values, with a ``*_sha256`` key for
        every input file's content."""

    def outputs(self, config: Any, run: RunDir) -> list[Path]:
        """Files a finished run left; one missing means the stage runs again."""
        return []

    def stale(self, config: Any, run: RunDir) -> list[str]:
        """Why a finished run's outputs cannot be reused (missing, or changed since the stage
        wrote them); empty when they can. The default checks that ``outputs`` exist."""
        return [f"{p} is missing" for p in self.outputs(config, run) if not Path(p).exists()]

    def preflight(self, config: Any, context: StageContext) -> None:
        """Checks that need the run folder, made for every stage of a command before the first
        one runs (a destination that will be refused must be refused before the search).

        Raises:
            UserError: the stage would refuse to run.
        """
        return None

    def identity(self, run: RunDir) -> str | None:
        """What downstream stages were made from; None: the manifest's config hash."""
        return None

    def normalize(self, settings: dict) -> dict:
        """An older manifest's settings as this code writes them (see ``pipeline.core.compat``)."""
        return settings

    def continues(self, previous: dict, current: dict, config: Any,
                  context: StageContext) -> bool:
        """Whether a finished run with ``previous`` settings may be continued under ``current``
        instead of being refused (generate --extend)."""
        return False
