"""The success criterion of SPEC §3 for a closed-loop episode, step by step.

The search's ``Rollout`` judges a genome; a policy has no genome, so the environment judges the
same conditions from the same ``pipeline.sim.checks`` functions: validity at every control step
(no implausible physics, no self-collision), the first touch while the object still stood on
the table, and ``grasp_holds`` over the last ``SUCCESS_WINDOW`` control steps of the episode and
again at the end of the 1 s hold. One condition of the search is left out: that contact comes
back within twice the reflex's hold after the hand starts closing. It times the palmar reflex,
which a policy does not have (it closes the hand when it chooses); every demonstration meets it.
"""

from __future__ import annotations

from pipeline.sim import checks
from pipeline.sim.checks import PlausibilityLimits
from pipeline.sim.evaluation import HOLD_CONTROL_STEPS, SUCCESS_WINDOW


class EpisodeJudge:
    """Judges one episode of ``world``'s robot config, control step by control step."""

    def __init__(self, world, limits: PlausibilityLimits = PlausibilityLimits()) -> None:
        self.world, self.limits = world, limits
        self.n_ctrl = world.robot_config.control_steps
        self.horizon = self.n_ctrl + HOLD_CONTROL_STEPS  #: control steps of an episode
        self.rest_z = world.object_rest_position[2]
        self.touched_on_table: bool | None = None  #: None until the first touch
        self.window: list[bool] = []
        self.invalid_reason: str | None = None

    def watch_touch(self) -> None:
        """Call after every simulation step: notes the first touch and how the object stood."""
        if self.touched_on_table is None and checks.gripper_touches(self.world):
            self.touched_on_table = checks.object_on_table(self.world)

    def judge(self, step: int) -> tuple[bool, list]:
        """Account for control step ``step`` (0-based); returns (grasp holds, touch points)."""
        world = self.world
        touch = checks.gripper_touches(world)
        ok = checks.grasp_holds(world, touch, self.rest_z)
        if self.invalid_reason is None:
            self.invalid_reason = checks.implausibility(world, self.limits)
            if self.invalid_reason is None and checks.self_collision(world):
                self.invalid_reason = "auto-collision"
        if self.n_ctrl - SUCCESS_WINDOW <= step < self.n_ctrl or step == self.horizon - 1:
            self.window.append(ok)
        return ok, touch

    def failed(self, step: int) -> bool:
        """Whether the episode can no longer succeed after control step ``step``."""
        if self.invalid_reason is not None:
            return True
        if self.touched_on_table is not None and checks.object_on_floor(self.world):
            return True
        return step >= self.n_ctrl - 1 and not all(self.window)

    @property
    def success(self) -> bool:
        """The verdict once the episode ran its ``horizon`` control steps."""
        return (self.invalid_reason is None and bool(self.touched_on_table)
                and len(self.window) == SUCCESS_WINDOW + 1 and all(self.window))
