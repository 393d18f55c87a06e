"""How the object prior lays an approach out: ``ApproachParams`` (metres along the surface normal,
the roll, the table, the pinch), read from a robot YAML's ``prior:`` block by
``approach_params``, and what a manifest records of it (``prior_settings``). The geometry that
uses them is ``pipeline.seeding.priors``."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from pipeline.seeding.surface import CANDIDATES
from pipeline.sim.robot_config import RobotConfig
from pipeline.util.errors import UserError


@dataclass(frozen=True)
class ApproachParams:
    """How an approach is laid out (metres along the surface normal, genes for the noise)."""

    far: float = 0.1  #: first waypoint: grasp centre this far outside the surface
    depth: float = 0.02  #: second waypoint: grasp centre this far inside the surface
    lift: float = 0.15  #: third waypoint: the second one raised this much (within the box)
    noise: float = 0.02  #: σ of the Gaussian noise added to every gene
    max_down: float = 0.3  #: normals pointing further down than -max_down (z) are not used
    #: Waypoint 2 is already ``lift`` above the inside point, waypoint 3 ``extra_lift`` above
    #: that, and waypoint 1 is ``drop`` below the outside point (for robots whose touched plan
    #: ends at waypoint 2, see ``pipeline.seeding.priors``). False: the layout above.
    early_lift: bool = False
    drop: float = 0.0
    extra_lift: float = 0.0
    #: rad: the roll about the normal is drawn within ± this of the one that brings the IK link
    #: closest to its start orientation; None: uniform in [0, 2π).
    roll_spread: float | None = None
    #: m: the robot's ``prior.clear_points`` (IK link frame) must be this far above the table top
    #: at waypoints 1 and 2; None: not checked.
    table_clearance: float | None = None
    #: m: on an object where fewer than ``raise_below`` of the approaches as laid out keep the
    #: ``clear_points`` out of the table (too few to draw from: ``first_fitting`` needs about
    #: 0.5 %), an approach in the table at waypoint 1 or 2 is raised by up to this much (each
    #: waypoint by its own shortfall, waypoint 3 with waypoint 2) instead of dropped; 0: never.
    #: The Allegro's open thumb reaches 13 cm past its palm: raised, it still comes down on an
    #: object lower than that. Where enough approaches clear the table, raising them costs
    #: grasps (kuka_allegro, 150 genomes: mug 24 → 11 raised up to 5 cm, drill 7 → 1 up to
    #: 10 cm), so they are not raised.
    raise_to_clear: float = 0.0
    raise_below: float = 0.005
    #: m: on such a low object the clear points need only be this far above the table top
    #: instead of ``table_clearance`` (negative: that far into it; the fingers meet the table
    #: and slide on it, as physics lets them), and the approaches are raised only if still too
    #: few clear it; None: ``table_clearance`` everywhere. The objects with enough clear
    #: approaches (the mug, the drill) keep theirs.
    low_table_clearance: float | None = None
    #: IK link frame point where the ``pinch_primitive``'s fingertips meet: with it, a share
    #: ``pinch_share`` of the genomes are pinches there (``pipeline.seeding.pinch_prior``)
    pinch_centre: tuple[float, float, float] | None = None
    pinch_primitive: int = 0
    pinch_share: float = 0.5


_BASE_FIELDS = ("far", "depth", "lift", "noise", "max_down")  #: the fields older runs record


def approach_params(cfg: RobotConfig) -> ApproachParams:
    """The robot's approach layout: ``ApproachParams`` with the overrides of its YAML's
    ``prior:`` block (none: the defaults, the parallel gripper's).

    Raises:
        UserError: the block names an unknown field.
    """
    block = {k: v for k, v in cfg.prior.items() if k != "clear_points"}
    known = {f.name for f in fields(ApproachParams)}
    unknown = sorted(set(block) - known)
    if unknown:
        raise UserError(f"robot {cfg.name}: unknown prior: setting(s) {', '.join(unknown)} "
                        f"(known: {', '.join(sorted(known))})")
    if block.get("pinch_centre") is not None:
        block["pinch_centre"] = tuple(float(x) for x in block["pinch_centre"])
    return ApproachParams(**block)


def prior_settings(params: ApproachParams = ApproachParams()) -> dict:
    """What generate records of the object prior (the fields added since the first version
    only where they differ from their defaults, so older runs keep their checkpoint keys)."""
    default = asdict(ApproachParams())
    values = {k: v for k, v in asdict(params).items() if k in _BASE_FIELDS or v != default[k]}
    return {"kind": "object", **values, "candidates": CANDIDATES}
