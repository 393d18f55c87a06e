"""Where things live: the repository's configs, the asset cache and the offline asset mirror."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO_ROOT / "configs"


def cache_dir() -> Path:
    """Root of the ingestion cache (``$QDGRASP_CACHE``, default ``~/.cache/qd-grasp``)."""
    root = Path(os.environ.get("QDGRASP_CACHE", Path.home() / ".cache" / "qd-grasp"))
    root.mkdir(parents=True, exist_ok=True)
    return root


def asset_mirror() -> Path | None:
    """The local mirror of official assets (``$QDGRASP_ASSETS``), or None when unset."""
    value = os.environ.get("QDGRASP_ASSETS")
    return Path(value).expanduser().resolve() if value else None
