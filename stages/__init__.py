"""Pipeline stages: thin classes that read run-directory inputs, call ``pipeline``, write outputs.

Each implements ``pipeline.stage.Stage``. Stages never import each other; they meet through the
run directory. ``STAGES`` lists them in pipeline order; only the command-line entry point
(``pipeline.cli``) imports this registry.
"""

from __future__ import annotations

from stages.difficulty import Difficulty
from stages.export import Export
from stages.generate import Generate
from stages.ingest import Ingest
from stages.replay import Replay

STAGES = (Ingest(), Difficulty(), Generate(), Replay(), Export())
BY_NAME = {stage.name: stage for stage in STAGES}
