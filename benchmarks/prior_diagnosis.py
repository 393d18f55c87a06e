"""Why does the object prior find so few grasps on low objects, and which change of it pays?
(issue 31)

Question: on kuka_wsg50 at the fast protocol's fidelity, genomes drawn from the object prior
(``--prior object``, ``pipeline/priors.py``) succeed far less often on low objects (a banana,
a hammer lying flat, a Rubik's cube) than on a tall bottle. Which step of the grasp loses them:
no touch, an invalid rollout, the object knocked before the touch, the gripper closing on
nothing, the object never lifted, lifted and dropped, the robot on the table? And what does
each genome plan: approach direction, the closing axis against the object's width there and
the fingers' opening (measured in the simulator), the fingers' height above the table at
waypoint 2, how far the genes' noise moves the grasp centre; and at the first touch, how far
the arm is from its plan, which way it moves, where the contact is? Then: how often do variants
of the prior (``VARIANTS``, ``prior_geometry.Variant``: the closing axis along the object's
narrowest width, no noise on the orientation genes, approaches that keep the gripper above the
table or waypoint 2 raised until it does, rolls near the start orientation, top-down approaches
only) succeed, with 95 % Wilson intervals, and at what CPU cost per evaluation? One more
variant changes the controller instead of the prior (``reflex_both``: the library prior's
genomes, the hand closing only once both fingers touch).

Each genome runs through the library's own ``Rollout`` in the loop of
``pipeline.sim.evaluation.evaluate`` (fast fidelity: 20 solver iterations, ``outcome``
stopping), with read-only observations after each control step (``Observer``); ``--verify K``
checks the first K genomes of each object against ``EvaluateTask`` (same success, fitness,
descriptor and simulation steps). Each fast success is evaluated once more at full fidelity
(the replay stage's validation). One process; a finished (object, variant) file is not run
again.

Usage: QDGRASP_ASSETS=../shared/assets python -m benchmarks.prior_diagnosis
       [--objects banana,hammer,rubiks_cube,mustard_bottle,power_drill] [--variants current,...]
       [--n 200] [--seed 0] [--verify 10] [--label NAME] [--table]
Output: benchmarks/results/prior_diagnosis/<object>__<variant>.jsonl.gz (a line per genome:
        geometry, outcome class, observations), gripper.json (the fingers' gap profile),
        summary.json (per object and variant: classes, success with Wilson interval, by
        approach, CPU s per evaluation); --table prints the markdown tables of summary.json.
"""

from __future__ import annotations

import argparse
import gzip
import json
import time
from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from benchmarks.prior_geometry import (  # noqa: E402
    LEFT,
    LEVELS,
    RIGHT,
    TIP_LINKS,
    Gripper,
    Hulls,
    Variant,
    VariantPrior,
    draw,
    genome_geometry,
)
from pipeline.core.executors import EvaluateTask  # noqa: E402
from pipeline.objects.assets import asset_from_manifest, ingest_object  # noqa: E402
from pipeline.seeding.priors import object_prior  # noqa: E402
from pipeline.sim import checks, motors  # noqa: E402
from pipeline.sim.bullet import pb  # noqa: E402
from pipeline.sim.evaluation import PlausibilityLimits, Rollout, evaluate  # noqa: E402
from pipeline.sim.fidelity import FULL, fidelity  # noqa: E402
from pipeline.sim.robot_config import SIM_STEPS_PER_CONTROL, load_robot_config  # noqa: E402
from pipeline.sim.scene import World  # noqa: E402
from pipeline.util.atomic import write_bytes, write_json  # noqa: E402
from pipeline.util.errors import UserError  # noqa: E402
from pipeline.util.paths import REPO_ROOT  # noqa: E402
from pipeline.util.stats import wilson_interval  # noqa: E402

