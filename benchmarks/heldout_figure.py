"""One picture per robot of the held-out benchmark: every configuration's validated grasps per
CPU-hour, object by object, beside the issue's targets.

Usage: python -m benchmarks.heldout_figure [--robot kuka_allegro] [--budget 1500]
       [--configs default,pinch_bandit]
Input: benchmarks/results/heldout/<robot>__<config>__budget<N>.json (``benchmarks.heldout``).
Output: benchmarks/results/heldout/<robot>__budget<N>.png: a bar per configuration and object
        (log scale; a refused object is marked, not drawn), the median of the held-out objects
        per configuration in the legend, and the targets as lines.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from benchmarks.heldout import OUT
from pipeline.card.plots import plt, save_png

#: issue 31's done-when, validated grasps per CPU-hour: (median target, floor per object)
TARGETS = {"kuka_wsg50": (400.0, 100.0), "kuka_allegro": (150.0, None)}
FLOOR = 0.5  #: where a bar of 0 grasps ends on the log axis


def load(robot: str, budget: int, configs: list[str] | None) -> dict[str, dict]:
    """{config: its results file} for ``robot`` at ``budget`` (``configs``: these, in order)."""
    found = {p.name.split("__")[1]: p for p in OUT.glob(f"{robot}__*__budget{budget}.json")}
    names = configs or sorted(found, key=lambda c: (c != "default", c))
    missing = [c for c in names if c not in found]
    if missing:
        raise SystemExit(f"no results for {', '.join(missing)} in {OUT} "
                         f"(found: {', '.join(sorted(found)) or 'none'})")
    return {c: json.loads(found[c].read_text()) for c in names}


def figure(robot: str, budget: int, results: dict[str, dict]):
    rows = {c: {r["object"]: r for r in d["rows"]} for c, d in results.items()}
    sets = {o: r[o]["set"] for r in rows.values() for o in r}
    objects = sorted(sets, key=lambda o: (sets[o], o))
    height = 0.8 / len(rows)
    fig, axis = plt.subplots(figsize=(7.5, 0.45 * len(objects) + 1.5))
    for i, (config, by_object) in enumerate(rows.items()):
        y = np.arange(len(objects)) + i * height
        rate = [by_object[o].get("grasps_per_cpu_hour") if o in by_object else None
                for o in objects]
        shown = [(yy, max(r, FLOOR)) for yy, r in zip(y, rate, strict=True) if r is not None]
        held = results[config]["summary"]["heldout"]
        median = held["median_grasps_per_cpu_hour"]
        label = config + ("" if median is None else
                          f" (median {median:.0f} over {held['objects']} held-out objects)")
        if shown:
            axis.barh(*zip(*shown, strict=True), height=height, label=label)
        for yy, o, r in zip(y, objects, rate, strict=True):
            if o in by_object and by_object[o].get("refused"):
                axis.text(FLOOR, yy, " refused by ingest", va="center", fontsize=7)
            elif r == 0:
                axis.text(FLOOR, yy, " 0", va="center", fontsize=7)
    median_target, floor = TARGETS.get(robot, (None, None))
    for value, text, style, at in ((median_target, "median target", "--", -0.6),
                                   (floor, "floor per object", ":", len(objects) - 0.1)):
        if value is not None:
            axis.axvline(value, color="k", ls=style, lw=1)
            axis.text(value, at, f" {text} {value:g}", fontsize=7)
    axis.set_yticks(np.arange(len(objects)) + (len(rows) - 1) * height / 2,
                    [f"{o} ({sets[o]})" if sets[o] != "heldout" else o for o in objects])
    axis.invert_yaxis()
    axis.set_xscale("log")
    axis.set_xlim(FLOOR, None)
    axis.set_xlabel("validated grasps per CPU-hour (log)")
    axis.set_title(f"{robot}, budget {budget}: the default path on objects it was not tuned on")
    axis.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08 - 0.5 / len(objects)), fontsize=7)
    axis.grid(axis="x", alpha=0.3)
    return fig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="kuka_allegro")
    parser.add_argument("--budget", type=int, default=1500)
    parser.add_argument("--configs", default=None, help="comma-separated (default: all found)")
    args = parser.parse_args()
    results = load(args.robot, args.budget, args.configs.split(",") if args.configs else None)
    path = OUT / f"{args.robot}__budget{args.budget}.png"
    save_png(figure(args.robot, args.budget, results), path)
    print(path)


if __name__ == "__main__":
    main()
