"""The grasp prior: antipodal pinches laid out from the gripper's geometry, for any object.

The object prior (``pipeline.seeding.priors``) approaches one surface point along its normal
with a random roll, blind to the gripper's opening and to the table: on low objects its open
fingertips end under the table top (``benchmarks/results/prior_diagnosis/``). This prior does
what ACRONYM, Dex-Net and GPD do for parallel grippers. It samples **antipodal pairs** on the
resting object: a surface point, the opposite surface along the inward normal through the
collision hulls, a width the gripper's opening fits, and an opposite normal inside the friction
cone. The closing axis runs along the pair. Approaches are sampled around that axis, never from
below, and kept only where the open fingers stay above the table, the three waypoints fit the
workspace box and the arm, played along the plan on a robot-only copy, arrives at waypoint 2
(``pipeline.sim.reach``). The layout: waypoint 1 backed off ``far`` along the approach,
waypoint 2 with the robot's pinch point (``grasp.centre`` of its YAML, where closing fingers
meet) on the pair's midpoint (give or take ``depth_spread`` along the approach), waypoint 3 that
lifted ``lift``.

It is meant for the ``waypoint`` closing rule (``pipeline.sim.fidelity.CLOSINGS``): the V of
open fingers straddles a low object without touching it, and the hand closes at waypoint 2.

The gripper is the robot YAML's ``grasp:`` block (``pipeline.seeding.gripper``). Pairs are
fixed per object (seeded sampling); a generator only picks among them, so searches stay
deterministic and checkpoints exact.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from pipeline.seeding.families import long_axis
from pipeline.seeding.gripper import GripperGeometry, gripper_geometry
from pipeline.seeding.surface import first_fitting, oriented_surface, outside
from pipeline.sim.controller import encode
from pipeline.sim.reach import ArmReach
from pipeline.sim.robot_config import RobotConfig
from pipeline.util.errors import UserError

UP = np.array([0.0, 0.0, 1.0])
PLANE_BAND = 0.1  #: rad either side of the arm's plane (GraspPrior._in_reach_plane)
FEASIBILITY_ANGLES = 24  #: approaches per pair tried before it is dropped (GraspPrior.laid_out)
MAX_COVER = 0.010  #: m of collision hull over a surface point beyond which it is not pinched


@dataclass(frozen=True)
class PinchParams:
    """Which pairs and approaches the prior keeps, and how it lays them out (metres)."""

    friction_deg: float = 30.0  #: the opposite normal within this of the pair's axis
    margin: float = 0.01  #: the pair at most ``max_opening - margin`` wide
    clearance: float = 0.01  #: the pinch point and the open fingers this far above the table
    max_up: float = 0.0  #: approach directions with z above this are not used (from below)
    far: float = 0.12  #: waypoint 1: backed off this far along the approach
    lift: float = 0.15  #: waypoint 3: waypoint 2 raised this much (within the box)
    depth_spread: float = 0.02  #: the pinch point moves U(-d, d) along the approach
    noise: float = 0.01  #: σ of the Gaussian noise added to every gene
    reach: bool = True  #: keep only pinches the arm reaches (``pipeline.sim.reach``)


def antipodal_pairs(points: np.ndarray, normals: np.ndarray, planes: list[np.ndarray],
                    widths: tuple[float, float], friction_deg: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(midpoints (m, 3), unit closing axes (m, 3), widths (m,)) of the antipodal pairs of the
    collision surface near the sampled ``points``: each point moved out along its normal onto
    the union of convex hulls (dropped where they cover it by more than ``MAX_COVER``), then
    along the inward normal through that union to where the ray leaves it; kept where that
    exit face's outward normal opposes the point's within ``friction_deg`` and the width is
    within ``widths`` (min, max)."""
    inward = -normals
    start = points + 0.002 * inward
    # The points come from the visual mesh, the fingers meet the collision hulls. V-HACD's
    # hulls lie up to a few mm outside the visual surface (most points of the mug and drill
    # lie 2-4 mm under them), so each pair is measured from where its ray leaves the hulls;
    # a face they cover deeply (a hole's wall, a handle's inside that V-HACD filled) is no
    # surface in the simulation, and a "pair" from it ends in mid-hull (the foam brick's holes
    # gave 2.4 cm pairs under its top).
    near, _ = _through(start, normals, planes)
    cover = np.einsum("ij,ij->i", near - points, normals)
    exposed = ~outside(start, planes) & (cover <= MAX_COVER)
    exit_point, exit_normal = _through(near - 0.002 * normals, inward, planes)
    width = np.linalg.norm(exit_point - near, axis=1)
    opposed = np.einsum("ij,ij->i", np.nan_to_num(exit_normal), normals)
    keep = (exposed & np.isfinite(exit_normal[:, 0]) & (width >= max(widths[0], 0.004))
            & (width <= widths[1])
            & (opposed <= -np.cos(np.radians(friction_deg))))
    return 0.5 * (near[keep] + exit_point[keep]), inward[keep], width[keep]