OUT = REPO_ROOT / "benchmarks" / "results" / "prior_diagnosis"
ROBOT = "kuka_wsg50"
OBJECTS = "banana,hammer,rubiks_cube,mustard_bottle,power_drill"
VARIANTS = {
    "current": Variant(),
    "no_rot_noise": Variant(rot_noise=False),
    "narrow_roll": Variant(roll="narrow"),
    "table_filter": Variant(table="filter"),
    "table_raise": Variant(table="raise"),
    "top_down": Variant(max_tilt=30.0),
    "narrow_raise": Variant(roll="narrow", table="raise"),
    "raise_closed": Variant(table="raise", hand="closed"),
    "nearest_roll": Variant(roll="nearest"),
    "nearest_raise": Variant(roll="nearest", table="raise"),
    "reflex_both": Variant(reflex="both"),
}
LIFTED = 0.01  #: m above the resting height: the object was lifted


class Observer:
    """Read-only observations of a rollout after each control step (contacts, heights)."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.rest_z = pb.getBasePositionAndOrientation(world.object,
                                                       physicsClientId=world.client)[0][2]
        self.table_before: set[int] = set()  # robot links on the table before the touch
        self.table_after: set[int] = set()  # … after it
        self.sides_after: set[str] = set()  # finger sides touching the object after the touch
        self.both_steps = 0  # control steps after the touch with both fingers on the object
        self.touch_links: list[int] = []  # links touching at the first touch
        self.tips_min_after = np.inf  # m: the finger tips' lowest clearance to the table
        self.max_lift = 0.0  # m: highest the object rose above its rest after the touch
        self.window_fail: dict | None = None  # the first failing step of the success window
        self.hand_closure: float | None = None  # 0 open … 1 fully closed, at the last step

    def observe(self, rollout: Rollout, step: int, ok: bool, touch: list) -> None:
        w, c = self.world, self.world.client
        new_window_step = len(rollout.window_ok) > self._window_seen
        self._window_seen = len(rollout.window_ok)
        on_table = {p[3] for p in pb.getContactPoints(w.robot.body, w.table, physicsClientId=c)}
        if rollout.touch is None:
            self.table_before |= on_table
            return
        if not self.touch_links:
            self.touch_links = sorted({p[3] for p in touch}) or [-1]
            self.at_touch = self._at_touch(rollout, touch)
        self.table_after |= on_table
        links = {p[3] for p in touch}
        sides = {s for s, group in (("left", LEFT), ("right", RIGHT)) if links & group}
        self.sides_after |= sides
        self.both_steps += len(sides) == 2
        for link in TIP_LINKS:
            near = pb.getClosestPoints(w.robot.body, w.table, 0.05, linkIndexA=link,
                                       physicsClientId=c)
            if near:
                self.tips_min_after = min(self.tips_min_after, min(p[8] for p in near))
        z = pb.getBasePositionAndOrientation(w.object, physicsClientId=c)[0][2]
        self.max_lift = max(self.max_lift, z - self.rest_z)
        self.on_floor = checks.object_on_floor(w)
        if new_window_step and not rollout.window_ok[-1] and self.window_fail is None:
            self.window_fail = {
                "step": step, "gripper_touches": bool(touch),
                "object_on_table": checks.object_on_table(w), "object_on_floor": self.on_floor,
                "robot_on_table": sorted(on_table),
                "penetration": bool(touch) and min(p[8] for p in touch) <= -0.005,
                "lift": round(z - self.rest_z, 4)}

    _window_seen = 0
    on_floor = False
    at_touch: dict | None = None

    def _at_touch(self, rollout: Rollout, touch: list) -> dict:
        """The end of the touch's control step: the IK link's pose and velocity, its planned
        target then, and the contact points (world frame)."""
        w = self.world
        ee = pb.getLinkState(w.robot.body, w.robot.ik_link, computeLinkVelocity=True,
                             computeForwardKinematics=True, physicsClientId=w.client)
        target, quat = rollout.plan.target(max(rollout.schedule_step - 1, 0))
        r = lambda v, d=4: [round(float(x), d) for x in v]  # noqa: E731
        return {"ee": r(ee[4]), "ee_quat": r(ee[5]), "ee_velocity": r(ee[6]),
                "target": r(target), "target_quat": r(quat),
                "wp2": r(rollout.waypoints.positions[1]),
                "wp2_quat": r(rollout.waypoints.quaternions[1]),
                "contacts": [r(p[5]) for p in touch][:6]}

    def finish(self) -> None:
        w = self.world
        q = np.array([s[0] for s in pb.getJointStates(w.robot.body, w.robot.hand_joints,
                                                      physicsClientId=w.client)])
        o, shut = w.robot.open_targets, w.robot.close_targets[0]
        self.hand_closure = float(np.mean((q - o) / (shut - o)))


class BothFingersRollout(Rollout):
    """The library's rollout, but a touch counts (closes the hand, gives the descriptor) only
    once both fingers touch the object: a fingertip alone pushes, the arm keeps its plan."""

    def simulate(self, step: int, arm_targets: list[float]) -> list[float]:
        for _ in range(SIM_STEPS_PER_CONTROL):
            pb.stepSimulation(physicsClientId=self.world.client)
            self.sim_steps += 1
            if self.touch is None and step < self.n_ctrl:
                links = {p[3] for p in checks.gripper_touches(self.world)}
                if links & LEFT and links & RIGHT:
                    self.touch = self._first_touch(step)
        return arm_targets


def diagnosed_evaluate(world: World, genome: np.ndarray, stopping: str, reflex: str = "first"):
    """``evaluate(world, genome, stopping=stopping)``, with an ``Observer`` after each step
    (``reflex="both"``: with :class:`BothFingersRollout`)."""
    world.reset()
    kind = Rollout if reflex == "first" else BothFingersRollout
    rollout = kind(world, genome, "interpolate", PlausibilityLimits(), "control_step", stopping)
    seen = Observer(world)
    for step in range(rollout.total_steps):
        arm_targets = rollout.arm_targets(step)
        motors.command_arm(world, arm_targets)
        rollout.simulate(step, arm_targets)
        ok, touch = rollout.judge(step)
        seen.observe(rollout, step, ok, touch)
        if not rollout.valid or rollout.decided(step):
            break
    seen.finish()
    return rollout, rollout.result(None), seen


def classify(rollout: Rollout, result, seen: Observer) -> str:
    """One outcome class per rollout: the first condition of success that failed."""
    if not result.touched:
        return "no touch"
    if result.success:
        return "success"
    if result.auto_collision:
        return "invalid: self-collision"
    if not result.valid:
        return "invalid: implausible physics"
    if not rollout.touch.object_on_table:
        return "knocked off the table before the touch"
    if rollout.stability.back_in_contact_step is None:
        return "no grip after closing"
    fail = seen.window_fail
    if fail is None:
        return "fell off the table" if seen.on_floor else "other"
    if fail["object_on_floor"]:
        return "fell off the table"
    if fail["object_on_table"]:
        return "lifted, then dropped back" if seen.max_lift >= LIFTED else "never lifted"
    if not fail["gripper_touches"]:
        return "dropped in the air"
    if fail["robot_on_table"]:
        return "held, but robot on the table"
    return "held, other (penetration / below rest)"


def run_one(obj: str, name: str, variant: Variant, n: int, seed: int, verify: int,
            cfg, gripper: Gripper) -> dict:
    manifest = ingest_object(obj, robot=cfg, log=lambda *a: None)
    hulls = Hulls(manifest, cfg)
    if replace(variant, reflex="first") == Variant():  # the library's prior and its genomes
        prior = object_prior(manifest, cfg)
        genomes, chosen = draw(prior, np.random.default_rng(seed), n)
        assert np.array_equal(genomes, prior(np.random.default_rng(seed), n))
    else:
        prior = VariantPrior(cfg, manifest, variant, gripper, hulls)
        try:
            genomes, chosen = draw(prior, np.random.default_rng(seed), n, variant.rot_noise)
        except UserError as exc:  # no approach passes the variant's filter
            return {"object": obj, "variant": name, "settings": variant.to_dict(), "n": 0,
                    "seed": seed, "infeasible": str(exc)}
    fast = fidelity("fast")
    world = World(cfg, asset_from_manifest(manifest), fidelity=fast)
    full_world = None
    rows, cpu, first = [], 0.0, []
    try:
        for i, (g, k) in enumerate(zip(genomes, chosen, strict=True)):
            start = time.process_time()
            rollout, result, seen = diagnosed_evaluate(world, g, fast.stopping, variant.reflex)
            cpu += time.process_time() - start
            if i < verify:
                first.append(result)
            row = {"i": i, "class": classify(rollout, result, seen),
                   **genome_geometry(g, int(k), prior, gripper, hulls, cfg.table_top_z),
                   **_observations(result, seen)}
            if result.success:
                full_world = full_world or World(cfg, asset_from_manifest(manifest),
                                                 fidelity=FULL)
                row["full_fidelity_success"] = (
                    evaluate(full_world, g).success if variant.reflex == "first" else
                    diagnosed_evaluate(full_world, g, FULL.stopping, variant.reflex)[1].success)
            rows.append(row)
        verified = _verify(cfg, manifest, fast, genomes[:verify], first) if verify else None
    finally:
        world.close()
        if full_world is not None:
            full_world.close()
    write_bytes(OUT / f"{obj}__{name}.jsonl.gz", gzip.compress(
        "".join(json.dumps(r) + "\n" for r in rows).encode(), mtime=0))
    return summarise(obj, name, variant, rows, cpu, seed, verified)


def _observations(result, seen: Observer) -> dict:
    return {
        "success": result.success, "touched": result.touched, "valid": result.valid,
        "invalid_reason": result.invalid_reason, "touch_step": result.touch_step,
        "shift_at_touch": None if result.object_shift_at_touch is None
        else round(result.object_shift_at_touch, 4),
        "tilt_at_touch": None if result.object_tilt_at_touch is None
        else round(result.object_tilt_at_touch, 1),
        "sim_steps": result.sim_steps, "touch_links": seen.touch_links,
        "table_before": sorted(seen.table_before), "table_after": sorted(seen.table_after),
        "sides_after": sorted(seen.sides_after), "both_steps": seen.both_steps,
        "tips_min_after": None if not np.isfinite(seen.tips_min_after)
        else round(float(seen.tips_min_after), 4),
        "max_lift": round(seen.max_lift, 4), "window_fail": seen.window_fail,
        "hand_closure": None if seen.hand_closure is None else round(seen.hand_closure, 3),
        "at_touch": seen.at_touch}


def _verify(cfg, manifest, fast, genomes, ours) -> dict:
    """The library's own evaluation of the first genomes: bit-identical results?"""
    theirs = EvaluateTask(cfg.name, manifest, fidelity=fast)(genomes)
    same = [a.to_dict() == b.to_dict() for a, b in zip(theirs, ours, strict=True)]
    return {"checked": len(genomes), "identical": int(sum(same))}


