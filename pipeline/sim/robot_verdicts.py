"""The verdicts of ``python -m pipeline robot-check``: one per check of a robot description
(``pipeline.sim.robot_probe``'s measurements), PASS, WARN, FAIL or SKIP, each with its numbers
and, when it is not a PASS, the usual fix.

What fails is what makes a search worthless: a finger that does not move, an object position
the arm cannot reach from above, a hand touching the upper arm at the initial pose (every
rollout invalid from its first step). What is merely off is a warning: fingers that stop short
in the time given, a ``grasp:`` opening more than 20 % from the measured one, a small share of
the workspace reached, self-collision at some reached poses.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from pipeline.sim.robot_config import RobotConfig

PASS, WARN, FAIL, SKIP = "PASS", "WARN", "FAIL", "SKIP"
OPENING_TOLERANCE = 0.20  #: a declared opening further than this share from the measured one
OPENING_FLOOR = 0.002  #: m: ... and further than this (a closed gap of 0 has no share)
#: m: closed fingers whose gap varies more than this along the approach do not close parallel
#: (the WSG50's swing: 1.2-3.9 cm): the grasp prior needs their profile, grasp.closed_gaps
SWING = 0.005
GRID_SHARE = 0.25  #: less of the workspace grid reached pointing down is a warning


@dataclass(frozen=True)
class Verdict:
    """One check's outcome, as printed and as recorded in robot_check.json."""

    check: str
    status: str
    summary: str
    fix: str | None = None
    note: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def worst(verdicts: list[Verdict]) -> str:
    """FAIL if any check failed, else WARN if any warned, else PASS."""
    statuses = {v.status for v in verdicts}
    return FAIL if FAIL in statuses else WARN if WARN in statuses else PASS


def _names(joints: list[dict]) -> str:
    return ", ".join(dict.fromkeys(f"{j['joint']} {j['name']}" for j in joints))


def _distinct(joints: list[dict]) -> int:
    return len({j["joint"] for j in joints})


def hand_verdict(cfg: RobotConfig, hand: dict) -> Verdict:
    """Every finger moves, and gets near its closed and open targets in time."""
    limit, primitives = hand["seconds_limit"], hand["primitives"]
    within = f"within {hand['reached_tolerance']:.0%}"
    every = [j for p in primitives for j in p["joints"]]
    closing = [j for j in every if j["travel_done"] is not None]  # the primitive moves it
    of = f"of {_distinct(closing)} closing joint(s) in {len(primitives)} primitive(s)"
    idle = [p["primitive"] for p in primitives if all(j["travel_done"] is None
                                                      for j in p["joints"])]
    if idle:
        return Verdict("hand", FAIL, f"primitive(s) {idle} close no joint: their closed "
                       "targets equal the open ones", "fix the fingers' closed targets")
    table = [p["primitive"] for p in primitives if p["touches_table"]]
    table_note = (f"the hand touches the table at the initial pose (primitive(s) {table}): "
                  "it may block the fingers; see initial_arm_positions" if table else None)
    stuck = [j for j in closing if not j["moved"]]
    if stuck:
        done = min(j["travel_done"] for j in stuck)
        return Verdict("hand", FAIL, f"{_distinct(stuck)} {of} did not move in {limit:g} s "
                       f"({done:.0%} of their travel at most): {_names(stuck)}",
                       f"raise finger_force (now {cfg.finger_force:g}); check the fingers' "
                       "open/closed targets against the model's joint limits", table_note)
    short = [j for j in every if not j["reached"]]
    if short:
        done = min((j["travel_done"] for j in short if j["travel_done"] is not None),
                   default=1.0)
        peak = max(j["peak_speed"] for j in short)
        note = table_note
        if peak <= 1.05 * cfg.arm_max_velocity < cfg.finger_max_velocity:
            note = (f"they moved at most {peak:.2f}/s: pybullet's maxJointVelocity, set to "
                    f"arm_max_velocity ({cfg.arm_max_velocity:g}), caps every joint of the "
                    f"body, fingers included (finger_max_velocity {cfg.finger_max_velocity:g} "
                    "has no effect above it)")
        return Verdict("hand", WARN, f"{_distinct(short)} {of} not {within} of their "
                       f"closed targets after {limit:g} s ({done:.0%} of the travel done at "
                       f"least): {_names(short)}", "raise finger_force or finger_max_velocity, "
                       "or bring the closed targets inside the joint limits", note)
    shut = [j for j in every if not j["reopened"]]
    if shut:
        return Verdict("hand", WARN, f"{_distinct(shut)} {of} did not reopen {within} in "
                       f"{limit:g} s: {_names(shut)}", "check the open targets against the "
                       "model's joint limits; raise finger_force")
    slowest = max(p["seconds"] for p in primitives)
    reopening = max(p["reopen_seconds"] for p in primitives)
    return Verdict("hand", PASS, f"{_distinct(closing)} closing joint(s) in "
                   f"{len(primitives)} primitive(s) got {within} of the travel in "
                   f"{slowest:.2f} s and reopened in {reopening:.2f} s (limit {limit:g} s)",
                   note=table_note)


