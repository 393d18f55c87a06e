"""Fitness of a successful grasp: 0.5 · energy term + 0.5 · grasp-stability term (SPEC §3).

The energy term normalises the summed |joint torques| into [0, 1] within the robot's bounds
(ref); the stability term is the paper's appendix B: the variance of the contact points on the
robot (in the end-effector frame) and on the object (in its frame) over the continuous touch
after the first contact, plus a penalty for every control step after the touch was broken.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.bullet import pb


def _to_local(point, frame_pos, frame_quat) -> np.ndarray:
    inv_pos, inv_quat = pb.invertTransform(frame_pos, frame_quat)
    return np.array(pb.multiplyTransforms(inv_pos, inv_quat, point, [0, 0, 0, 1])[0])


class GraspStability:
    """Contact bookkeeping from the first touch to the end of the episode (appendix B)."""

    def __init__(self) -> None:
        self.contact_steps = 0  #: control steps with a touch
        self.continuous = True  #: the touch has not been broken yet
        self.n_continuous = 0  #: control steps of the first, unbroken touch
        self.disc_steps = 0  #: control steps since the touch was broken
        self.back_in_contact_step: int | None = None  #: first touching step after the touch
        self._robot_pts: list[np.ndarray] = []
        self._object_pts: list[np.ndarray] = []

    def observe(self, world, step: int, touch_step: int, touch: list) -> None:
        """Account for control step ``step`` (after the first touch) with its contacts."""
        if touch:
            self.contact_steps += 1
            if step > touch_step and self.back_in_contact_step is None:
                self.back_in_contact_step = step
        if self.continuous and touch:
            self.n_continuous += 1
            c = world.client
            ee = pb.getLinkState(world.robot.body, world.robot.ik_link, physicsClientId=c)
            opos, oquat = pb.getBasePositionAndOrientation(world.object, physicsClientId=c)
            self._robot_pts.append(np.mean([_to_local(p[5], ee[4], ee[5]) for p in touch], 0))
            self._object_pts.append(np.mean([_to_local(p[6], opos, oquat) for p in touch], 0))
        elif not touch:
            self.continuous = False
        if not self.continuous:
            self.disc_steps += 1

    def score(self, n_ctrl: int) -> float:
        """The stability term normalised to [0, 1] (1: a still, unbroken grasp)."""
        if self.n_continuous == 0:
            return 0.0
        spread = float(np.var(np.array(self._robot_pts), axis=0).sum()
                       + np.var(np.array(self._object_pts), axis=0).sum())
        stability = -(spread / (self.contact_steps * self.n_continuous) + self.disc_steps)
        return (float(np.clip(stability, -n_ctrl, 0.0)) + n_ctrl) / n_ctrl


def energy_score(energy: float, bounds: tuple[float, float]) -> float:
    """The energy term: ``-energy`` clipped to ``bounds`` and mapped to [0, 1] (1: least)."""
    lo, hi = bounds
    return (float(np.clip(-energy, lo, hi)) - lo) / (hi - lo)


def fitness(success: bool, f_energy: float, f_stability: float) -> float:
    """0 unless ``success``; else the mean of the two normalised terms."""
    return 0.5 * f_energy + 0.5 * f_stability if success else 0.0