def _rate(k: int, n: int) -> dict:
    lo, hi = wilson_interval(k, n)
    return {"k": k, "n": n, "rate": round(k / n, 4) if n else None,
            "ci95": [round(lo, 4), round(hi, 4)]}


def approach_bin(deg: float) -> str:
    return "top (<30°)" if deg < 30 else "oblique (30–60°)" if deg < 60 else "side (≥60°)"


def summarise(obj, name, variant, rows, cpu, seed, verified) -> dict:
    n = len(rows)
    classes: dict[str, int] = {}
    for r in rows:
        classes[r["class"]] = classes.get(r["class"], 0) + 1
    by_approach = {}
    for b in ("top (<30°)", "oblique (30–60°)", "side (≥60°)"):
        sel = [r for r in rows if approach_bin(r["approach_deg"]) == b]
        by_approach[b] = _rate(sum(r["success"] for r in sel), len(sel))
    touched = [r for r in rows if r["touched"]]
    return {
        "object": obj, "variant": name, "settings": variant.to_dict(), "n": n, "seed": seed,
        "success": _rate(sum(r["success"] for r in rows), n),
        "touched": _rate(len(touched), n), "classes": classes,
        "full_fidelity_held": sum(bool(r.get("full_fidelity_success")) for r in rows),
        "by_approach": by_approach,
        "touched_flags": {
            "tips_on_table_after_touch": sum(bool(set(r["table_after"]) & set(TIP_LINKS))
                                             for r in touched),
            "robot_on_table_before_touch": sum(bool(r["table_before"]) for r in touched),
            "both_fingers_ever": sum(len(r["sides_after"]) == 2 for r in touched),
            "shift_at_touch_over_2cm": sum((r["shift_at_touch"] or 0) > 0.02 for r in touched),
            "tilt_at_touch_over_10deg": sum((r["tilt_at_touch"] or 0) > 10 for r in touched),
            "lifted_1cm": sum(r["max_lift"] >= LIFTED for r in touched)},
        "geometry_median": {k: round(float(np.median([r[k] for r in rows])), 4) for k in (
            "approach_deg", "width_centre", "centre_height", "centre_error", "tips_wp2",
            "tips_wp2_closed")},
        "cpu_s_per_eval": round(cpu / n, 3), "verified": verified}


