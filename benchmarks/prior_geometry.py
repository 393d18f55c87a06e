"""Geometry for ``prior_diagnosis.py``: the WSG50's fingers measured in the simulator, the
object's width along a line (its collision hulls), and variants of the object prior.

Nothing here changes the library: the variants subclass ``pipeline.priors.ObjectPrior`` and
override only how an approach is laid out (``_layout``) and how much noise its genes get.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from pipeline.objects.mesh import read_obj_groups
from pipeline.seeding.approach import ApproachParams
from pipeline.seeding.priors import ObjectPrior, start_orientation, surface_candidates
from pipeline.sim.bullet import pb
from pipeline.sim.controller import decode, encode
from pipeline.sim.robot_config import RobotConfig
from pipeline.sim.robots import load_robot
from pipeline.sim.scene import object_rest_position

EULER_GENES = np.array([3, 4, 5, 9, 10, 11, 15, 16, 17])  #: the orientation genes
TIP_LINKS = (10, 13)  #: the WSG50's finger tips (left, right)
LEFT, RIGHT = frozenset({8, 9, 10}), frozenset({11, 12, 13})  #: finger links per side
RIGID_LINKS = (6, 7, 8, 9, 10, 11, 12, 13)  #: the IK link and everything fixed to it
LEVELS = np.round(np.arange(0.10, 0.3001, 0.005), 3)  #: IK-frame z of the gap profile
PROBE = 1.0  #: m: how far out the support probe's slab sits


class Gripper:
    """The WSG50 of ``cfg`` alone in a pybullet client, measured in its IK link's frame: the
    gap between its fingers along their closing axis (x) at each distance along the approach
    axis (z), hand open or closed, and its support function (farthest extent in a direction)."""

    def __init__(self, cfg: RobotConfig) -> None:
        self.client = c = pb.connect(pb.DIRECT)
        self.robot = load_robot(cfg, c)
        slab = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[5, 5, 0.001], physicsClientId=c)
        self.slab = pb.createMultiBody(0, slab, -1, [0, 0, 10], physicsClientId=c)
        self._support: dict[tuple, float] = {}
        self.set_hand("open")

    def set_hand(self, state: str) -> None:
        targets = self.robot.open_targets if state == "open" else self.robot.close_targets[0]
        for j, q in zip(self.robot.hand_joints, targets, strict=True):
            pb.resetJointState(self.robot.body, j, float(q), physicsClientId=self.client)
        pb.performCollisionDetection(physicsClientId=self.client)
        self.state = state
        s = pb.getLinkState(self.robot.body, self.robot.ik_link, computeForwardKinematics=True,
                            physicsClientId=self.client)
        self.origin, self.quat = np.array(s[4]), s[5]
        self.rotation = Rotation.from_quat(self.quat)

    def gap_profile(self, y: float) -> list[float | None]:
        """Per level of ``LEVELS``: the free width between the fingers along x, through the
        IK-frame line (·, y, level) (None: no finger on one side at that level)."""
        gaps = []
        for z in LEVELS:
            start = self.origin + self.rotation.apply([0.0, y, z])
            ends = [self.origin + self.rotation.apply([s * 0.3, y, z]) for s in (-1, 1)]
            hits = pb.rayTestBatch([start.tolist()] * 2, [e.tolist() for e in ends],
                                   physicsClientId=self.client)
            ok = all(h[0] == self.robot.body and h[1] in LEFT | RIGHT for h in hits)
            gaps.append(round(0.3 * (hits[0][2] + hits[1][2]), 4) if ok else None)
        return gaps

    def support(self, u: np.ndarray, links=RIGID_LINKS) -> float:
        """max over the ``links``' collision shapes of x·u, x in the IK frame (u a unit vector
        there): a slab probe ``PROBE`` out along u, its closest distance to the links."""
        key = (self.state, links, *np.round(u, 3))
        if key not in self._support:
            c, w = self.client, self.rotation.apply(u)
            quat = Rotation.align_vectors([w], [[0.0, 0.0, 1.0]])[0].as_quat()
            pb.resetBasePositionAndOrientation(self.slab, (self.origin + PROBE * w).tolist(),
                                               quat.tolist(), physicsClientId=c)
            d = min(p[8] for link in links for p in pb.getClosestPoints(
                self.robot.body, self.slab, 2 * PROBE, linkIndexA=link, physicsClientId=c))
            self._support[key] = PROBE - 0.001 - d
        return self._support[key]

    def lowest(self, rotations: Rotation, links=RIGID_LINKS) -> np.ndarray:
        """Per IK-link orientation: how far below the IK link's origin the links reach."""
        down = rotations.inv().apply(np.array([0.0, 0.0, -1.0]))
        return np.array([self.support(u / np.linalg.norm(u), links) for u in np.atleast_2d(down)])

    def close(self) -> None:
        pb.disconnect(self.client)


