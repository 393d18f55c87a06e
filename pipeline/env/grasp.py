"""``qdgrasp/Grasp-v0``: the grasping scene as a Gymnasium environment, for closed-loop policies.

Same as the exported datasets, by construction:

* **scene** — ``pipeline.sim.scene.World`` (rebuilt at every reset, so an episode is
  deterministic), the object at its resting pose or moved by a ``Perturbation`` pose;
* **actions** — LeRobot's ``action``: one target per arm joint (rad), then the gripper command
  (> 0.5 closes the hand with the episode's grasp primitive), applied through
  ``pipeline.sim.motors`` for one control step (10 simulation steps at 240 Hz, 24 Hz), exactly
  as ``pipeline.validation.validate.play_actions`` plays a demonstration; not clipped, as the
  demos' hold targets may sit a hair past a joint limit;
* **observations** — LeRobot's features, recorded by ``pipeline.sim.recording.Recorder`` (the
  replay's recorder) and named by ``pipeline.formats.lerobot.observation``:
  ``observation.state``, ``observation.environment_state``, ``observation.ee_pose`` and
  ``observation.images.<camera>`` for each camera asked for;
* **reward** — ``next.reward``: 1 while the grasp holds (``checks.grasp_holds``);
* **episode** — ``control_steps`` + the 1 s hold, as a demo; ``info["is_success"]`` (LeRobot's
  key) is the verdict of SPEC §3 (:class:`~pipeline.env.judge.EpisodeJudge`). The episode
  terminates early once success is out of reach, and is truncated at the horizon.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np

from pipeline.env.judge import EpisodeJudge
from pipeline.formats.lerobot import features, observation
from pipeline.sim import motors
from pipeline.sim.bullet import pb
from pipeline.sim.cameras import DEFAULT_SIZE, check_cameras, render
from pipeline.sim.recording import Recorder
from pipeline.sim.robot_config import SIM_HZ, SIM_STEPS_PER_CONTROL, load_robot_config
from pipeline.sim.scene import Perturbation, World
from pipeline.validation.poses import PoseRegion

CONTROL_HZ = round(SIM_HZ / SIM_STEPS_PER_CONTROL)


def _pose(value) -> Perturbation | None:
    if value is None or isinstance(value, Perturbation):
        return value
    if isinstance(value, dict):
        return Perturbation(**value)
    dx, dy, dyaw = (float(v) for v in value)
    return Perturbation(dx=dx, dy=dy, dyaw=dyaw)


def feature_space(spec: dict) -> gym.spaces.Box:
    """The Gymnasium space of one LeRobot feature (an image or video: its pixels)."""
    if spec["dtype"] in ("image", "video"):
        return gym.spaces.Box(0, 255, shape=tuple(spec["shape"]), dtype=np.uint8)
    return gym.spaces.Box(-np.inf, np.inf, shape=tuple(spec["shape"]), dtype=np.float32)


class GraspEnv(gym.Env):
    """One robot and one object (a catalogue name or mesh, or an ingest ``manifest``), or
    several (a list of either): ``reset(options={"object": name})`` picks one, a reset without
    it draws one uniformly with the environment's generator; ``info["object"]`` names it.

    ``pose_region``: where ``reset`` places the object, uniformly (a ``PoseRegion`` or its
    text, ``"dx=-0.05:0.05,dy=…,dyaw=…"``); None keeps the resting pose. ``reset(options=
    {"pose": (dx, dy, dyaw)})`` places it exactly; ``options={"primitive": k}`` picks the
    Allegro synergy the gripper command closes (default ``primitive``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(self, robot: str = "kuka_wsg50",
                 object: str | Sequence[str] = "power_drill", *,  # noqa: A002
                 manifest: dict | Sequence[dict] | None = None,
                 cameras: tuple[str, ...] | list[str] = (),
                 image_size: int = DEFAULT_SIZE, pose_region: PoseRegion | str | None = None,
                 primitive: int = 0, render_mode: str | None = None) -> None:
        from pipeline.objects.assets import asset_from_manifest, ingest_object

        cfg = load_robot_config(robot)
        if manifest is None:
            names = [object] if isinstance(object, str) else list(object)
            manifests = [ingest_object(name, robot=cfg, log=lambda *a: None) for name in names]
        else:
            manifests = [manifest] if isinstance(manifest, dict) else list(manifest)
        if not manifests:
            raise ValueError("GraspEnv needs at least one object")
        #: object name → its manifest and its world (built at its first reset)
        self.manifests = {m["name"]: m for m in manifests}
        self._worlds: dict[str, World] = {}
        manifest = manifests[0]
        self.cameras, self.image_size = check_cameras(tuple(cameras)), int(image_size)
        self.pose_region = (PoseRegion.parse(pose_region) if isinstance(pose_region, str)
                            else pose_region)
        self.render_mode, self.default_primitive = render_mode, int(primitive)
        self.world = self._worlds.setdefault(manifest["name"],
                                             World(cfg, asset_from_manifest(manifest)))
        self._cfg = cfg
        robot_model, c = self.world.robot, self.world.client
        joints = [pb.getJointInfo(robot_model.body, j, physicsClientId=c)[1].decode()
                  for j in robot_model.movable_joints]
        specs = features(joints, list(self.cameras), self.image_size,
                         arm_joints=len(robot_model.arm_joints))
        self.observation_space = gym.spaces.Dict(
            {k: feature_space(v) for k, v in specs.items() if k.startswith("observation.")})
        from pipeline.formats.hdf5 import action_limits

        low, high = action_limits(self.world)
        self.action_space = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32),
                                           dtype=np.float32)
        self.manifest = manifest
        self.task = f"grasp the {manifest['name'].replace('_', ' ')} and lift it"
        self.horizon = EpisodeJudge(self.world).horizon
        self.pose: Perturbation | None = None
        self.primitive = self.default_primitive
        self.recorder: Recorder | None = None
        self._judge: EpisodeJudge | None = None
        self._step = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict]:
        super().reset(seed=seed)
        options = options or {}
        pose = _pose(options.get("pose"))
        if pose is None and self.pose_region is not None:
            pose = self.pose_region.sample(self.np_random, 1)[0]
        self.pose, self.primitive = pose, int(options.get("primitive", self.default_primitive))
        world = self._select(options.get("object"))
        world.reset(pose)  # None: the exact reset scene the demonstrations start from
        motors.command_hand(world, world.robot.open_targets)
        self._judge, self._step = EpisodeJudge(world), 0
        self.recorder = Recorder(self.cameras, self.image_size)
        self.recorder.record_step(world, -1, motors.arm_positions(world), False, False, [])
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        if self._judge is None:
            raise RuntimeError("call reset() before step()")
        world, judge, step = self.world, self._judge, self._step
        action = np.asarray(action, dtype=float)
        arm, closed = action[:-1], bool(action[-1] > 0.5)  # the gripper command is last
        motors.command_arm(world, arm)
        motors.command_hand(world, world.robot.close_targets[self.primitive] if closed
                            else world.robot.open_targets)
        for _ in range(SIM_STEPS_PER_CONTROL):
            pb.stepSimulation(physicsClientId=world.client)
            judge.watch_touch()
        ok, touch = judge.judge(step)
        self.recorder.record_step(world, step, arm, closed, ok, touch)
        self._step += 1
        terminated = judge.failed(step)
        truncated = not terminated and self._step >= self.horizon
        info = self._info()
        if terminated or truncated:
            info["is_success"] = judge.success and not terminated
        return self._observation(), float(ok), terminated, truncated, info

    def _observation(self) -> dict[str, np.ndarray]:
        row = {key: values[-1] for key, values in self.recorder.rows.items()}
        return observation(row, list(self.cameras))

    def _select(self, name: str | None) -> World:
        """The world of object ``name`` (None: drawn uniformly among several), made current."""
        from pipeline.objects.assets import asset_from_manifest

        names = list(self.manifests)
        if name is None:
            name = names[int(self.np_random.integers(len(names)))] if len(names) > 1 else names[0]
        if name not in self.manifests:
            raise ValueError(f"unknown object {name!r}; this environment has {', '.join(names)}")
        if name not in self._worlds:
            self._worlds[name] = World(self._cfg, asset_from_manifest(self.manifests[name]))
        self.world, self.manifest = self._worlds[name], self.manifests[name]
        self.task = f"grasp the {name.replace('_', ' ')} and lift it"
        return self.world

    def _info(self) -> dict:
        pose = self.pose or Perturbation()
        return {"is_success": False, "step": self._step, "object": self.manifest["name"],
                "pose": np.array([pose.dx, pose.dy, pose.dyaw]),
                "invalid_reason": (self._judge.invalid_reason if self._judge else None) or ""}

    def trajectory(self) -> dict[str, np.ndarray]:
        """The episode so far as the replay records it (first row: the initial state)."""
        return self.recorder.arrays()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return render(self.world, "front", self.image_size)

    def close(self) -> None:
        for world in self._worlds.values():
            world.close()