def table(summary: dict) -> str:
    """Markdown tables of the summaries: outcome classes per object, success per variant."""
    rows = list(summary.values())
    names = sorted({c for r in rows for c in r.get("classes", {})}, key=_class_order)
    objects = _ordered(r["object"] for r in rows)
    current = sorted((r for r in rows if r["variant"] == "current"),
                     key=lambda r: objects.index(r["object"]))
    lines = ["| class | " + " | ".join(r["object"] for r in current) + " |",
             "|---|" + "---|" * len(current)]
    for c in names:
        lines.append(f"| {c} | " + " | ".join(
            f"{r['classes'].get(c, 0)}" for r in current) + " |")
    lines += ["", "| variant (fast successes / n [95 % CI], held at full fidelity) | "
              + " | ".join(objects) + " | CPU s/eval |",
              "|---|" + "---|" * (len(objects) + 1)]
    labels = list(dict.fromkeys(r["variant"] for r in rows))
    order = ["current", "current_s1", *VARIANTS]
    for v in sorted(labels, key=lambda x: order.index(x) if x in order else len(order)):
        cells, cost = [], []
        for o in objects:
            r = summary.get(f"{o}__{v}")
            if r is None:
                cells.append("")
                continue
            if r["n"] == 0:
                cells.append("no approach passes")
                continue
            s = r["success"]
            cells.append(f"{s['k']}/{s['n']} = {100 * s['rate']:.1f} % "
                         f"[{100 * s['ci95'][0]:.1f}, {100 * s['ci95'][1]:.1f}], "
                         f"held {r['full_fidelity_held']}")
            cost.append(r["cpu_s_per_eval"])
        lines.append(f"| {v} | " + " | ".join(cells) + f" | {np.mean(cost):.2f} |")
    return "\n".join(lines)