class Hulls:
    """The resting object's collision hulls (world frame) as half-space inequalities."""

    def __init__(self, manifest: dict, cfg: RobotConfig) -> None:
        folder = Path(manifest["urdf"]).parent
        rotation = Rotation.from_quat(manifest["resting_pose"]["orientation"])
        origin = object_rest_position(cfg, float(
            manifest["resting_pose"]["com_height_above_table"]))
        self.planes = [ConvexHull(rotation.apply(h.vertices) + origin).equations
                       for h in read_obj_groups(folder / "collision.obj")]

    def chord(self, points: np.ndarray, axes: np.ndarray) -> np.ndarray:
        """The object's extent along each line point + t·axis (0 where the line misses it):
        the span from the first hull it enters to the last one it leaves."""
        points, axes = np.atleast_2d(points), np.atleast_2d(axes)
        lo_all = np.full(len(points), np.inf)
        hi_all = np.full(len(points), -np.inf)
        for eq in self.planes:
            num = points @ eq[:, :3].T + eq[:, 3]
            den = axes @ eq[:, :3].T
            with np.errstate(divide="ignore", invalid="ignore"):
                t = -num / den
            lo = np.where(den < 0, t, -np.inf).max(axis=1)
            hi = np.where(den > 0, t, np.inf).min(axis=1)
            empty = (lo > hi) | np.any((den == 0) & (num > 0), axis=1)
            lo_all = np.where(empty, lo_all, np.minimum(lo_all, lo))
            hi_all = np.where(empty, hi_all, np.maximum(hi_all, hi))
        return np.where(hi_all > lo_all, hi_all - lo_all, 0.0)


@dataclass(frozen=True)
class Variant:
    """How a variant lays out an approach, beside the library's object prior."""

    #: random: uniform roll (the library's default); narrow: ``VariantPrior._narrow_roll``;
    #: nearest: within ± ``roll_spread`` of the roll that turns the IK link least from its
    #: start orientation (the library's ``ApproachParams.roll_spread``, the Allegro's layout)
    roll: str = "random"
    roll_spread: float = 0.5  #: rad, for ``roll="nearest"
    rot_noise: bool = True  #: the Euler genes get the prior's noise too (the library)
    max_tilt: float | None = None  #: degrees: only approaches within this of straight down
    table: str | None = None  #: filter: drop approaches whose gripper reaches below the table
    #: at waypoints 1 and 2; raise: lift waypoint 2 (and so 3) until it does not
    clearance: float = 0.005  #: m above the table top for ``table``
    hand: str = "open"  #: the hand state whose extent ``table`` keeps above the table
    #: first: the palmar reflex closes at the first touch of any finger link (the library);
    #: both: the touch (reflex and descriptor) counts only once both fingers touch the object
    #: (a controller change, measured on the library prior's own genomes)
    reflex: str = "first"

    def to_dict(self) -> dict:
        return asdict(self)


class VariantPrior(ObjectPrior):
    """The library's object prior with one layout change (``Variant``)."""

    def __init__(self, cfg: RobotConfig, manifest: dict, variant: Variant, gripper: Gripper,
                 hulls: Hulls) -> None:
        params = ApproachParams()
        super().__init__(cfg, *surface_candidates(manifest, cfg, params), params)
        self.variant, self.gripper, self.hulls = variant, gripper, hulls
        if variant.roll == "nearest":
            self.start = start_orientation(cfg)

    def _layout(self, rng, k, n_out, align, raise_by=0.0):  # raise_by: the base class's, unused
        p, v, low, high = self.params, self.variant, self.cfg.workspace.low, self.cfg.workspace.high
        if v.roll == "random":
            roll = rng.uniform(0.0, 2.0 * np.pi, size=len(k))
        elif v.roll == "nearest":
            roll = self._nearest_roll(k) + rng.uniform(-v.roll_spread, v.roll_spread, len(k))
        else:
            roll = self._narrow_roll(rng, k, n_out, align)
        rot = Rotation.from_rotvec(n_out * roll[:, None]) * align
        centre, point = rot.apply(self.centre), self.points[k]
        first, inside = point + p.far * n_out - centre, point - p.depth * n_out - centre
        floor = self.cfg.table_top_z + v.clearance
        if v.table is not None:
            self.gripper.set_hand(v.hand)
            reach = self.gripper.lowest(rot)
            self.gripper.set_hand("open")
        if v.table == "raise":
            inside[:, 2] += np.maximum(0.0, floor - (inside[:, 2] - reach))
        links = np.stack([first, inside, np.minimum(inside + p.lift * np.array([0, 0, 1.0]),
                                                    high)], axis=1)
        fits = np.all((links >= low) & (links <= high), axis=(1, 2))
        if v.max_tilt is not None:
            fits &= n_out[:, 2] >= np.cos(np.radians(v.max_tilt))
        if v.table == "filter":
            fits &= np.all(links[:, :2, 2] - reach[:, None] >= floor, axis=1)
        return links, rot, fits

    def _narrow_roll(self, rng, k, n_out, align) -> np.ndarray:
        """Per candidate, a roll that puts the closing axis (IK x) along the narrowest width of
        the object through the grasp centre (on a 5° grid; among widths within 5 mm of the
        narrowest, one at random; the gripper's side, roll or roll + π, at random)."""
        grid = np.linspace(0.0, np.pi, 36, endpoint=False)
        centres = self.points[k] - self.params.depth * n_out
        best = np.empty(len(k))
        for j in range(len(k)):
            turns = Rotation.from_rotvec(n_out[j][None, :] * grid[:, None]) * align[j]
            widths = self.hulls.chord(np.repeat(centres[j][None], len(grid), 0),
                                      turns.apply([1.0, 0.0, 0.0]))
            widths = np.where(widths > 0, widths, np.inf)
            if not np.isfinite(widths).any():
                best[j] = rng.uniform(0.0, np.pi)
                continue
            near = np.flatnonzero(widths <= widths.min() + 0.005)
            best[j] = grid[rng.choice(near)]
        return best + np.pi * rng.integers(0, 2, size=len(k))


