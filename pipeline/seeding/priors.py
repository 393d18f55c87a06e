"""Object-aware genomes: approaches to the ingested object's surface, in genome space.

In the spirit of Huber et al. 2024 (contact-based priors for QD grasp sampling): instead of
uniform genomes, of which about 1 in 6 even touches the object on kuka_wsg50, sample a point
and its outward normal on the object's surface as the object rests in the world, and build the
three waypoints of a grasp along that normal: the robot's grasp centre ``far`` outside the
surface, then ``depth`` inside it (the gripper reaches contact on the way and the palmar reflex
closes it there), then ``lift`` straight up (success needs the object lifted at the end of the
episode, so an approach that ends inside the surface, far → near → inside, never succeeds).
The IK link is oriented so that the robot's ``approach_axis`` (a direction in the IK
link's frame, from its YAML: the fingers' direction for the parallel gripper, the palm normal
for the Allegro hand) points against the normal, with a random roll about it. ``encode`` turns
the waypoints into genes; a little Gaussian noise keeps neighbouring genomes apart.

A robot whose palmar reflex holds the arm for a third of the episode (the Allegro: 50 of 150
control steps) never gets past waypoint 2 once it touches: the plan pauses during the hold, so
the episode ends where waypoint 2 is planned, and an approach that lifts only at waypoint 3 lifts
nothing. Its YAML's ``prior:`` block (:func:`approach_params`) then lays the grasp out for that
(``early_lift``): waypoint 1 just outside the surface and a little low, waypoint 2 inside it and
already lifted (the line between them meets the surface near the sampled point, so the touch
comes as the hand arrives), waypoint 3 higher still; rolls near the one that turns the hand
least from its start pose (its 0.5 rad/s joints lag far behind a large turn, and swing the hand
about after the hold); and approaches whose hand points would be under the table dropped. On an
object too low for that to leave enough (under about 4 cm for the Allegro, whose open thumb
reaches 13 cm past its palm), those approaches are raised just clear of the table instead
(``raise_to_clear``); on the others raising measured worse, so they keep the layout.

The geometry needs the mesh, so it lives here, outside ``pipeline.qd``: an ``ObjectPrior`` is a
plain callable ``(rng, n) → (n, genome_size)`` that a method draws its fresh genomes from with
its own generator (``pipeline.qd.variation.Seeding``), which keeps searches deterministic and
checkpoints exact. Candidate surface points are fixed per object (seeded sampling); the
generator only picks among them.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pipeline.seeding.approach import ApproachParams, approach_params
from pipeline.seeding.hand_shape import open_hand_points, start_orientation
from pipeline.seeding.surface import cached_rows, first_fitting, oriented_surface, outside
from pipeline.sim.controller import encode
from pipeline.sim.robot_config import RobotConfig
from pipeline.util.errors import UserError

#: uniform: the paper's genomes; object: this module's; grasp: ``pipeline.seeding.antipodal``
PRIORS = ("uniform", "object", "grasp")
CLEARANCES = (0.005, 0.02, 0.05, 0.1)  #: m along the normal that must be outside the object


def robot_tool(cfg: RobotConfig) -> tuple[np.ndarray, np.ndarray]:
    """(approach axis, grasp centre) of the robot in its IK link's frame (robot YAML).

    Raises:
        UserError: the robot's YAML does not give them.
    """
    if cfg.approach_axis is None or cfg.grasp_centre is None:
        raise UserError(f"robot {cfg.name} has no approach_axis / grasp_centre in its YAML; "
                        f"--prior object needs them")
    axis, centre = np.asarray(cfg.approach_axis, float), np.asarray(cfg.grasp_centre, float)
    if axis.shape != (3,) or centre.shape != (3,) or not np.linalg.norm(axis) > 0:
        raise UserError(f"robot {cfg.name}: approach_axis and grasp_centre must be 3 numbers "
                        f"(a non-zero axis)")
    return axis / np.linalg.norm(axis), centre


def surface_candidates(manifest: dict, cfg: RobotConfig,
                       params: ApproachParams = ApproachParams()) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """(points, outward normals), world frame, of the resting object's usable surface
    (:func:`oriented_surface`), kept where the approach line is clear of the object and does not
    come from beneath the table.

    Raises:
        UserError: the asset's meshes are missing, or no usable surface point is left.
    """
    points, normals, planes = oriented_surface(manifest, cfg)
    keep = normals[:, 2] >= -params.max_down
    for d in (*CLEARANCES, params.far):
        keep &= outside(points + d * normals, planes)
    if not keep.any():
        raise UserError(f"{manifest.get('name', 'the object')}: no surface point can be "
                        f"approached from outside; use --prior uniform")
    return points[keep], normals[keep]


class ObjectPrior:
    """Genomes approaching the object's surface; call it as ``prior(rng, n)``.

    Args:
        cfg: the robot (workspace box, genome size, approach axis and grasp centre).
        points: (m, 3) world surface points to approach.
        normals: (m, 3) their outward unit normals.
        params: the approach's layout and noise.
    """

    def __init__(self, cfg: RobotConfig, points: np.ndarray, normals: np.ndarray,
                 params: ApproachParams = ApproachParams()) -> None:
        self.cfg, self.params = cfg, params
        self.points, self.normals = np.asarray(points, float), np.asarray(normals, float)
        self.axis, self.centre = robot_tool(cfg)
        m = len(self.points)  # per candidate, as drawn (cached_rows): its alignment, nearest roll
        self._align, self._roll = np.full((m, 3, 3), np.nan), np.full(m, np.nan)
        self.start = start_orientation(cfg) if params.roll_spread is not None else None
        self.clear_points = np.asarray(cfg.prior.get("clear_points") or [],
                                       float).reshape(-1, 3)
        if params.table_clearance is not None and not len(self.clear_points):
            self.clear_points = open_hand_points(cfg)  # none in the YAML: the model's
        #: m each approach may be raised by on this object (``ApproachParams.raise_to_clear``)
        self.raise_by = 0.0
        #: m above the table top the clear points must stay on this object (None: unchecked)
        self.table_clearance = params.table_clearance
        if params.raise_to_clear > 0 and self._sample()[1].mean() < params.raise_below:
            lower = params.low_table_clearance  # a low object (the field's comment)
            if lower is not None:
                self.table_clearance = lower
            if lower is None or self._sample()[1].mean() < params.raise_below:
                self.raise_by = params.raise_to_clear

    def waypoints(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
        """(positions (n, 3, 3), quaternions (n, 3, 4), surface point index (n,)) of ``n``
        grasps, each inside the workspace box (candidates outside are drawn again; the lift
        stops at the box's top)."""
        def draw() -> tuple:
            k = rng.integers(0, len(self.points), size=2 * n + 8)
            return (*self._layout(rng, k, self.normals[k], self._aligned(k), self.raise_by), k)

        return first_fitting(n, 100, draw, self._refusal)

    def _sample(self, raise_by: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(IK link positions, which fit) of 1,000 approaches laid out with seed 0."""
        rng = np.random.default_rng(0)
        k = rng.integers(0, len(self.points), size=1000)
        links, _, fits = self._layout(rng, k, self.normals[k], self._aligned(k), raise_by)
        return links, fits

    def _refusal(self) -> str:
        """Why no approach fits, with the shares of 1,000 laid out (seed 0): the workspace box,
        or the hand's ``clear_points`` in the table (the Allegro over an object under 4 cm)."""
        cfg = self.cfg
        height = (self.points[:, 2].max() - cfg.table_top_z) * 100
        links, clear = self._sample(self.raise_by)
        low, high = cfg.workspace.low, cfg.workspace.high
        boxed = np.all((links >= low) & (links <= high), axis=(1, 2))
        raised = f" (raised by up to {self.raise_by * 100:g} cm)" if self.raise_by else ""
        if self.table_clearance is not None and boxed.mean() > 2 * max(clear.mean(), 0.005):
            return (f"{cfg.name}: the object prior's approaches put the hand in the table: of "
                    f"1,000 laid out on this object ({height:.1f} cm tall){raised}, "
                    f"{boxed.sum()} fit the workspace box and {clear.sum()} keep the hand's "
                    f"prior: clear_points {self.table_clearance * 100:g} cm above the table top; "
                    f"use --prior uniform")
        return (f"{cfg.name}: the object's approaches do not fit its workspace box ({boxed.sum()} "
                f"of 1,000 laid out do); use --prior uniform")

    def _aligned(self, k: np.ndarray) -> Rotation:
        """Per candidate ``k``, the rotation that points the robot's approach axis against its
        surface normal (before the roll)."""
        return Rotation.from_matrix(cached_rows(self._align, k, lambda i: Rotation.align_vectors(
            [-self.normals[i]], [self.axis])[0].as_matrix()))

    def _layout(self, rng: np.random.Generator, k: np.ndarray, n_out: np.ndarray,
                align: Rotation, raise_by: float) -> tuple[np.ndarray, Rotation, np.ndarray]:
        """(IK link positions (m, 3, 3), orientations, which fit) of the candidates ``k`` in the
        robot's own layout (``early_lift``, ``roll_spread``, ``table_clearance``), each raised by
        up to ``raise_by`` to clear the table."""
        p, low, high = self.params, self.cfg.workspace.low, self.cfg.workspace.high
        if p.roll_spread is None:
            roll = rng.uniform(0.0, 2.0 * np.pi, size=len(k))
        else:
            roll = self._nearest_roll(k) + rng.uniform(-p.roll_spread, p.roll_spread, len(k))
        rot = Rotation.from_rotvec(n_out * roll[:, None]) * align
        centre = rot.apply(self.centre)
        up, point = np.array([0.0, 0.0, 1.0]), self.points[k]
        if p.early_lift:
            inside = point - p.depth * n_out + p.lift * up
            links = np.stack([point + p.far * n_out - p.drop * up - centre, inside - centre,
                              inside + p.extra_lift * up - centre], axis=1)
            links[:, 1:] = np.minimum(links[:, 1:], high)
        else:
            first, inside = point + p.far * n_out - centre, point - p.depth * n_out - centre
            links = np.stack([first, inside, np.minimum(inside + p.lift * up, high)], axis=1)
        clear = np.ones(len(k), bool)
        if self.table_clearance is not None:  # the hand's lowest point at waypoints 1 and 2
            # z of every clear point under every rotation (the sum as Rotation.apply does it)
            lowest = np.einsum("ij,kj->ik", rot.as_matrix()[:, 2, :],
                               self.clear_points).min(axis=1)
            floor = self.cfg.table_top_z + self.table_clearance
            short = np.maximum(floor - (links[:, :2, 2] + lowest[:, None]), 0.0)
            clear = np.all(short <= raise_by, axis=1)
            links[:, :, 2] += np.where(clear[:, None], short[:, [0, 1, 1]], 0.0)
            links[:, :, 2] = np.minimum(links[:, :, 2], high[2])
            clear &= np.all(links[:, :2, 2] + lowest[:, None] > floor - 1e-9, axis=1)
        fits = np.all((links >= low) & (links <= high), axis=(1, 2))
        return links, rot, fits & clear

    def _nearest_roll(self, k: np.ndarray) -> np.ndarray:
        """Per candidate ``k``, the roll about its normal (on a 5° grid) that brings the IK link
        closest to its orientation at the start of an episode."""
        grid = np.linspace(0.0, 2.0 * np.pi, 72, endpoint=False)
        self._aligned(k)  # the alignments nearest() reads, filled if not yet

        def nearest(i: int) -> float:
            turns = (Rotation.from_rotvec(self.normals[i][None, :] * grid[:, None])
                     * Rotation.from_matrix(self._align[i]))
            return grid[np.argmin((self.start.inv() * turns).magnitude())]
        return cached_rows(self._roll, k, nearest)

    def __call__(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` genomes in [-1, 1], drawn with ``rng``."""
        positions, quaternions, _ = self.waypoints(rng, n)
        primitive = rng.uniform(-1.0, 1.0, size=n)  # ignored by encode for the wsg50
        genomes = encode(positions, quaternions, self.cfg, primitive)
        genomes = genomes + rng.normal(0.0, self.params.noise, size=genomes.shape)
        return np.clip(genomes, -1.0, 1.0)


def object_prior(manifest: dict, cfg: RobotConfig,
                 params: ApproachParams | None = None) -> ObjectPrior:
    """The object prior of the ingested object ``manifest`` (ingest's ``object.json``) for
    ``cfg``, laid out by ``params`` (None: the robot's, :func:`approach_params`).

    Raises:
        UserError: the robot lacks its tool geometry, or the object has no usable surface.
    """
    robot_tool(cfg)  # before the meshes: the cheaper error first
    params = approach_params(cfg) if params is None else params
    return ObjectPrior(cfg, *surface_candidates(manifest, cfg, params), params)