def read_rows(obj: str, label: str) -> list[dict]:
    """The per-genome records of one (object, variant) run (none if it did not run)."""
    path = OUT / f"{obj}__{label}.jsonl.gz"
    if not path.exists():
        return []
    return [json.loads(x) for x in gzip.decompress(path.read_bytes()).decode().splitlines()]


def facts(labels: list[str], objects: list[str]) -> str:
    """Markdown table of what the genomes plan and what happens at the first touch (from the
    per-genome files; the at-touch columns need files written with ``at_touch`` records)."""
    head = ["fingertips below the table at wp2", "width at the grasp centre (median)",
            "touched: one finger side only", "touched: tips on the table after the touch",
            "touched: hand fully closed at the stop", "arm–plan distance at the touch (median)",
            "touches moving along the approach axis", "successes among touches with the arm "
            "within 5 cm of its plan / beyond"]
    lines = ["| | " + " | ".join(objects) + " |", "|---|" + "---|" * len(objects)]
    cols = []
    for obj in objects:
        rows = [r for label in labels for r in read_rows(obj, label)]
        t = [r for r in rows if r["touched"]]
        at = [r for r in t if r.get("at_touch")]
        lag = np.array([np.linalg.norm(np.subtract(r["at_touch"]["ee"], r["at_touch"]["target"]))
                        for r in at])
        along = [abs(Rotation.from_quat(r["at_touch"]["ee_quat"]).inv().apply(
            r["at_touch"]["ee_velocity"])[2]) > 0.7 * np.linalg.norm(r["at_touch"]["ee_velocity"])
            for r in at]
        near = [r["success"] for r, x in zip(at, lag, strict=True) if x < 0.05]
        far = [r["success"] for r, x in zip(at, lag, strict=True) if x >= 0.05]
        pct = lambda k, n: f"{100 * k / n:.0f} % ({k}/{n})" if n else "–"  # noqa: E731
        cols.append([pct(sum(r["tips_wp2"] < 0 for r in rows), len(rows)),
                     f"{100 * np.median([r['width_centre'] for r in rows]):.1f} cm",
                     pct(sum(len(r["sides_after"]) == 1 for r in t), len(t)),
                     pct(sum(bool(set(r["table_after"]) & set(TIP_LINKS)) for r in t), len(t)),
                     pct(sum((r["hand_closure"] or 0) >= 0.95 for r in t), len(t)),
                     f"{100 * np.median(lag):.1f} cm" if len(lag) else "–",
                     pct(sum(along), len(at)), f"{sum(near)}/{len(near)} / {sum(far)}/{len(far)}"])
    for i, h in enumerate(head):
        lines.append(f"| {h} | " + " | ".join(c[i] for c in cols) + " |")
    return "\n".join(lines)


