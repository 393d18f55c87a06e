"""A parallel gripper as the grasp prior sees it: the robot YAML's ``grasp:`` block, in the IK
link's frame.

``centre`` is where the closing fingers pinch, ``approach_axis`` where they point,
``closing_axis`` along which they close, ``max_opening`` the gap between the open fingers at the
centre (m). A gripper with one moving jaw that closes onto a fixed one (the SO-101's) says
``fixed_jaw: true``; its ``centre`` is then a point on the fixed jaw's inner face, and each
pinch puts the pair's near side ``JAW_CLEARANCE`` in front of it: the object's midpoint moves
with its width, the fixed jaw never lands on it. Fingers that do not close parallel (the
WSG50's swing) may give their closed gap by depth (``closed_gaps``): a pair too thin for the
centre is then pinched deeper (``pinch_depths``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.sim.robot_config import RobotConfig
from pipeline.util.errors import UserError

JAW_CLEARANCE = 0.005  #: m between a fixed jaw's face and the pair's near side
SQUEEZE = 0.004  #: m: the closed fingers' gap at least this much narrower than the pair


@dataclass(frozen=True)
class GripperGeometry:
    """A parallel gripper in its IK link's frame (the robot YAML's ``grasp:`` block)."""

    centre: np.ndarray  #: where the closing fingers pinch
    approach: np.ndarray  #: unit: the direction the fingers point
    closing: np.ndarray  #: unit, orthogonal to ``approach``: the direction they close along
    max_opening: float  #: m between the open fingers at ``centre``
    min_opening: float = 0.0  #: m: a pair thinner than this is not pinched (closed fingers' gap)
    max_payload: float | None = None  #: kg the grip and arm hold (measured); None: unknown
    fixed_jaw: bool = False  #: one jaw moves onto a fixed one; ``centre`` is on the fixed face
    #: (k, 2): depth along ``approach`` from ``centre`` (m), the closed fingers' gap there (m);
    #: None: fingers that close parallel (the gap is the same at every depth)
    closed_gaps: np.ndarray | None = None

    @property
    def thinnest(self) -> float:
        """m: the thinnest pair pinched: ``min_opening``, or for fingers that do not close
        parallel the narrowest closed gap along them less ``SQUEEZE`` (pinch_depths)."""
        if self.closed_gaps is None:
            return self.min_opening
        return float(self.closed_gaps[:, 1].min()) + SQUEEZE

    @property
    def shifts_pinch(self) -> bool:
        """Whether pinches of some widths go elsewhere than ``centre``."""
        return self.fixed_jaw or self.closed_gaps is not None

    def pinch_depths(self, widths: np.ndarray) -> np.ndarray:
        """(m,) depth along the approach from ``centre`` (m) at which pairs ``widths`` wide
        are pinched: 0 where the closed fingers' gap there is ``SQUEEZE`` narrower than the
        pair, else the depth nearest the centre where it is (the WSG50's swinging fingers stop
        3.6 cm apart at the centre and 1.2 cm apart 5 cm deeper: a 2.8 cm marker is squeezed
        only there); 0 where no depth is."""
        widths = np.asarray(widths, float)
        if self.closed_gaps is None:
            return np.zeros(len(widths))
        profile = self.closed_gaps[np.argsort(self.closed_gaps[:, 0])]
        grid = np.arange(profile[0, 0], profile[-1, 0] + 1e-9, 0.001)
        grid = grid[np.argsort(np.abs(grid) - 1e-6 * np.sign(grid), kind="stable")]  # 0, +, -
        gaps = np.interp(grid, profile[:, 0], profile[:, 1])
        squeezed = gaps[None, :] <= widths[:, None] - SQUEEZE  # (m, depths), nearest first
        centre_ok = np.interp(0.0, profile[:, 0], profile[:, 1]) <= widths - SQUEEZE
        first = np.argmax(squeezed, axis=1)
        return np.where(centre_ok | ~squeezed.any(axis=1), 0.0, grid[first])

    def pinch_points(self, widths: np.ndarray) -> np.ndarray:
        """(m, 3) IK-link points that go on the midpoints of pairs ``widths`` wide."""
        widths = np.asarray(widths, float)
        points = (np.broadcast_to(self.centre, (len(widths), 3))
                  + self.pinch_depths(widths)[:, None] * self.approach)
        if not self.fixed_jaw:
            return points
        # The object lies on the side the moving jaw closes from (-closing of the face).
        return points - (0.5 * widths + JAW_CLEARANCE)[:, None] * self.closing


def gripper_geometry(cfg: RobotConfig) -> GripperGeometry:
    """The robot's parallel-gripper geometry.

    Raises:
        UserError: its YAML has no ``grasp:`` block, or the axes are not orthogonal.
    """
    block = cfg.grasp
    if block is None:
        raise UserError(f"robot {cfg.name} has no grasp: block (centre, approach_axis, "
                        f"closing_axis, max_opening) in its YAML; --prior grasp needs it")
    approach, closing = (np.asarray(v, float) for v in (block.approach_axis, block.closing_axis))
    approach, closing = approach / np.linalg.norm(approach), closing / np.linalg.norm(closing)
    if abs(approach @ closing) > 1e-6:
        raise UserError(f"robot {cfg.name}: grasp.approach_axis and grasp.closing_axis must be "
                        f"orthogonal")
    return GripperGeometry(np.asarray(block.centre, float), approach, closing,
                           block.max_opening, block.min_opening, block.max_payload,
                           block.fixed_jaw,
                           None if block.closed_gaps is None else
                           np.asarray(block.closed_gaps, float))
