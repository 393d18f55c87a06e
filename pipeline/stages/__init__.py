"""Pipeline stages: thin classes that read run-directory inputs, call ``pipeline``, write outputs.

Each implements ``pipeline.core.stage.Stage``. Stages never import each other; they meet through the
run directory. ``STAGES`` lists them in pipeline order; only the command-line entry point
(``pipeline.cli``) imports this registry.
"""

from __future__ import annotations

from pipeline.stages.difficulty import Difficulty
from pipeline.stages.export import Export
from pipeline.stages.generate import Generate
from pipeline.stages.ingest import Ingest
from pipeline.stages.replay import Replay

STAGES = (Ingest(), Difficulty(), Generate(), Replay(), Export())
BY_NAME = {stage.name: stage for stage in STAGES}
