"""What a run folder delivered, as a sweep's row says it: why an object shipped few grasps."""

from __future__ import annotations

from pipeline.cli import main
from pipeline.core.run_results import FEW_GRASPS, run_results, why_few, why_nothing
from tests import meshes

#: the numbers of the held-out large marker (kuka_wsg50, budget 1,500), as run_results reads them
MARKER = {"validated_grasps": 1, "evaluations": 1500, "search_successes": 1, "search_cells": 1,
          "touched_ratio": 0.596, "first_success_at": 1424, "candidates": 1, "reproduced": 1,
          "resting_height": 0.02544}


def test_few_grasps_are_explained_in_measured_numbers():
    said = why_few(MARKER)
    assert said == ("1 validated grasp (fewer than 50): the search touched the object in 60% of "
                    "its 1500 evaluations and lifted it in 0.07% (1 success in 1 cell, the first "
                    "at evaluation 1424); 1 of 1 held when replayed at full fidelity; the object "
                    "stands 2.5 cm high; at this run's rate 50 would need a --budget of about "
                    "75000")


def test_enough_grasps_or_an_unfinished_run_need_no_reason():
    assert why_few({**MARKER, "validated_grasps": FEW_GRASPS}) is None
    assert why_few({**MARKER, "validated_grasps": None}) is None


def test_no_grasp_is_explained_as_before():
    nothing = {**MARKER, "validated_grasps": 0, "search_successes": 0}
    assert why_few(nothing) == why_nothing(nothing)
    assert "found no grasp in 1500 evaluations" in why_few(nothing)


def test_an_older_manifest_without_the_searchs_shares_still_says_how_many():
    older = {**MARKER, "validated_grasps": 12, "search_successes": 20, "search_cells": 9,
             "touched_ratio": None, "first_success_at": None, "resting_height": None}
    assert why_few(older) == ("12 validated grasps (fewer than 50): the search lifted the object "
                              "in 20 of 1500 evaluations (20 successes in 9 cells); 1 of 1 held "
                              "when replayed at full fidelity; at this run's rate 50 would need "
                              "a --budget of about 6300")


def test_ingests_warning_of_few_fitting_pinches_is_repeated():
    warned = {**MARKER, "few_pinches": "only 0.6% of large_marker's pinches fit"}
    assert why_few(warned).endswith("2.5 cm high; only 0.6% of large_marker's pinches fit; at "
                                    "this run's rate 50 would need a --budget of about 75000")


def test_the_ingest_stage_records_its_warning_for_the_sweeps_row(tmp_path):
    rod = meshes.box(tmp_path, (0.12, 0.02, 0.02), name="rod.stl")
    run_dir = tmp_path / "run"
    assert main(["ingest", "--robot", "kuka_wsg50", "--object", str(rod),
                 "--run-dir", str(run_dir)]) == 0
    warning = run_results(run_dir)["few_pinches"]
    assert warning.startswith("only 8.3% of rod's pinches (two opposite faces) fit kuka_wsg50's")
