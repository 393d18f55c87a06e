"""Difficulty stage: ratios with Wilson intervals, resume after an interrupt."""

from __future__ import annotations

import json

import pytest

from pipeline.cli import main

pytestmark = pytest.mark.slow  # real physics end to end
SMALL = ["--robot", "kuka_wsg50", "--object", "power_drill"]


def test_an_interrupted_difficulty_count_resumes_and_ignores_a_damaged_one(tmp_path, capsys,
                                                                           monkeypatch):
    import pipeline.core.chunks as chunked
    import pipeline.stages.difficulty as stage
    from pipeline.core.executors import make_executor

    run_dir = tmp_path / "r"
    base = ["difficulty", *SMALL[:4], "--n-ed", "8", "--executor", "serial"]
    assert main([*base, "--run-dir", str(tmp_path / "ref")]) == 0  # the reference
    expected = json.loads((tmp_path / "ref" / "difficulty" / "difficulty.json").read_text())
    monkeypatch.setattr(stage, "BATCH", 4)

    def interrupted_on_second_batch(*args):
        inner, calls = make_executor(*args), []
        real = inner.map

        def map_(items):
            calls.append(1)
            if len(calls) == 2:
                raise KeyboardInterrupt
            return real(items)
        inner.map = map_
        return inner

    monkeypatch.setattr(chunked, "make_executor", interrupted_on_second_batch)
    assert main([*base, "--run-dir", str(run_dir)]) == 130
    monkeypatch.setattr(chunked, "make_executor", make_executor)
    partial = run_dir / "difficulty" / "difficulty.partial.json"
    saved = partial.read_text()
    capsys.readouterr()
    assert main([*base, "--run-dir", str(run_dir)]) == 0
    assert "difficulty: resuming at 4/8 genomes" in capsys.readouterr().out
    assert json.loads((run_dir / "difficulty" / "difficulty.json").read_text()) == expected
    assert not partial.exists()
    # A truncated progress file is not trusted: the count starts over, and says so.
    partial.write_text(saved[: len(saved) // 2])
    (run_dir / "difficulty" / "difficulty.json").unlink()  # so that the stage runs again
    assert main([*base, "--run-dir", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "is unreadable" in out and "resuming" not in out
    assert json.loads((run_dir / "difficulty" / "difficulty.json").read_text()) == expected


def test_difficulty_stage_reports_ratios_with_wilson_intervals(tmp_path):
    run_dir = tmp_path / "d"
    assert main(["difficulty", "--robot", "kuka_wsg50", "--object", "mug", "--n-ed", "12",
                 "--executor", "serial", "--run-dir", str(run_dir)]) == 0
    result = json.loads((run_dir / "difficulty" / "difficulty.json").read_text())
    assert result["n_ed"] == 12
    lo, hi = result["eta_o_ci95"]
    assert 0 <= lo <= result["eta_o"] <= hi <= 1
    assert not (run_dir / "difficulty" / "difficulty.partial.json").exists()


def test_the_count_stops_once_the_outcome_ratio_is_precise_enough(tmp_path, monkeypatch):
    import pipeline.stages.difficulty as stage

    monkeypatch.setattr(stage, "BATCH", 4)
    monkeypatch.setattr(stage, "MIN_GENOMES", 4)
    base = ["difficulty", *SMALL, "--n-ed", "12", "--executor", "serial"]

    def result(name: str, *flags: str) -> dict:
        assert main([*base, "--run-dir", str(tmp_path / name), *flags]) == 0
        return json.loads((tmp_path / name / "difficulty" / "difficulty.json").read_text())

    loose = result("loose", "--ed-precision", "0.49")  # 4 genomes give ±0.25 at worst
    assert loose["n_ed"] == 4 and loose["n_ed_asked"] == 12 and loose["ed_precision"] == 0.49
    low, high = loose["eta_o_ci95"]
    assert (high - low) / 2 <= 0.49
    every = result("every", "--ed-precision", "0")
    assert every["n_ed"] == 12 and every["ed_precision"] is None
    paper = result("paper", "--protocol", "paper")
    assert paper["n_ed"] == 12 and paper["ed_precision"] is None  # the paper's: all of them
