"""The stage runner: skip what is current, rerun what an upstream change made stale, refuse
what another config made."""

from __future__ import annotations

import json

import pytest

from pipeline.core.rundir import RunDir
from pipeline.core.stage import Stage, StageContext


class _ToyStage(Stage):
    """A stage whose config is a dict and whose run records what it was given."""

    def __init__(self, name: str, requires: tuple[str, ...] = (), settings=None) -> None:
        self.name, self.help, self.requires, self.calls = name, name, requires, []
        self._settings = settings or (lambda config: config)

    def add_arguments(self, parser) -> None:
        pass

    def configure(self, args):
        return dict(vars(args))

    def settings(self, config, run) -> dict:
        return self._settings(config)

    def run(self, config, context) -> dict:
        self.calls.append(config)
        return {}


def test_a_stage_whose_input_changed_reruns_instead_of_refusing(tmp_path):
    from pipeline.core.runner import run_stage
    from pipeline.util.errors import UserError

    # a tuple, as in the replay stage's options: it reloads from the manifest as a list
    stage = _ToyStage("toy", settings=lambda c: {"k": c["k"], "cameras": ("front",),
                                                 "input_sha256": c["sha"]})
    context = StageContext(RunDir(tmp_path), log=print)
    run_stage(stage, {"k": 1, "sha": "a"}, context)
    run_stage(stage, {"k": 1, "sha": "a"}, context)  # up to date
    run_stage(stage, {"k": 1, "sha": "b"}, context)  # upstream reran
    assert [c["sha"] for c in stage.calls] == ["a", "b"]
    # a user choice changed too
    with pytest.raises(UserError, match="input_sha256 changed; k: 1 → 2"):
        run_stage(stage, {"k": 2, "sha": "c"}, context)


def test_manifests_from_before_input_hashes_were_recorded_stay_current(tmp_path):
    from pipeline.core.runner import run_stage

    upstream = _ToyStage("up")
    stage = _ToyStage("down", requires=("up",))
    context = StageContext(RunDir(tmp_path), log=print,
                           stages={"up": upstream, "down": stage})
    run_stage(upstream, {"k": 1}, context)
    run_stage(stage, {"k": 1}, context)
    path = tmp_path / "down" / "manifest.json"
    manifest = json.loads(path.read_text())
    assert manifest["config"]["upstream_sha256"]
    del manifest["config"]["upstream_sha256"]  # as the previous version wrote it
    path.write_text(json.dumps(manifest))
    run_stage(stage, {"k": 1}, context)
    assert len(stage.calls) == 1  # not rerun: hours of search are not thrown away by an upgrade
    run_stage(upstream, {"k": 2}, StageContext(RunDir(tmp_path), frozenset({"up"}), print,
                                               context.stages))
    run_stage(stage, {"k": 1}, context)
    assert len(stage.calls) == 1  # still unknown what it was made from: kept, as before
