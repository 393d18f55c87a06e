"""When a rollout may stop before the end of its episode (``Rollout.decided``).

What search reads from a result is eligibility (touched and valid), the descriptor, success and
fitness. Three modes:

* ``exact`` (default): stop only where none of these can change. Before the first touch, once
  no touch can happen any more (:class:`NoTouch`): the rollout stays non-eligible whatever its
  validity. At the end of the episode without a touch (touches after it do not count). A
  touched rollout always runs to its end: a later invalidity (a self-collision in the hold, say)
  makes it non-eligible, so no stop after a touch is exact.
* ``outcome``: also stop a touched rollout as soon as success is impossible
  (:func:`success_impossible`). Success, fitness and descriptor are those of ``never``; validity
  (so eligibility) is judged only up to the stop. For fast protocols.
* ``never``: run every rollout to its end (or its first invalid step); the reference that
  ``benchmarks/early_stopping.py`` and ``tests/sim/test_stopping.py`` check the others against.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from pipeline.sim import checks, motors
from pipeline.sim.bullet import pb
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL

STOPPING = ("exact", "outcome", "never")
#: m. A robot link closer than this to the object, now or in the look-ahead, keeps the rollout
#: going. The look-ahead's arm lags the simulated one by up to ~? cm (measured, see
#: benchmarks/stopping_margins.py); this is that with a safety factor.
MARGIN = 0.10
REST_SPEED = 1e-3  #: m/s: below this (and REST_SPIN) the object is at rest
REST_SPIN = 1e-2  #: rad/s
IK_STRIDE = 4  #: control steps between two IK solutions of the look-ahead (IK costs ~1 sim step)


class NoTouch:
    """Before the first touch: can the gripper still touch the object?

    It cannot when the object is at rest, no robot link is within :data:`MARGIN` of it, and the
    arm, played forward along the rest of its plan with a kinematic model of its position
    controllers (the same IK on a :class:`~pipeline.sim.twin.Twin`, each joint moving at most
    its velocity limit per control step), keeps every link farther than :data:`MARGIN` from it
    until the end of the episode. Nothing then pushes the object, so it stays where it is, and
    the arm passes no closer than the model's error allows. The look-ahead costs a few control
    steps of physics, so after one that sees the arm come close the next waits until then.
    """

    def __init__(self, margin: float = MARGIN) -> None:
        self.margin = margin
        self.next_check = 0  #: first control step worth looking ahead again

    def decided(self, rollout, step: int) -> bool:
        """Whether no touch can happen after control step ``step``."""
        if step < self.next_check or not self._quiet(rollout.world):
            return False
        for j, too_close in self.look_ahead(rollout, step):
            if too_close:
                self.next_check = j
                return False
        return True

    def _quiet(self, world) -> bool:
        """The object is at rest and no robot link is near it."""
        lin, ang = pb.getBaseVelocity(world.object, physicsClientId=world.client)
        if math.hypot(*lin) > REST_SPEED or math.hypot(*ang) > REST_SPIN:
            return False
        return not pb.getClosestPoints(world.robot.body, world.object, self.margin,
                                       physicsClientId=world.client)

    def look_ahead(self, rollout, step: int, cap: float | None = None) -> Iterator[tuple]:
        """(control step, robot too close to the object) for each step after ``step`` to the end
        of the episode, from the kinematic model of the arm. With ``cap``, the second item is the
        predicted robot–object distance (capped) instead (measurement)."""
        world, plan = rollout.world, rollout.plan
        twin = world.twin()
        twin.sync(world)
        q = np.array(motors.arm_positions(world))
        dq = world.robot_config.arm_max_velocity * SIM_STEPS_PER_CONTROL / SIM_HZ
        goal = q
        for i, j in enumerate(range(step + 1, rollout.n_ctrl)):
            if i % IK_STRIDE == 0:  # the IK seeded where the model's arm is, as the real one
                twin.set_arm(q)
                goal = twin.ik(*plan.target(rollout.schedule_step + i))
            q = q + np.clip(goal - q, -dq, dq)
            twin.set_arm(q)
            yield j, (twin.within(self.margin) if cap is None else twin.clearance(cap))


def success_impossible(rollout, step: int, close_steps: int) -> bool:
    """Whether a touched rollout can no longer succeed after control step ``step`` (SPEC §3 and
    ``Rollout.result``: each is a condition of success that has already failed); contact must
    come back within ``close_steps`` control steps of the touch."""
    touch = rollout.touch
    if not touch.object_on_table:
        return True  # knocked off the table before the touch: never a success
    if not all(rollout.window_ok):
        return True  # a step of the success window failed
    if rollout.stability.back_in_contact_step is None and step >= touch.step + close_steps - 1:
        return True  # contact did not come back within the closing time
    return checks.object_on_floor(rollout.world)  # fell off the table: the grasp is lost
