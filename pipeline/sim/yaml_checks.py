"""Composable checks of a YAML description: ``check(value, path, errors)`` appends
``"path: what is wrong"`` to ``errors``. The robot schema (``robot_schema``) and each hand
family (``pipeline.sim.hands``) are built from these.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from typing import Any

Check = Callable[[Any, str, list], None]


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def number(*, gt: float | None = None, ge: float | None = None,
           integer: bool = False) -> Check:
    """A finite number (an integer if ``integer``), above ``gt`` / at least ``ge``."""
    def check(value, path, errors):
        if integer and not (isinstance(value, int) and not isinstance(value, bool)):
            errors.append(f"{path}: must be an integer, got {value!r}")
        elif not _is_number(value) or not math.isfinite(value):
            errors.append(f"{path}: must be a finite number, got {value!r}")
        elif gt is not None and not value > gt:
            errors.append(f"{path}: must be > {gt}, got {value}")
        elif ge is not None and not value >= ge:
            errors.append(f"{path}: must be ≥ {ge}, got {value}")
    return check


def vector(length: int | None = None, item: Check | None = None, min_length: int = 1) -> Check:
    """A list of ``length`` items (at least ``min_length``), each passing ``item`` (a number
    by default)."""
    item = item or number()

    def check(value, path, errors):
        if not isinstance(value, list):
            errors.append(f"{path}: must be a list, got {value!r}")
            return
        if length is not None and len(value) != length:
            errors.append(f"{path}: must have {length} entries, got {len(value)}")
        elif len(value) < min_length:
            errors.append(f"{path}: must have at least {min_length} entries, got {len(value)}")
        for i, entry in enumerate(value):
            item(entry, f"{path}[{i}]", errors)
    return check


def text(choices: tuple[str, ...] | None = None) -> Check:
    def check(value, path, errors):
        if not isinstance(value, str) or not value:
            errors.append(f"{path}: must be a non-empty string, got {value!r}")
        elif choices is not None and value not in choices:
            errors.append(f"{path}: must be one of {', '.join(choices)}, got {value!r}")
    return check


def boolean(value, path, errors) -> None:
    if not isinstance(value, bool):
        errors.append(f"{path}: must be true or false, got {value!r}")


def nullable(inner: Check) -> Check:
    def check(value, path, errors):
        if value is not None:
            inner(value, path, errors)
    return check


def either(*options: Check, what: str) -> Check:
    """The first of ``options`` that accepts the value; otherwise ``what`` it must be."""
    def check(value, path, errors):
        for option in options:
            trial: list = []
            option(value, path, trial)
            if not trial:
                return
        errors.append(f"{path}: must be {what}, got {value!r}")
    return check


def table(key: Check, value: Check, min_length: int = 1) -> Check:
    """A mapping of free keys (finger joints, joint names) to values."""
    def check(data, path, errors):
        if not isinstance(data, dict) or len(data) < min_length:
            errors.append(f"{path}: must be a mapping with at least {min_length} entries, got "
                          f"{data!r}")
            return
        for k, v in data.items():
            key(k, f"{path} key", errors)
            value(v, f"{path}.{k}", errors)
    return check


def mapping(required: Mapping[str, Check], optional: Mapping[str, Check] | None = None) -> Check:
    """A block with known keys: each required one present, unknown ones refused (with the
    nearest known name)."""
    optional = optional or {}
    known = {**required, **optional}

    def check(data, path, errors):
        where = f"{path}: " if path else ""
        if not isinstance(data, dict):
            errors.append(f"{where}must be a mapping, got {data!r}")
            return
        missing = [k for k in required if k not in data]
        if missing:
            errors.append(f"{where}missing {', '.join(missing)}")
        for k, v in data.items():
            sub = f"{path}.{k}" if path else str(k)
            if k not in known:
                close = difflib.get_close_matches(str(k), list(known), n=1)
                errors.append(f"{sub}: unknown key" + (f" (did you mean {close[0]}?)"
                                                       if close else ""))
            else:
                known[k](v, sub, errors)
    return check


INDEX = number(integer=True, ge=0)  #: a joint or link index
LINK = number(integer=True, ge=-1)  #: a link index, -1 the base
VEC3 = vector(3)