def _span(gaps: list[dict]) -> str:
    hit = [g["depth"] for g in gaps if g["gap"] is not None]
    return f"{min(hit):+.2f} to {max(hit):+.2f} m" if hit else "nowhere"


def opening_verdict(opening: dict | None) -> Verdict:
    """The ``grasp:`` block's openings against the gap measured between the fingers."""
    if opening is None:
        return Verdict("opening", SKIP, "no grasp: block (the grasp prior and ingest's width "
                       "check do not use this robot's opening)")
    found = (f"fingers met along the approach axis at {_span(opening['open'])} (open), "
             f"{_span(opening['closed'] or [])} (closed) from grasp.centre")
    missing = [k for k in ("max_opening", "min_opening") if opening[k]["measured"] is None]
    if missing:
        return Verdict("opening", WARN, "rays from grasp.centre along ±closing_axis meet no "
                       f"finger there ({', '.join(missing)}); {found}", "check grasp.centre "
                       "and grasp.closing_axis (the IK link's frame)")
    off, parts = [], []
    for key in ("max_opening", "min_opening"):
        declared, measured = opening[key]["declared"], opening[key]["measured"]
        parts.append(f"{key} {measured:.3f} m measured, {declared:.3f} declared")
        if abs(declared - measured) > max(OPENING_TOLERANCE * measured, OPENING_FLOOR):
            off.append(f"grasp.{key}: {measured:.3f}")
    summary = "; ".join(parts) + f"; {found}"
    closed = [[g["depth"], g["gap"]] for g in opening["closed"] or [] if g["gap"] is not None]
    gaps = [gap for _, gap in closed]
    note = None
    if gaps and max(gaps) - min(gaps) > SWING and not opening.get("closed_gaps_declared"):
        # A choice, not a fix: on kuka_wsg50 the deeper pinches lost grasps of the mug.
        note = (f"the closed fingers are {min(gaps):.3f}-{max(gaps):.3f} m apart along the "
                f"approach (not parallel); grasp.closed_gaps: {closed} would let the grasp "
                f"prior pinch pairs thinner than the centre's gap deeper (measure it: "
                f"benchmarks/grasp_prior.py)")
    if off:
        return Verdict("opening", WARN, summary, "set " + ", ".join(off) + " (measured)", note)
    return Verdict("opening", PASS, summary, note=note)


def reach_verdict(reach: dict) -> Verdict:
    """The object position reached from above; the workspace reached pointing down."""
    grid, heights = reach["grid"], reach["object"]["heights"]
    at = [h for h in heights if h["reached"]]
    cm = ", ".join(f"{h['height'] * 100:g}" for h in heights)
    share = (f"grid {grid['reached']}/{grid['total']} ({grid['share']:.0%}) of the workspace "
             f"reached pointing down within {grid['tolerance_m'] * 100:g} cm / "
             f"{grid['angle_rad']:g} rad")
    if not at:
        miss = min(h["miss_m"] for h in heights)
        return Verdict("reach", FAIL, f"the grasp centre cannot be put over the object "
                       f"position {tuple(reach['object']['position'])} from above at {cm} cm "
                       f"above the table (IK misses by {miss:.2f} m at best); {share}",
                       "move base_position nearer object_position; check workspace and "
                       "ik_rest_pose")
    notes = []
    if len(at) < len(heights):
        notes.append("not reached from above at "
                     + ", ".join(f"{h['height'] * 100:g}" for h in heights if not h["reached"])
                     + " cm")
    if not any(h["in_workspace"] for h in at):
        notes.append("the IK-link pose of every such pinch lies outside the workspace box")
    if grid["share"] < GRID_SHARE:
        notes.append(f"less than {GRID_SHARE:.0%} of the grid reached")
    summary = ("object position reached from above at "
               + ", ".join(f"{h['height'] * 100:g}" for h in at) + f" cm; {share}")
    if notes:
        return Verdict("reach", WARN, summary + "; " + "; ".join(notes),
                       "check base_position, workspace and ik_rest_pose")
    return Verdict("reach", PASS, summary)


