"""The grasp prior drawing the approach family it is asked for (``pipeline.seeding.families``).

A search that adapts its prior (``--approach-shares bandit``, ``pipeline.qd.bandit``) asks for
each fresh genome's family; this draws pinches of the grasp prior by rejection until each
family's count is met. Asked for no family, it is the grasp prior itself, draw for draw.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from pipeline.seeding.antipodal import FEASIBILITY_ANGLES, GraspPrior
from pipeline.seeding.families import FAMILY_NAMES, approach_families, classify

#: rounds of ``FAMILY_CANDIDATES`` laid-out candidates per family before the rest of its count
#: comes from any family (the arm may reach too few of a family's pinches). Laying out is
#: cheap, the reach check is not: only as many of the family's fitting candidates as are
#: still needed are checked. A rare family (the banana's oblique pinches: 2 % of layouts fit,
#: half of those reached) still gets its count.
FAMILY_ROUNDS = 20
FAMILY_CANDIDATES = 500


class FamilyPrior:
    """``prior(rng, n, families=None)``: ``n`` genomes of ``GraspPrior`` ``grasps``, genome i of
    approach family ``families[i]`` where given.

    Attributes:
        family_names: the families, in the order their indices count.
        available: (len(family_names),) which families some pinch of the object is laid out
            in (the table and box checks of ``GraspPrior.laid_out``, not the arm's reach).
    """

    family_names = FAMILY_NAMES

    def __init__(self, grasps: GraspPrior) -> None:
        self.grasps = grasps

    @cached_property
    def available(self) -> np.ndarray:
        # Only a bandit asks: a search drawing in the prior's own shares never lays this out.
        grasps = self.grasps
        m = len(grasps.midpoints)
        k = np.repeat(np.arange(m), 2 * FEASIBILITY_ANGLES)
        sign = np.tile(np.repeat([-1.0, 1.0], FEASIBILITY_ANGLES), m)
        phi = np.tile(np.linspace(0.0, 2.0 * np.pi, FEASIBILITY_ANGLES, endpoint=False), 2 * m)
        _, rot, fits = grasps.layout_at(k, sign, phi, np.zeros(len(k)))
        laid = classify(rot.apply(grasps.gripper.approach), grasps.long_axis)[fits]
        return np.bincount(laid, minlength=len(FAMILY_NAMES)) > 0

    def families(self, genomes: np.ndarray) -> np.ndarray:
        """(n,) family index of each genome (drawn or not)."""
        return approach_families(genomes, self.grasps.cfg, self.grasps.long_axis)

    def __call__(self, rng: np.random.Generator, n: int,
                 families: np.ndarray | None = None) -> np.ndarray:
        if families is None:
            return self.grasps(rng, n)
        families = np.asarray(families, int)
        positions, quaternions = np.empty((n, 3, 3)), np.empty((n, 3, 4))
        for family in np.unique(families):
            rows = np.flatnonzero(families == family)
            positions[rows], quaternions[rows] = self._waypoints_of(rng, len(rows), family)
        return self.grasps.genomes(rng, positions, quaternions)

    def _waypoints_of(self, rng: np.random.Generator, n: int,
                      family: int) -> tuple[np.ndarray, np.ndarray]:
        """(IK-link positions (n, 3, 3), quaternions (n, 3, 4)) of ``n`` pinches of ``family``;
        those the rounds do not find, of any family."""
        g = self.grasps
        positions, quaternions = [], []
        found = 0
        for _ in range(FAMILY_ROUNDS):
            k = rng.integers(0, len(g.midpoints), size=FAMILY_CANDIDATES)
            links, rot, fits = g.layout(rng, k)
            fits &= classify(rot.apply(g.gripper.approach), g.long_axis) == family
            fits[np.flatnonzero(fits)[n - found:]] = False  # reach-check no more than needed
            if g.params.reach:
                fits &= g.reached(links, rot, fits)
            positions.append(links[fits])
            quaternions.append(np.repeat(rot.as_quat()[fits, None, :], 3, axis=1))
            found += int(fits.sum())
            if found >= n:
                break
        if found < n:  # the arm reaches too few of this family's pinches: any family's
            rest, rest_quaternions, _ = g.waypoints(rng, n - found)
            positions.append(rest)
            quaternions.append(rest_quaternions)
        return np.concatenate(positions)[:n], np.concatenate(quaternions)[:n]
