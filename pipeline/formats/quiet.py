"""Quiet exports: third-party progress bars, log chatter and warnings off while writing.

Hugging Face ``datasets`` prints a ``Map:`` progress bar per episode when lerobot saves it, and
lerobot, ``datasets`` and numpy warn about conversions we do on purpose; none of it helps a
user watching ``make dataset``. The export shows one progress bar of its own instead.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

#: Libraries whose warnings and INFO logs the export silences (regex on the warning's module).
THIRD_PARTY = r"(datasets|lerobot|huggingface_hub|torch|torchvision|pyarrow|PIL|h5py|numpy)"
LOGGERS = ("datasets", "huggingface_hub", "lerobot", "torch", "PIL", "fsspec", "urllib3")


@contextmanager
def quiet_third_party() -> Iterator[None]:
    """Within the block: no ``datasets``/``huggingface_hub`` progress bars, third-party
    warnings ignored, their loggers (and the root logger lerobot logs through) at WARNING."""
    from huggingface_hub.utils import (
        are_progress_bars_disabled,
        disable_progress_bars,
        enable_progress_bars,
    )

    import datasets

    bars_on = datasets.is_progress_bar_enabled()
    hub_bars_on = not are_progress_bars_disabled()
    loggers = [logging.getLogger(name) for name in (None, *LOGGERS)]
    levels = [logger.level for logger in loggers]
    datasets.disable_progress_bars()
    disable_progress_bars()
    for logger in loggers:
        logger.setLevel(max(logger.getEffectiveLevel(), logging.WARNING))
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", module=THIRD_PARTY + r"(\.|$)")
            yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)
        if bars_on:
            datasets.enable_progress_bars()
        if hub_bars_on:
            enable_progress_bars()