def _ordered(objects) -> list[str]:
    """The objects in ``OBJECTS``' order (low ones first), others after."""
    seen = list(dict.fromkeys(objects))
    known = OBJECTS.split(",")
    return [o for o in known if o in seen] + [o for o in seen if o not in known]


def _class_order(c: str) -> int:
    order = ["success", "no touch", "invalid: self-collision", "invalid: implausible physics",
             "knocked off the table before the touch", "no grip after closing", "never lifted",
             "lifted, then dropped back", "dropped in the air", "fell off the table",
             "held, but robot on the table", "held, other (penetration / below rest)", "other"]
    return order.index(c) if c in order else len(order)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default=OBJECTS)
    parser.add_argument("--variants", default="current")
    parser.add_argument("--n", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--verify", type=int, default=0)
    parser.add_argument("--label", default=None,
                        help="results key instead of the variant's name (one variant)")
    parser.add_argument("--table", action="store_true")
    args = parser.parse_args()
    path = OUT / "summary.json"
    summary = json.loads(path.read_text()) if path.exists() else {}
    if args.table:
        objects = _ordered(r["object"] for r in summary.values())
        print(table(summary) + "\n\n" + facts(["current", "current_s1"], objects))
        return
    cfg = load_robot_config(ROBOT)
    gripper = Gripper(cfg)
    write_json(OUT / "gripper.json", _gripper_facts(gripper, cfg))
    for name in args.variants.split(","):
        label = args.label or name
        for obj in args.objects.split(","):
            if f"{obj}__{label}" in summary:
                continue
            row = run_one(obj, label, VARIANTS[name], args.n, args.seed, args.verify, cfg,
                          gripper)
            print(json.dumps(row), flush=True)
            summary[f"{obj}__{label}"] = row
            write_json(path, summary)
    gripper.close()


def _gripper_facts(gripper: Gripper, cfg) -> dict:
    """The fingers' free width per distance along the approach axis, open and closed, in the
    plane of the grasp centre (IK frame), and how far the tips reach."""
    y = float(cfg.grasp_centre[1])
    facts = {"levels_m": LEVELS.tolist(), "grasp_centre": list(cfg.grasp_centre)}
    for state in ("open", "closed"):
        gripper.set_hand(state)
        facts[f"gap_{state}_m"] = gripper.gap_profile(y)
        facts[f"tips_reach_{state}_m"] = round(gripper.support(np.array([0.0, 0.0, 1.0]),
                                                               TIP_LINKS), 4)
    gripper.set_hand("open")
    return facts


if __name__ == "__main__":
    main()