def draw(prior: ObjectPrior, rng: np.random.Generator, n: int,
         rot_noise: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(genomes, surface point index) of ``n`` draws, exactly as ``prior(rng, n)`` draws them
    (with ``rot_noise`` false, the same draws with the Euler genes' noise left out)."""
    positions, quaternions, chosen = prior.waypoints(rng, n)
    primitive = rng.uniform(-1.0, 1.0, size=n)
    genomes = encode(positions, quaternions, prior.cfg, primitive)
    noise = rng.normal(0.0, prior.params.noise, size=genomes.shape)
    if not rot_noise:
        noise[:, EULER_GENES] = 0.0
    return np.clip(genomes + noise, -1.0, 1.0), chosen


def genome_geometry(genome: np.ndarray, index: int, prior: ObjectPrior, gripper: Gripper,
                    hulls: Hulls, table_top: float) -> dict:
    """What the genome plans at waypoint 2 (decoded, noise included): approach direction, the
    closing axis and the object's width along it, the fingers' height above the table."""
    cfg = prior.cfg
    wp = decode(genome, cfg)
    rot = Rotation.from_quat(wp.quaternions)
    approach = rot[1].apply(prior.axis)
    closing = rot[1].apply([1.0, 0.0, 0.0])
    centre = wp.positions[1] + rot[1].apply(prior.centre)
    planned = prior.points[index] - prior.params.depth * prior.normals[index]
    offsets = (-0.03, -0.015, 0.0, 0.015, 0.03, 0.045)  # along the approach: palm → tips
    widths = hulls.chord(centre + np.outer(offsets, approach), np.tile(closing, (6, 1)))
    gripper.set_hand("open")
    tips_open = [wp.positions[i][2] - gripper.lowest(rot[i], TIP_LINKS)[0] for i in (0, 1)]
    low_open = wp.positions[1][2] - gripper.lowest(rot[1])[0]
    gripper.set_hand("closed")
    tips_closed = wp.positions[1][2] - gripper.lowest(rot[1], TIP_LINKS)[0]
    gripper.set_hand("open")
    return {
        "point": prior.points[index].round(4).tolist(),
        "normal": prior.normals[index].round(3).tolist(),
        "approach_deg": round(float(np.degrees(np.arccos(np.clip(-approach[2], -1, 1)))), 1),
        "normal_deg": round(float(np.degrees(np.arccos(np.clip(prior.normals[index][2], -1,
                                                                     1)))), 1),
        "closing_elev_deg": round(float(np.degrees(np.arcsin(abs(closing[2])))), 1),
        "width_centre": round(float(widths[2]), 4),
        "width_max": round(float(widths.max()), 4),
        "centre_height": round(float(centre[2] - table_top), 4),
        "centre_error": round(float(np.linalg.norm(centre - planned)), 4),
        "tips_wp1": round(float(tips_open[0] - table_top), 4),
        "tips_wp2": round(float(tips_open[1] - table_top), 4),
        "tips_wp2_closed": round(float(tips_closed - table_top), 4),
        "gripper_wp2": round(float(low_open - table_top), 4),
    }
