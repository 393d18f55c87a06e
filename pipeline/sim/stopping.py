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
from pipeline.sim.fidelity import STOPPING  # noqa: F401 - re-exported: the modes live here
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL

#: m. A robot link closer than this to the object, now or in the look-ahead, keeps the rollout
#: going. The simulated robot came at most 5.4 cm closer to the object than the look-ahead
#: predicted (4.9 cm kuka_allegro), over 4,666 look-aheads of 180 rollouts of both robots and
#: schedules (``benchmarks/stopping_margins.py``); this is twice that. At 2 cm, a look-ahead
#: had said "no touch" before a touch.
MARGIN = 0.11
REST_SPEED = 1e-3  #: m/s: below this (and REST_SPIN) the object is at rest
REST_SPIN = 1e-2  #: rad/s
#: Control steps (0.2 s) the object must have been at rest: an object rocking on an edge is
#: still for an instant at the top of each swing, and may then fall towards the gripper.
REST_STEPS = 5
BACKOFF, MAX_BACKOFF = 4, 32  #: control steps between look-aheads: doubling after each failure
IK_STRIDE = 4  #: control steps between two IK solutions of the look-ahead (IK costs ~1 sim step)
#: The look-ahead trusts only IK solutions that reach their target pose this closely (m, rad):
#: for a pose out of reach the solution depends on where the arm starts, and the simulated arm
#: and the model part ways (a look-ahead that ignored this kept the arm 12.6 cm from an object
#: the gripper then touched: tests/sim/test_stopping.py, piecewise uniform_1 of seed 3).
IK_TOLERANCE = 0.01
IK_ANGLE = 0.1
IK_REFINE = 3  #: IK calls from a first solution that may still reach the pose (2 in 3 do)


class NoTouch:
    """Before the first touch: can the gripper still touch the object?

    It cannot when the object is at rest, no robot link is within :data:`MARGIN` of it, and the
    arm, played forward along the rest of its plan with a kinematic model of its position
    controllers (the same IK on a :class:`~pipeline.sim.twin.Twin`, each joint moving at most
    its velocity limit per control step), keeps every link farther than :data:`MARGIN` from it
    until the end of the episode. Nothing then pushes the object, so it stays where it is, and
    the arm passes no closer than the model's error allows. A look-ahead costs up to a few
    control steps of physics, so after one that sees the arm come close (or an IK target out
    of reach) the next waits until then, and at least twice as long as the last wait.
    """

    def __init__(self, margin: float = MARGIN) -> None:
        self.margin = margin
        self.next_check = 0  #: first control step worth looking ahead again
        self.backoff = BACKOFF  #: control steps to wait after a look-ahead that saw no stop
        self.still = 0  #: control steps the object has been at rest
        self.reachable: dict[int, bool] = {}  #: plan step → its target pose is within IK reach

    def decided(self, rollout, step: int) -> bool:
        """Whether no touch can happen after control step ``step`` (called at every control
        step before the touch)."""
        world = rollout.world
        lin, ang = pb.getBaseVelocity(world.object, physicsClientId=world.client)
        resting = math.hypot(*lin) <= REST_SPEED and math.hypot(*ang) <= REST_SPIN
        self.still = self.still + 1 if resting else 0
        if step < self.next_check or self.still < REST_STEPS or pb.getClosestPoints(
                world.robot.body, world.object, self.margin, physicsClientId=world.client):
            return False
        for j, too_close in self.look_ahead(rollout, step):
            if too_close:  # not before then, and ever less often: a look-ahead costs steps
                self.next_check = max(j, step + self.backoff)
                self.backoff = min(2 * self.backoff, MAX_BACKOFF)
                return False
        return True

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
            s = rollout.schedule_step + i  # the plan step the arm aims at during control step j
            # The IK seeded where the model's arm is, as the real one; on plan steps that are
            # multiples of the stride, so that later look-aheads reuse what is known of reach.
            if i == 0 or s % IK_STRIDE == 0:
                twin.set_arm(q)
                position, quaternion = plan.target(s)
                goal = twin.ik(position, quaternion)
                if s not in self.reachable:
                    self.reachable[s] = _reachable(twin, goal, position, quaternion)
                if not self.reachable[s]:
                    # Out of reach: each IK call slides the arm on, from wherever it is, so the
                    # simulated arm (which lags the model) drifts elsewhere. Unpredictable.
                    yield j, True if cap is None else 0.0
                    return
            q = q + np.clip(goal - q, -dq, dq)
            twin.set_arm(q)
            yield j, (twin.within(self.margin) if cap is None else twin.clearance(cap))


def _reachable(twin, goal: np.ndarray, position, quaternion) -> bool:
    """Whether IK from ``goal`` (a first solution) reaches the pose within a few more calls,
    as the simulated arm's IK would over the next control steps (moves the twin's arm)."""
    for _ in range(IK_REFINE):
        twin.set_arm(goal)
        if twin.reaches(position, quaternion, IK_TOLERANCE, IK_ANGLE):
            return True
        goal = twin.ik(position, quaternion)
    twin.set_arm(goal)
    return twin.reaches(position, quaternion, IK_TOLERANCE, IK_ANGLE)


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
    # Fell off the table: the grasp is lost (the arm could only just reach the floor, and
    # never lifts an object from it back above the table).
    return checks.object_on_floor(rollout.world)
