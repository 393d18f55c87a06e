"""Progress of a resumable stage: a small JSON file of data, guarded by the config's hash.

Difficulty (counts), replay (grasps committed so far) and anything else that works in chunks
save their progress here after each chunk, atomically. A rerun resumes only from progress made
under the same config hash; progress of another config, of an older format, or a file that is
truncated or not ours is not resumed (the stage starts over and says why).
"""

from __future__ import annotations

import json
from pathlib import Path

from pipeline.util.atomic import write_json

FORMAT = 1


class Progress:
    """The progress file at ``path`` for the config whose hash is ``digest``."""

    def __init__(self, path: Path, digest: str) -> None:
        self.path, self.digest = Path(path), digest

    def load(self, log=print) -> dict | None:
        """The saved progress of this config, or None (nothing saved, or not resumable:
        ``log`` says why)."""
        if not self.path.exists():
            return None
        try:
            saved = json.loads(self.path.read_text())
            ours = saved.get("format") == FORMAT and saved.get("config_hash") == self.digest
        except (OSError, ValueError, AttributeError):
            log(f"{self.path} is unreadable (a crash while writing it?); starting over")
            return None
        if not ours:
            log(f"{self.path} is progress of another config or object; starting over")
            return None
        return saved["state"]

    def save(self, state: dict) -> None:
        """Save ``state`` (JSON-able) atomically under this config's hash."""
        write_json(self.path, {"format": FORMAT, "config_hash": self.digest, "state": state})

    def clear(self) -> None:
        """Remove the progress file (the stage finished, or starts over)."""
        self.path.unlink(missing_ok=True)
