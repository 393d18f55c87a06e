"""Per-control-step recording of a rollout, for replay and export."""

from __future__ import annotations

import numpy as np

from pipeline.sim.bullet import pb
from pipeline.sim.cameras import render


class Recorder:
    """Collects one row of arrays per control step (and camera images, if asked)."""

    def __init__(self, cameras: tuple[str, ...] = (), image_size: int = 128) -> None:
        self.rows: dict[str, list] = {}
        self.cameras, self.image_size = cameras, image_size

    def add(self, **values) -> None:
        for key, value in values.items():
            self.rows.setdefault(key, []).append(np.asarray(value, dtype=float))

    def record_step(self, world, step: int, arm_targets, closed: bool, ok: bool,
                    touch: list) -> None:
        """The robot's and the object's state after control step ``step``, with the command
        that led there (rendering does not touch the physics). ``object_size`` is the same at
        every step (the object's bounding box along its own axes): it is what tells the objects
        of a multi-object dataset apart."""
        c, robot = world.client, world.robot
        states = pb.getJointStates(robot.body, robot.movable_joints, physicsClientId=c)
        ee = pb.getLinkState(robot.body, robot.ik_link, computeForwardKinematics=True,
                             physicsClientId=c)
        opos, oquat = pb.getBasePositionAndOrientation(world.object, physicsClientId=c)
        self.add(control_step=step, joint_positions=[s[0] for s in states],
                 joint_velocities=[s[1] for s in states], arm_targets=arm_targets,
                 gripper_closed=float(closed), ee_pose=[*ee[4], *ee[5]],
                 object_pose=[*opos, *oquat], object_size=world.asset.extents,
                 n_contacts=len(touch), grasp_ok=float(ok))
        for name in self.cameras:
            self.rows.setdefault(f"image_{name}", []).append(render(world, name, self.image_size))

    def arrays(self) -> dict:
        """Every recorded quantity as one array, control steps along the first axis."""
        return {key: np.stack(value) for key, value in self.rows.items()}
