"""benchmarks/paper_findings.py: the paper's five findings read off a comparison report."""

from __future__ import annotations

import importlib.util
import json

from pipeline.paths import REPO_ROOT

_spec = importlib.util.spec_from_file_location(
    "paper_findings", REPO_ROOT / "benchmarks" / "paper_findings.py")
paper_findings = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(paper_findings)


def _report(rows: dict[str, tuple[float, float, float]], missing: tuple[str, ...] = ()) -> dict:
    """rows: method -> (cvg(A_s) median, cvg(A_o) median, top-10 median)."""
    summary = [{"method": m, "cvg_success_median": s, "cvg_outcome_median": o,
                "top10_median": t} for m, (s, o, t) in rows.items()]
    summary += [{"method": m, "runs": "0/2"} for m in missing]
    return {"robot": "r", "object": "o", "budget": 10, "seeds": [0, 1], "summary": summary}


PAPER_LIKE = {"me_scs": (0.05, 0.2, 0.5), "cma_mae": (0.03, 0.2, 0.4), "me_rand": (0.02, 0.3, 0.3),
              "nsmbs": (0.01, 0.2, 0.2), "serene": (0.01, 0.2, 0.2), "ns": (0.0, 0.1, 0.0),
              "random": (0.0, 0.1, 0.1), "me_fit": (0.015, 0.2, 0.6),
              "me_nov_fit": (0.005, 0.2, 0.5), "me_nov_scs": (0.006, 0.2, 0.4)}


def test_a_paper_like_report_agrees_with_every_finding():
    rows = paper_findings.findings(_report(PAPER_LIKE))
    assert len(rows) == 6
    assert [verdict for _, _, verdict in rows] == ["agrees"] * 6
    assert "rank 1 of 10" in rows[0][1] and "cma_mae 0.03000 (×1.7)" in rows[0][1]


def test_disagreements_ties_and_missing_methods_are_told_apart():
    rows = dict(PAPER_LIKE, cma_mae=(0.0, 0.1, 0.0), ns=(0.01, 0.3, 0.0))
    verdicts = [v for _, _, v in paper_findings.findings(_report(rows))]
    assert verdicts == ["agrees", "disagrees", "tie", "disagrees", "agrees", "agrees"]
    partial = {m: rows[m] for m in ("me_scs", "me_rand", "random")}
    verdicts = [v for _, _, v in paper_findings.findings(_report(partial, ("ns", "cma_mae")))]
    assert verdicts[0] == "agrees"
    assert all(v.startswith(paper_findings.NOT_YET) for v in verdicts[1:])


def test_main_writes_findings_beside_the_report(tmp_path, capsys):
    path = tmp_path / "report.json"
    path.write_text(json.dumps(_report(PAPER_LIKE)))
    assert paper_findings.main([str(path)]) == 0
    text = (tmp_path / "findings.md").read_text()
    assert text == capsys.readouterr().out and "| ME-scs first" in text
    assert paper_findings.main([str(tmp_path / "missing.json")]) == 2