def _pairs(entries: list[dict]) -> str:
    return "; ".join(f"{e['links']} {'/'.join(e['names'])}"
                     + (f" (hand {e['hand']})" if e.get("hand", "open") != "open" else "")
                     for e in entries)


def collision_verdict(collisions: dict) -> Verdict:
    """No gripper/upper-arm contact at the initial pose; how many reached poses have one."""
    suggested = [e for e in collisions["touching_at_rest"]
                 if e["links"] in collisions["suggested_disabled_collision_pairs"]]
    note = (f"links touching at the initial pose that disabled_collision_pairs does not list "
            f"(add them where self-collision is simulated; pybullet loads the model without "
            f"it): {_pairs(suggested)}" if suggested else None)
    bad = [e for e in collisions["initial"] if e["rollout_check"] or e["contacts"]]
    if bad:
        where = "; ".join(f"hand {e['hand']}: {_pairs(e['contacts']) or 'flagged'}"
                          for e in bad)
        arm = {e["links"][1]: e["names"][1] for b in bad for e in b["contacts"]}
        links = ", ".join(f"{link} ({name})" for link, name in sorted(arm.items()))
        return Verdict("self-collision", FAIL, f"the rollout's check fires at the initial "
                       f"pose ({where})", f"drop {links or 'the touching links'} from "
                       "upper_arm_links if they touch the hand by construction, else change "
                       "initial_arm_positions (checks.self_collision reads upper_arm_links; "
                       "disabled_collision_pairs only filters physics contacts)", note)
    grid = collisions["grid"]
    if grid["colliding"] or grid["pairs"]:
        return Verdict("self-collision", WARN, f"{grid['colliding']} of {grid['poses']} "
                       f"reached grid poses flagged by the rollout's check; pairs: "
                       f"{_pairs(grid['pairs']) or 'none named'}", "if by construction, drop "
                       "those links from upper_arm_links; else shrink the workspace", note)
    return Verdict("self-collision", PASS, f"none at the initial pose (hand open and closed) "
                   f"nor at the {grid['poses']} reached grid poses", note=note)


PINCH_TOLERANCE = 0.03  #: m between a YAML's pinch_centre and the measured one: a warning


def pinch_verdict(cfg: RobotConfig, pinch: dict | None) -> Verdict:
    """Where a multi-finger hand's two-finger primitive meets in front of its palm
    (``pipeline.sim.pinch_probe``), against the YAML's ``prior: pinch_centre``."""
    if pinch is None:
        return Verdict("pinch", SKIP, "no grasp primitives to pinch with, or a parallel "
                       "gripper (its grasp: block is its pinch)")
    best, given = pinch["best"], cfg.prior.get("pinch_centre")
    if best is None:
        return Verdict("pinch", PASS, "no two-finger primitive's tips meet in front of the "
                       "palm layout's grasp_centre: the palm layout alone")
    where = (f"primitive {best['primitive']} ({', '.join(best['fingers'])}): tips within "
             f"{best['spread_m'] * 100:.1f} cm at {best['centre_ik']} m (IK frame), "
             f"{best['closing_share']:.0%} closed")
    if given is None:
        return Verdict("pinch", PASS, where, note=f"pinches are off; prior: pinch_centre: "
                       f"{best['centre_ik']} and pinch_primitive: {best['primitive']} turn "
                       f"them on (pipeline/seeding/pinch_prior.py)")
    off = float(np.linalg.norm(np.subtract(given, best["centre_ik"])))
    summary = f"{where}; prior: pinch_centre {list(given)} is {off * 100:.1f} cm from it"
    if off > PINCH_TOLERANCE:
        return Verdict("pinch", WARN, summary, f"prior: pinch_centre: {best['centre_ik']}, "
                       "or measure why not (the sweep is kinematic)")
    return Verdict("pinch", PASS, summary)


def verdicts(cfg: RobotConfig, report: dict) -> list[Verdict]:
    """The checks' verdicts, in the order they are printed."""
    return [hand_verdict(cfg, report["hand"]), opening_verdict(report["opening"]),
            reach_verdict(report["reach"]), collision_verdict(report["self_collision"]),
            pinch_verdict(cfg, report.get("pinch"))]
