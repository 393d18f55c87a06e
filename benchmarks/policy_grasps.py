"""Which validated grasps of a run a policy dataset re-targets (``benchmarks/policy_from_data.py``).

A policy imitates its demos at poses it was not shown, so a grasp that works at few object poses
caps what it can learn: in the five-object study the top-down grasps of the lemon and the
pudding box transferred to 99-100 % of 50 poses, the apple's and the tomato can's to 43-49 %.
``most_robust`` ranks grasps by their robustness score (small perturbations at the resting
pose); ``most_transferable`` re-targets the robust candidates to a few poses of the default
region first and keeps the ones that grasp at most of them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Grasp:
    evaluation: int  #: the search evaluation that found it
    cell: int  #: its success-archive cell
    robustness: float
    fitness: float
    genome: np.ndarray


def validated(run: Path, family: str | None = None, max_tilt: float | None = None
              ) -> list[Grasp]:
    """``run``'s validated grasps (replay's ``grasps.h5``), most robust then fittest first; with
    ``family`` (``pipeline.seeding.families``: top, oblique, side), only grasps whose fingers
    come from that direction; with ``max_tilt``, only those whose fingers point within that
    many degrees of straight down (one strategy across objects: "top" allows 30°)."""
    import h5py
    import pandas as pd

    from pipeline.core.rundir import RunDir
    from pipeline.seeding.families import (
        FAMILY_NAMES,
        approach_directions,
        classify,
        tilt_degrees,
    )
    from pipeline.sim.robot_config import load_robot_config

    folder = RunDir(run)
    successes = pd.read_csv(folder.generate.successes)
    genes = successes[[c for c in successes if c.startswith("gene_")]].to_numpy()
    directions = approach_directions(genes, load_robot_config(_robot(run)))
    keep = np.ones(len(genes), bool)
    if family is not None:  # no long axis: "end" grasps count as oblique or side here
        keep &= classify(directions, None) == FAMILY_NAMES.index(family)
    if max_tilt is not None:
        keep &= tilt_degrees(directions) <= max_tilt
    grasps = []
    with h5py.File(folder.replay.grasps, "r") as h5:
        for name in sorted(h5):
            attrs = h5[name].attrs
            genome = np.asarray(attrs["genome"])
            match = np.flatnonzero(np.all(np.abs(genes - genome) < 1e-12, axis=1))
            if not len(match) or not keep[match[0]]:
                continue  # an --init-from seed the successes table does not hold, or another family
            grasps.append(Grasp(int(successes["evaluation"].iloc[match[0]]), int(attrs["cell"]),
                                float(attrs["robustness"]), float(attrs["fitness"]), genome))
    if not grasps:
        raise SystemExit(f"{run}: no validated grasp to re-target (replay/grasps.h5"
                         + (f", family {family}" if family else "")
                         + ("" if max_tilt is None else f", within {max_tilt}° of down") + ")")
    return sorted(grasps, key=lambda g: (-g.robustness, -g.fitness, g.evaluation))


def _robot(run: Path) -> str:
    return json.loads((run / "generate" / "manifest.json").read_text())["config"]["robot"]


def by_cell(grasps: list[Grasp]) -> dict[int, list[Grasp]]:
    """``grasps`` grouped by success cell, each group in the order given."""
    cells: dict[int, list[Grasp]] = {}
    for grasp in grasps:
        cells.setdefault(grasp.cell, []).append(grasp)
    return cells


def best_cell(grasps: list[Grasp], k: int, score) -> list[Grasp]:
    """The ``k`` best grasps (by ``score``, higher first; then the order given) of the cell
    whose ``k`` best score highest on average, fuller cells first."""
    ranked = {cell: sorted(members, key=lambda g: -score(g))[:k]
              for cell, members in by_cell(grasps).items()}
    cell = min(ranked, key=lambda c: (-len(ranked[c]),
                                      -np.mean([score(g) for g in ranked[c]]), c))
    return ranked[cell]


def most_robust(run: Path, k: int, one_cell: bool = False, family: str | None = None,
                max_tilt: float | None = None) -> list[int]:
    """The search evaluations of ``run``'s ``k`` most robust validated grasps (then fittest),
    one per success cell; with ``one_cell``, all ``k`` from one cell: the cell whose ``k`` best
    grasps are the most robust (one grasping strategy per object, as in the drill's study)."""
    grasps = validated(run, family, max_tilt)
    if one_cell:
        return [g.evaluation for g in best_cell(grasps, k, lambda g: g.robustness)]
    firsts = [members[0] for members in by_cell(grasps).values()]  # most robust first
    best = sorted(firsts, key=lambda g: (-g.robustness, -g.fitness, g.cell))
    return [g.evaluation for g in best[:k]]


def screen_candidates(grasps: list[Grasp], k: int, n: int, one_cell: bool) -> list[Grasp]:
    """The grasps a transfer screen of about ``n`` re-targets: the ``n`` most robust, or with
    ``one_cell`` the ``k`` most robust of each of the cells holding ``k`` or more, most robust
    cells first, until ``n`` (at least one cell)."""
    if not one_cell:
        return grasps[:n]
    cells = by_cell(grasps)
    full = [members[:k] for members in cells.values() if len(members) >= k] or [
        max(cells.values(), key=len)[:k]]
    full.sort(key=lambda members: (-np.mean([g.robustness for g in members]),
                                   members[0].evaluation))
    chosen: list[Grasp] = []
    for members in full:
        if chosen and len(chosen) + len(members) > n:
            break
        chosen += members
    return chosen


def most_transferable(run: Path, k: int, one_cell: bool = False, family: str | None = None,
                      screen_grasps: int = 24, screen_poses: int = 8, seed: int = 0,
                      log=print, max_tilt: float | None = None) -> tuple[list[int], dict]:
    """The search evaluations of ``run``'s ``k`` validated grasps that grasp at the most of
    ``screen_poses`` poses of the default region (then most robust), among its
    ``screen_grasps`` most robust (``screen_candidates``); returns them and the screen's
    table (``pipeline.validation.poses.transfer_table``, by evaluation)."""
    from pipeline.core.rundir import RunDir
    from pipeline.objects.assets import asset_from_manifest
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World
    from pipeline.validation.candidates import search_closing
    from pipeline.validation.poses import (
        DEFAULT_REGION,
        PoseRegion,
        sample_poses,
        transfer,
        transfer_table,
    )

    candidates = screen_candidates(validated(run, family, max_tilt), k, screen_grasps,
                                   one_cell)
    poses = sample_poses(PoseRegion.parse(DEFAULT_REGION), screen_poses, seed)
    cfg = load_robot_config(_robot(run))
    ingested = json.loads((run / "ingest" / "object.json").read_text())
    closing = search_closing(RunDir(run))
    outcomes = []
    with World(cfg, asset_from_manifest(ingested)) as world:
        for i, grasp in enumerate(candidates):
            outcomes.append([t.result.success for t in transfer(world, grasp.genome, poses,
                                                                closing=closing)])
            log(f"screen {i + 1}/{len(candidates)}: evaluation {grasp.evaluation} (cell "
                f"{grasp.cell}, robustness {grasp.robustness:.2f}) grasps at "
                f"{sum(outcomes[-1])}/{len(poses)} poses")
    rates = {g.evaluation: float(np.mean(o)) for g, o in zip(candidates, outcomes, strict=True)}
    table = transfer_table([g.evaluation for g in candidates], outcomes, poses)

    def score(grasp: Grasp) -> tuple:
        return rates[grasp.evaluation] + grasp.robustness * 1e-3  # transfer, then robustness

    if one_cell:
        chosen = best_cell(candidates, k, score)
    else:
        chosen = sorted(candidates, key=lambda g: -score(g))[:k]
    return [g.evaluation for g in chosen], table
