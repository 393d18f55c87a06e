"""The table ``dataset`` prints at the end: what each stage did, how long it took, where the
files are."""

from __future__ import annotations


def _ingest(o: dict) -> str:
    return f"{o.get('name')}: {o.get('hulls')} collision hulls, {o.get('mass', 0):.3g} kg"


def _difficulty(o: dict) -> str:
    return (f"η_o {o.get('eta_o', 0):.3f}, η_s {o.get('eta_s', 0):.4f} "
            f"({o.get('n_ed')} random genomes)")


def _generate(o: dict) -> str:
    s = o.get("summary", {})
    return (f"{s.get('evaluations')} evaluations, {s.get('successes')} successes in "
            f"{o.get('success_cells', '?')} cells, {s.get('evals_per_second', 0):.2f} evals/s")


def _replay(o: dict) -> str:
    robust = o.get("mean_robustness")
    return (f"{o.get('reproduced')}/{o.get('candidates')} reproduced in {o.get('cells')} cells"
            + (f", mean robustness {robust:.2f}" if robust is not None else ""))


def _export(o: dict) -> str:
    return f"{o.get('demos')} grasps → {o.get('dataset')}"


DESCRIBE = {"ingest": _ingest, "difficulty": _difficulty, "generate": _generate,
            "replay": _replay, "export": _export}


def summary_table(manifests: dict[str, dict], started: float) -> str:
    """One line per stage: name, time (or 'reused' when its outputs were current), result."""
    lines = [f"{'stage':<11} {'time':>9}  result"]
    for name, manifest in manifests.items():
        reused = manifest.get("started", started) < started
        took = "reused" if reused else f"{manifest.get('wall_seconds', 0):.1f} s"
        describe = DESCRIBE.get(name, lambda o: "")
        try:
            text = describe(manifest.get("outputs", {}))
        except (TypeError, ValueError):  # an output an older version did not record
            text = ""
        lines.append(f"{name:<11} {took:>9}  {text}")
    return "\n".join(lines)
