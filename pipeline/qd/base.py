"""The contract every QD method keeps: ask for genomes, be told their results, export state.

``Method.ask`` and ``Method.tell`` enforce the call order in this one place (as pyribs'
``Scheduler`` does): ``tell`` without a pending ``ask``, or two ``ask`` in a row, raise. A
batch may be shorter than what was asked (the budget cut the last generation short), never
longer. ``state_dict`` / ``load_state_dict`` export and import everything a method needs to
continue bit for bit, as plain data (see ``pipeline.qd.state``); a subclass whose search
changes raises its ``STATE_VERSION`` so that only its own older checkpoints start over.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from pipeline.qd.results import Batch
from pipeline.qd.state import StateError


class Method(ABC):
    """A QD method behind the ask/tell interface.

    Subclasses implement ``_ask``, ``_tell``, ``_state`` and ``_load_state``, and call
    ``super().__init__(name)``.
    """

    #: Version of the method's search and state layout; raise it when either changes.
    STATE_VERSION: ClassVar[int] = 1

    def __init__(self, name: str) -> None:
        self.name = name
        self.asked = 0  #: genomes of the pending (or last) ask
        self._pending = False

    def ask(self) -> np.ndarray:
        """The next genomes to evaluate, (n, genome_size) in [-1, 1].

        Raises:
            RuntimeError: the previous ask has not been told yet.
        """
        if self._pending:
            raise RuntimeError(f"{self.name}: ask() called twice without tell()")
        genomes = np.asarray(self._ask())
        self._pending, self.asked = True, len(genomes)
        return genomes

    def tell(self, batch: Batch) -> None:
        """Give the method the evaluated genomes of the last ``ask``, in its order (a prefix of
        them when the budget cut the generation short).

        Raises:
            RuntimeError: no ask is pending.
            ValueError: more results than genomes asked.
        """
        if not self._pending:
            raise RuntimeError(f"{self.name}: tell() called without ask()")
        if len(batch) > self.asked:
            raise ValueError(f"{self.name}: told {len(batch)} results for {self.asked} genomes")
        self._pending = False
        self._tell(batch)

    def state_dict(self) -> dict:
        """Everything the method needs to continue exactly, as plain data."""
        return {"name": self.name, "version": self.STATE_VERSION, "asked": self.asked,
                "pending": self._pending, "state": self._state()}

    def load_state_dict(self, state: dict) -> None:
        """Continue from ``state`` (from ``state_dict`` of a method built the same way).

        Raises:
            StateError: another method, another version, or a malformed state.
        """
        if state.get("name") != self.name or state.get("version") != self.STATE_VERSION:
            raise StateError(f"state of {state.get('name')} v{state.get('version')}, not "
                             f"{self.name} v{self.STATE_VERSION}")
        try:
            self._load_state(state["state"])
        except (KeyError, TypeError, IndexError, ValueError) as exc:
            raise StateError(f"{self.name}: malformed state ({type(exc).__name__}: {exc})") \
                from None
        self.asked, self._pending = int(state["asked"]), bool(state["pending"])

    @abstractmethod
    def _ask(self) -> np.ndarray:
        """The next genomes."""

    @abstractmethod
    def _tell(self, batch: Batch) -> None:
        """Learn from the results of the last ``_ask`` (``self.asked`` genomes were asked)."""

    @abstractmethod
    def _state(self) -> dict:
        """The subclass's state as plain data."""

    @abstractmethod
    def _load_state(self, state: dict) -> None:
        """Restore what ``_state`` returned."""


def batch_state(batch: Batch | None) -> dict | None:
    """``batch`` as plain data (None stays None)."""
    return None if batch is None else batch.to_dict()


def load_batch(state: dict | None) -> Batch | None:
    """The batch ``batch_state`` recorded.

    Raises:
        StateError: a malformed batch.
    """
    return None if state is None else Batch.from_dict(state)
