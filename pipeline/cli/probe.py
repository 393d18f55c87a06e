"""``python -m pipeline robot-check ROBOT [--out DIR]``: a robot description measured in
simulation (``pipeline.sim.robot_probe``) before a search spends an hour on it, as one line per
check and robot_check.png / robot_check.json."""

from __future__ import annotations

import argparse
from pathlib import Path

DESCRIPTION = """\
Check a robot description before searching with it: its schema and its indices against the
model (as every command does), then, with the robot built over the table (no object):
(1) hand, with real pybullet stepping: each grasp primitive closed in free air for up to
{seconds:g} s while the arm holds its initial pose, then reopened; every finger joint must move,
and should get within {reached:.0%} of its targets; (2) opening (robots with a grasp: block):
the gap between the finger surfaces along the closing axis around grasp.centre, open and
closed, against max_opening/min_opening (a warning beyond {opening:.0%}); (3) reach, by IK on a
robot-only kinematic copy: a {grid} grid of the workspace box, and the grasp centre over the
object position at {heights} cm above the table, the hand pointing down; (4) self-collision:
the rollout's own check at the initial pose and at every reached pose; (5) pinch (hands with
grasp primitives, no grasp: block): each primitive's fingers swept from open to closed, where
their tips come closest in front of the palm, against the YAML's prior: pinch_centre.
Prints PASS/WARN/FAIL per check with the numbers and the usual fix, and writes
robot_check.png (the robot at rest over the table, the object position and workspace box
marked, and its open hand up close) and robot_check.json (every number)."""

EXIT_FAILED = 1  #: a check failed (a UserError, a description that does not load, is 2)


def add_robot_check_parser(sub) -> None:
    """The ``robot-check`` subcommand."""
    from pipeline.sim.reach_grid import GRID, OBJECT_HEIGHTS
    from pipeline.sim.robot_probe import CLOSE_SECONDS, REACHED
    from pipeline.sim.robot_verdicts import OPENING_TOLERANCE

    description = DESCRIPTION.format(
        seconds=CLOSE_SECONDS, reached=REACHED, opening=OPENING_TOLERANCE,
        grid="x".join(str(n) for n in GRID),
        heights=", ".join(f"{h * 100:g}" for h in OBJECT_HEIGHTS))
    parser = sub.add_parser(
        "robot-check", help="check a robot description in simulation before a search",
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Exit status: 0 when no check failed (warnings allowed), 1 when one failed, "
               "2 when the description is invalid or does not match its model.")
    parser.add_argument("robot", metavar="ROBOT",
                        help="a robot name of configs/robots/ (kuka_wsg50, kuka_allegro, "
                             "franka_panda, ...) or the path of a robot .yaml")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="where robot_check.png and robot_check.json go (default "
                             "runs/robot-check/<robot>/)")


def report_lines(report: dict) -> list[str]:
    """The printed report: a heading, one line per check (with its fix and note), the files
    and the overall result."""
    lines = [f"robot-check {report['robot']} (robot_sha256 {report['robot_sha256'][:12]})"]
    for check in report["checks"]:
        lines.append(f"{check['status']:4s}  {check['check']:14s}  {check['summary']}")
        if check["fix"] and check["status"] in ("WARN", "FAIL"):
            lines.append(f"{'':22s}fix: {check['fix']}")
        if check["note"]:
            lines.append(f"{'':22s}note: {check['note']}")
    lines.append(f"wrote {report['files']['png']} and {report['files']['json']}")
    failed = [c["check"] for c in report["checks"] if c["status"] == "FAIL"]
    lines.append(f"result: {report['verdict']}" + (f" ({', '.join(failed)} failed)"
                                                   if failed else ""))
    return lines


def cmd_robot_check(args) -> int:
    """Measure the robot, print the report, write the files; 1 when a check failed.

    Raises:
        UserError: the robot is unknown, its YAML invalid or not matching its model.
    """
    from pipeline.sim.robot_config import robot_name
    from pipeline.sim.robot_probe import probe_robot

    out = args.out or Path("runs") / "robot-check" / robot_name(args.robot)
    report = probe_robot(args.robot, out)
    print("\n".join(report_lines(report)))
    return EXIT_FAILED if report["verdict"] == "FAIL" else 0