def _through(points: np.ndarray, direction: np.ndarray,
             planes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(where, exit face normal) of rays from ``points`` along ``direction`` (per point) leaving
    the union of convex hulls, hull to hull: a concave object is the union of several (a point
    outside every hull stays put, with a NaN normal)."""
    exit_point, exit_normal = points.copy(), np.full_like(points, np.nan)
    for _ in range(8):
        t, m = _leave(exit_point, direction, planes)
        moved = np.isfinite(t) & (t > 0)
        exit_point[moved] += (t[moved] + 1e-4)[:, None] * direction[moved]
        exit_normal[moved] = m[moved]
        if not moved.any():
            break
    return exit_point, exit_normal


def _leave(points: np.ndarray, direction: np.ndarray,
           planes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per point inside some hull: how far along ``direction`` it leaves the farthest-reaching
    such hull, and that hull's exit face normal (inf/NaN outside every hull)."""
    best_t = np.full(len(points), -np.inf)
    best_n = np.full(points.shape, np.nan)
    for eq in planes:
        normal, offset = eq[:, :3], eq[:, 3]
        inside = np.all(points @ normal.T + offset <= 1e-9, axis=1)
        speed = direction @ normal.T  # (m, faces): > 0 where the ray heads out of the face
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(speed > 1e-12, -(points @ normal.T + offset) / speed, np.inf)
        face = np.argmin(t, axis=1)
        t_exit = t[np.arange(len(points)), face]
        better = inside & (t_exit > best_t) & np.isfinite(t_exit)
        best_t[better], best_n[better] = t_exit[better], normal[face[better]]
    best_t[~np.isfinite(best_t)] = np.inf
    return np.where(np.isinf(best_t), np.inf, best_t), best_n


class GraspPrior:
    """Genomes pinching the object at antipodal pairs; call it as ``prior(rng, n)``.

    Args:
        cfg: the robot (workspace box, genome size, table height).
        gripper: its geometry.
        midpoints: (m, 3) world midpoints of the pairs.
        axes: (m, 3) their unit closing axes.
        widths: (m,) their widths (where the pinch goes for a fixed jaw).
        params: which approaches are kept, the layout and the noise.
        long_axis: the object's long horizontal axis (``pipeline.seeding.families``), or None.
    """

    def __init__(self, cfg: RobotConfig, gripper: GripperGeometry, midpoints: np.ndarray,
                 axes: np.ndarray, widths: np.ndarray,
                 params: PinchParams = PinchParams(), long_axis: np.ndarray | None = None
                 ) -> None:
        self.cfg, self.gripper, self.params = cfg, gripper, params
        self.long_axis = long_axis
        self.midpoints, self.axes = np.asarray(midpoints, float), np.asarray(axes, float)
        self.widths = np.asarray(widths, float)
        self._pinch_points = gripper.pinch_points(self.widths)
        self._depths = gripper.pinch_depths(self.widths)
        link = np.stack([gripper.approach, gripper.closing,
                         np.cross(gripper.approach, gripper.closing)], axis=1)
        self._link_inv = link.T  #: the link triad's inverse (orthonormal)
        self._reach: ArmReach | None = None  #: built on first use (a pybullet client)

    def waypoints(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
        """(IK-link positions (n, 3, 3), quaternions (n, 3, 4), pair index (n,)) of ``n``
        pinches whose approach passes the table and box checks (drawn again until it does)."""
        def draw() -> tuple:
            k = rng.integers(0, len(self.midpoints), size=2 * n + 8)
            links, rot, fits = self.layout(rng, k)
            if self.params.reach:
                fits &= self.reached(links, rot, fits)
            return links, rot, fits, k

        return first_fitting(n, 200, draw, f"{self.cfg.name}: no pinch of the object fits its "
                                           f"workspace box above the table; use --prior "
                                           f"object or uniform")

    def layout(self, rng: np.random.Generator, k: np.ndarray) -> tuple[np.ndarray, Rotation,
                                                                         np.ndarray]:
        """(IK link positions (m, 3, 3), orientations, which pass) of pairs ``k``, each with an
        approach drawn uniformly around its closing axis and a random closing sign."""
        sign = rng.choice([-1.0, 1.0], size=len(k))
        phi = rng.uniform(0.0, 2.0 * np.pi, size=len(k))
        spread = rng.uniform(-self.params.depth_spread, self.params.depth_spread, len(k))
        return self.layout_at(k, sign, phi, spread)

    def layout_at(self, k: np.ndarray, sign: np.ndarray, phi: np.ndarray,
                  spread: np.ndarray) -> tuple[np.ndarray, Rotation, np.ndarray]:
        """``layout`` of pairs ``k`` with the closing sign, the angle of the approach around
        the closing axis and the pinch's shift along the approach given."""
        p, g, cfg = self.params, self.gripper, self.cfg
        axis = self.axes[k] * sign[:, None]
        u = np.cross(axis, UP)
        small = np.linalg.norm(u, axis=1) < 1e-6  # a vertical pair: any horizontal u
        u[small] = np.cross(axis[small], [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        v = np.cross(axis, u)
        if len(cfg.arm_joints) < 6:
            phi = self._in_reach_plane(phi, self.midpoints[k], u, v)
        approach = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v
        world = np.stack([approach, axis, np.cross(approach, axis)], axis=2)
        rot = Rotation.from_matrix(world @ self._link_inv)
        pinch = self.midpoints[k] + spread[:, None] * approach
        second = pinch - rot.apply(self._pinch_points[k] if g.shifts_pinch else g.centre)
        low, high = cfg.workspace.low, cfg.workspace.high
        links = np.stack([second - p.far * approach, second,
                          np.minimum(second + p.lift * UP, high)], axis=1)
        floor = cfg.table_top_z + p.clearance
        # A pinch deeper than the centre (pinch_depths) puts the open tips that much past the
        # pair: on a low object, under the table unless the approach is tilted.
        tips_z = pinch[:, 2] - np.minimum(self._depths[k], 0.0) * approach[:, 2]
        lowest_finger = (np.minimum(pinch[:, 2], tips_z)
                         - 0.5 * g.max_opening * np.abs(axis[:, 2]))
        fits = (np.all((links >= low) & (links <= high), axis=(1, 2))
                & (approach[:, 2] <= p.max_up) & (pinch[:, 2] >= floor)
                & (lowest_finger >= floor - p.clearance))
        return links, rot, fits

    def _in_reach_plane(self, phi: np.ndarray, targets: np.ndarray, u: np.ndarray,
                        v: np.ndarray) -> np.ndarray:
        """``phi`` (uniform in [0, 2π)) mapped to approaches within ``PLANE_BAND`` of the
        vertical plane through the arm's base and each target. An arm of fewer than 6 joints
        (the SO-101's 5: a pan, three pitches, a roll) points its fingers only in that plane:
        of uniform approaches 1.7 % arrived, and the draws took 43 s of one core per 100
        genomes while the workers waited."""
        radial = targets - np.asarray(self.cfg.base_position, float)
        normal = np.cross(UP, radial * [1.0, 1.0, 0.0])
        length = np.linalg.norm(normal, axis=1)
        normal = normal / np.maximum(length, 1e-9)[:, None]
        # cos φ (u·n) + sin φ (v·n) = 0: the approach lies in the plane; two such φ, π apart.
        plane = np.arctan2(-np.einsum("ij,ij->i", u, normal), np.einsum("ij,ij->i", v, normal))
        branch = np.floor(phi / np.pi)
        offset = (phi / np.pi - branch - 0.5) * 2.0 * PLANE_BAND
        mapped = plane + np.pi * branch + offset
        return np.where(length > 1e-6, mapped, phi)  # right above the base: any plane

    def laid_out(self, angles: int = FEASIBILITY_ANGLES) -> np.ndarray:
        """Which pairs some layout passes (the table and box checks; not the arm's reach): of
        ``angles`` approaches evenly around the closing axis, either sign, the pinch unshifted.
        A pair no approach passes only costs draws (a marker lying flat: 3,483 of its 3,505
        pairs need the fingers in the table)."""
        m = len(self.midpoints)
        k = np.repeat(np.arange(m), 2 * angles)
        sign = np.tile(np.repeat([-1.0, 1.0], angles), m)
        phi = np.tile(np.linspace(0.0, 2.0 * np.pi, angles, endpoint=False), 2 * m)
        _, _, fits = self.layout_at(k, sign, phi, np.zeros(len(k)))
        return fits.reshape(m, 2 * angles).any(axis=1)

    def reached(self, links: np.ndarray, rot: Rotation, fits: np.ndarray) -> np.ndarray:
        """Which of the fitting layouts' waypoint 2 the arm arrives at."""
        if self._reach is None:
            self._reach = ArmReach(self.cfg)
        quats = rot.as_quat()
        out = np.zeros(len(links), dtype=bool)
        for i in np.flatnonzero(fits):
            out[i] = self._reach.arrives(links[i], np.repeat(quats[i][None], 3, axis=0))
        return out

    def __call__(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` genomes in [-1, 1], drawn with ``rng``."""
        positions, quaternions, _ = self.waypoints(rng, n)
        return self.genomes(rng, positions, quaternions)

    def genomes(self, rng: np.random.Generator, positions: np.ndarray,
                quaternions: np.ndarray) -> np.ndarray:
        """Genomes of laid-out ``waypoints``, with the prior's noise drawn with ``rng``."""
        n = len(positions)
        primitive = rng.uniform(-1.0, 1.0, size=n)  # ignored by encode for a parallel gripper
        genomes = encode(positions, quaternions, self.cfg, primitive)
        genomes = genomes + rng.normal(0.0, self.params.noise, size=genomes.shape)
        return np.clip(genomes, -1.0, 1.0)


def grasp_prior(manifest: dict, cfg: RobotConfig,
                params: PinchParams = PinchParams()) -> GraspPrior:
    """The grasp prior of the ingested object ``manifest`` for ``cfg``.

    Raises:
        UserError: the robot has no gripper geometry, or no pair of the object fits its opening.
    """
    gripper = gripper_geometry(cfg)  # before the meshes: the cheaper error first
    points, normals, planes = oriented_surface(manifest, cfg)
    widths = (gripper.thinnest, gripper.max_opening - params.margin)
    midpoints, axes, pair_widths = antipodal_pairs(points, normals, planes, widths,
                                                   params.friction_deg)
    if not len(midpoints):
        raise UserError(f"{manifest.get('name', 'the object')}: no antipodal pair of its surface "
                        f"fits {cfg.name}'s opening ({gripper.max_opening * 100:.1f} cm); use "
                        f"--prior object or uniform")
    axis = long_axis(points)
    prior = GraspPrior(cfg, gripper, midpoints, axes, pair_widths, params, axis)
    kept = prior.laid_out()
    if kept.all() or not kept.any():  # none: the draws say so (first_fitting's refusal)
        return prior
    return GraspPrior(cfg, gripper, midpoints[kept], axes[kept], pair_widths[kept], params,
                      axis)


def grasp_prior_settings(params: PinchParams = PinchParams()) -> dict:
    """What generate records of the grasp prior."""
    return {"kind": "grasp", **asdict(params)}
