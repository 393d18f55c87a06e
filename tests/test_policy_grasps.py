"""Which grasps a policy dataset re-targets: the cell and screen choices of
``benchmarks/policy_grasps.py`` (the simulation they feed is tested elsewhere)."""

import numpy as np

from benchmarks.policy_grasps import Grasp, best_cell, screen_candidates


def _grasp(evaluation: int, cell: int, robustness: float) -> Grasp:
    return Grasp(evaluation, cell, robustness, fitness=0.0, genome=np.zeros(3))


# most robust first, as ``validated`` returns them
GRASPS = [_grasp(1, 10, 1.0), _grasp(2, 20, 0.9), _grasp(3, 20, 0.9), _grasp(4, 10, 0.5),
          _grasp(5, 30, 0.4), _grasp(6, 20, 0.3), _grasp(7, 30, 0.3), _grasp(8, 10, 0.2)]


def test_best_cell_prefers_full_cells_then_the_best_k_on_average():
    by_robustness = best_cell(GRASPS, 2, lambda g: g.robustness)
    assert [g.evaluation for g in by_robustness] == [2, 3]  # 0.9 on average against 0.75
    # a cell short of k grasps loses to any full one, however good its grasps
    lone = [_grasp(9, 40, 1.0), *GRASPS]
    assert [g.evaluation for g in best_cell(lone, 2, lambda g: g.robustness)] == [2, 3]
    transfer = {1: 0.5, 2: 0.25, 3: 0.25, 4: 1.0, 5: 1.0, 6: 0.0, 7: 0.875, 8: 0.0}
    chosen = best_cell(GRASPS, 2, lambda g: transfer[g.evaluation])
    assert [g.evaluation for g in chosen] == [5, 7]  # cell 30: 0.94 against 0.75 and 0.25


def test_screen_candidates_takes_whole_cells_most_robust_first():
    assert [g.evaluation for g in screen_candidates(GRASPS, 2, 3, one_cell=False)] == [1, 2, 3]
    # cells 20 (0.9), 10 (0.75), 30 (0.35); 5 grasps hold two whole cells of 2
    chosen = screen_candidates(GRASPS, 2, 5, one_cell=True)
    assert [g.evaluation for g in chosen] == [2, 3, 1, 4]
    # fewer than one cell's k: the first cell all the same
    assert [g.evaluation for g in screen_candidates(GRASPS, 3, 2, one_cell=True)] == [2, 3, 6]
    # no cell holds k: the fullest one
    assert [g.evaluation for g in screen_candidates(GRASPS, 4, 8, one_cell=True)] == [1, 4, 8]


def test_the_tilt_filter_is_the_angle_from_straight_down_and_narrows_the_top_family():
    from pipeline.seeding.families import approach_directions, classify, tilt_degrees
    from pipeline.sim.robot_config import load_robot_config

    directions = np.array([[0, 0, -1], [1, 0, -1], [0, 1, 0], [0, 0, 2]], float)
    assert np.allclose(tilt_degrees(directions), [0, 45, 90, 180])
    cfg = load_robot_config("kuka_wsg50")
    genomes = np.random.default_rng(0).uniform(-1, 1, (400, cfg.genome_size))
    found = approach_directions(genomes, cfg)
    tilt, top = tilt_degrees(found), classify(found, None) == 0
    assert np.array_equal(top, tilt <= 30.0)  # "top" is a tilt of at most 30°
    assert 0 < np.sum(tilt <= 10.0) < np.sum(top)  # a tighter limit keeps some, not all
