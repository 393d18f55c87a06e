"""Whether a robot's hand can hold an object at all, told before a search spends its budget.

Three reasons, each with its numbers, from the robot YAML's ``grasp:`` block and the ingested
object: heavier than the grip holds (``max_payload``, measured by
``benchmarks/gripper_limits.py``); wider than the opening in every direction (no antipodal pair
of its surface between the closed and the open fingers' gap; the narrowest pair is reported);
out of the arm's reach (no pinch that fits above the table and in the workspace box has the arm
arriving at it, among the first ``REACH_TRIES`` the grasp prior lays out). A robot without a
``grasp:`` block is not judged (its hand's limits are not described). An object the hand may
hold but by few of its pinches (a marker, scissors: thinner than the closed fingers almost
everywhere) gets a warning with the share that fits (``FEW_FITTING``).
"""

from __future__ import annotations

import numpy as np

from pipeline.seeding.antipodal import GraspPrior, PinchParams, antipodal_pairs
from pipeline.seeding.gripper import gripper_geometry
from pipeline.seeding.surface import oriented_surface
from pipeline.sim.robot_config import RobotConfig

REACH_TRIES = 64  #: pinches laid out (table and box checks passed) before "out of reach"
ROUNDS = 20  #: draws of REACH_TRIES candidates at most
#: Below this share of an object's antipodal pairs fitting the fingers, ingest warns that grasps
#: will be few. The three held-out objects with the fewest validated grasps per CPU-hour had
#: the smallest shares (kuka_wsg50: large_marker 0.6 %, scissors 2.5 %, medium_clamp 10.7 %;
#: banana, drill, tuna can 87-99 %, the mug 30 %).
FEW_FITTING = 0.15


def why_ungraspable(manifest: dict, cfg: RobotConfig,
                    params: PinchParams | None = None) -> str | None:
    """Why ``cfg``'s hand cannot hold the ingested object (one sentence with the measured
    numbers), or None when it may; ``params``: the grasp prior's (None: its defaults)."""
    return assess(manifest, cfg, params)[0]


def assess(manifest: dict, cfg: RobotConfig,
           params: PinchParams | None = None) -> tuple[str | None, str | None]:
    """(why the hand cannot hold the object, or None; a warning that few of its pinches fit
    the fingers, with the share, or None)."""
    params = PinchParams() if params is None else params
    if cfg.grasp is None:
        return None, None
    gripper, name = gripper_geometry(cfg), manifest.get("name", "the object")
    mass = float(manifest["mass"])
    if gripper.max_payload is not None and mass > gripper.max_payload:
        return (f"{name} weighs {mass:.2f} kg; {cfg.name}'s grip holds at most "
                f"{gripper.max_payload:g} kg (grasp.max_payload in its YAML)"), None
    points, normals, planes = oriented_surface(manifest, cfg)
    mids, axes, widths = antipodal_pairs(points, normals, planes, (0.0, np.inf),
                                         params.friction_deg)
    low, high = gripper.thinnest, gripper.max_opening - params.margin
    fit = (widths >= low) & (widths <= high)
    if not fit.any():
        return f"{name} {_misfit(widths, low, high)} ({cfg.name})", None
    caveat = None if fit.mean() >= FEW_FITTING else (
        f"only {fit.mean():.1%} of {name}'s pinches (two opposite faces) fit {cfg.name}'s "
        f"fingers ({low * 100:.1f}-{high * 100:.1f} cm; {int((widths < low).sum())} of "
        f"{len(widths)} are thinner): expect few grasps")
    prior = GraspPrior(cfg, gripper, mids[fit], axes[fit], widths[fit], params)
    rng = np.random.default_rng(0)
    laid_out = 0
    for _ in range(ROUNDS):
        k = rng.integers(0, len(prior.midpoints), size=REACH_TRIES)
        links, rot, fits = prior.layout(rng, k)
        laid_out += int(fits.sum())
        if prior.reached(links, rot, fits).any():
            return None, caveat
        if laid_out >= REACH_TRIES:
            break
    if not laid_out:
        return (f"no pinch of {name} fits {cfg.name}'s workspace box above the table "
                f"(box {np.round(cfg.workspace.low, 2).tolist()} to "
                f"{np.round(cfg.workspace.high, 2).tolist()} m)"), None
    return (f"{name} is out of {cfg.name}'s reach: the arm arrives at none of {laid_out} "
            f"pinches of it (within 2 cm, pipeline.sim.reach)"), None


def _misfit(widths: np.ndarray, low: float, high: float) -> str:
    """Why no antipodal pair of these ``widths`` (m) fits between ``low`` and ``high``."""
    take = f"the fingers take {low * 100:.1f}-{high * 100:.1f} cm"
    if not len(widths):
        return f"has no two opposite faces to pinch ({take})"
    if widths.max() < low:
        return (f"is too thin to pinch: its widest pinch (two opposite faces) is "
                f"{widths.max() * 100:.1f} cm, the closed fingers squeeze nothing thinner than "
                f"{low * 100:.1f} cm")
    if widths.min() > high:
        return (f"is wider than the opening in every direction: its narrowest pinch (two "
                f"opposite faces) is {widths.min() * 100:.1f} cm, {take}")
    thin, wide = widths[widths < low].max(), widths[widths > high].min()
    return (f"has no pinch between {low * 100:.1f} and {high * 100:.1f} cm: its pinches are "
            f"{thin * 100:.1f} cm or less and {wide * 100:.1f} cm or more")
