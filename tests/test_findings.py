"""pipeline.study.findings: the paper's findings read off a comparison report."""

from __future__ import annotations

import json

from pipeline.qd.methods import METHODS
from pipeline.study import findings as paper_findings


def _report(rows: dict[str, tuple[float, float, float]], runs: dict[str, str] | None = None
            ) -> dict:
    """rows: method -> (cvg(A_s) median, cvg(A_o) median, top-10 median); every method of
    the paper not in ``rows`` is in the report with no finished run."""
    runs = runs or {}
    summary = [{"method": m, "runs": runs.get(m, "2/2"), "cvg_success_median": s,
                "cvg_outcome_median": o, "top10_median": t} for m, (s, o, t) in rows.items()]
    summary += [{"method": m, "runs": "0/2"} for m in METHODS if m not in rows]
    return {"robot": "r", "object": "o", "budget": 10, "seeds": [0, 1], "summary": summary}


# As in the paper: ME-scs far ahead, CMA-MAE and ME-rand next, NSMBS ≈ SERENE > NS, ...;
# in the 400k study ME-nov-scs level with ME-scs, the fitness-first variants next, ME-nov last
PAPER_LIKE = {m: (0.001, 0.2, 0.1) for m in METHODS} | {
    "me_scs": (0.05, 0.2, 0.5), "cma_mae": (0.03, 0.2, 0.4), "me_rand": (0.02, 0.3, 0.3),
    "nsmbs": (0.012, 0.2, 0.2), "serene": (0.01, 0.2, 0.2), "ns": (0.0, 0.1, 0.0),
    "random": (0.0, 0.1, 0.1), "fit": (0.001, 0.2, 0.05), "me_fit": (0.035, 0.2, 0.6),
    "me_nov_fit": (0.032, 0.2, 0.5), "me_nov_scs": (0.05, 0.2, 0.4)}
N_FINDINGS = 13


def verdicts(report: dict) -> list[str]:
    return [verdict for _, _, verdict in paper_findings.findings(report)]


def test_a_paper_like_report_agrees_with_every_finding():
    rows = paper_findings.findings(_report(PAPER_LIKE))
    assert [verdict for _, _, verdict in rows] == ["agrees"] * N_FINDINGS
    # ranked among the first study's 11 methods: ME-nov-scs, level with ME-scs, is not one
    assert "rank 1 of 11" in rows[0][1] and "cma_mae 0.03000 (×1.7)" in rows[0][1]
    assert rows[1][1] == "CMA-MAE rank 2, ME-rand rank 3 of 11"
    assert set(paper_findings.FIRST_STUDY) < set(METHODS)


def test_disagreements_ties_and_small_margins_are_told_apart():
    rows = dict(PAPER_LIKE, me_scs=(0.025, 0.2, 0.5), cma_mae=(0.0, 0.1, 0.0),
                ns=(0.01, 0.3, 0.0), serene=(0.001, 0.2, 0.2))
    assert verdicts(_report(rows))[:7] == ["first, small margin", "disagrees", "disagrees",
                                           "disagrees", "disagrees", "agrees", "agrees"]
    # ME-rand tied with another method across the rank-3 boundary; SERENE tied with NS
    rows = dict(PAPER_LIKE, nslc=(0.02, 0.2, 0.1), serene=(0.0, 0.2, 0.2))
    assert verdicts(_report(rows))[1:4] == ["tie", "disagrees", "tie"]
    # CMA-MAE ahead of ME-scs: not "next"
    rows = dict(PAPER_LIKE, cma_mae=(0.06, 0.2, 0.4))
    assert verdicts(_report(rows))[:2] == ["disagrees", "disagrees"]


def test_only_methods_with_every_seed_finished_are_judged():
    rows = {m: PAPER_LIKE[m] for m in ("me_scs", "me_rand", "random", "ns")}
    found = verdicts(_report(rows, runs={"ns": "1/2"}))
    assert found[0] == "agrees (provisional: 3 of 11 methods)"
    assert found[1] == f"{paper_findings.NOT_YET} (cma_mae 0/2 runs)"
    assert found[4] == f"{paper_findings.NOT_YET} (ns 1/2 runs)"
    assert all(v.startswith(paper_findings.NOT_YET) for v in found[1:])


def test_the_selection_operator_findings_disagree_and_tie_as_measured():
    rows = dict(PAPER_LIKE, me_nov_scs=(0.02, 0.2, 0.4), me_nov=(0.04, 0.2, 0.45),
                cma_mae=(0.02, 0.2, 0.4), fit=(0.001, 0.2, 0.2))
    found = paper_findings.findings(_report(rows))[6:]
    assert [verdict for _, _, verdict in found] == [
        "agrees",  # ME-fit 0.6 above ME-scs 0.5 on top-10
        "agrees",  # ME-nov-fit 0.5 above ME-nov-scs 0.4
        "disagrees",  # ME-nov-scs 0.02 against ME-scs 0.05: more than ×2 apart
        "disagrees",  # ME-nov 0.04 above ME-nov-fit 0.032
        "disagrees",  # ME-nov 0.04 above ME-nov-scs 0.02 on cvg(A_s)
        "disagrees",  # ME-nov 0.45 above ME-nov-scs 0.4 on top-10
        "tie"]  # CMA-MAE level with ME-nov-scs
    assert found[2][1] == "me_scs 0.05000, me_nov_scs 0.02000"
    fit_random = paper_findings.findings(_report(rows))[5]
    assert fit_random[1:] == ("Fit 0.200, Random 0.100", "disagrees")
    rows = {m: v for m, v in PAPER_LIKE.items() if m != "me_nov_fit"}
    assert verdicts(_report(rows))[9] == f"{paper_findings.NOT_YET} (me_nov_fit 0/2 runs)"


def test_the_benchmark_script_writes_findings_beside_the_report(tmp_path, capsys):
    import importlib.util

    from pipeline.util.paths import REPO_ROOT

    spec = importlib.util.spec_from_file_location(
        "paper_findings_script", REPO_ROOT / "benchmarks" / "paper_findings.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    path = tmp_path / "report.json"
    path.write_text(json.dumps(_report(PAPER_LIKE)))
    assert script.main([str(path)]) == 0
    text = (tmp_path / "findings.md").read_text()
    assert text == capsys.readouterr().out and "| ME-scs first" in text
    assert script.main([str(tmp_path / "missing.json")]) == 2


def test_verdicts_at_exact_thresholds_survive_float_rounding():
    # 9 cells against 6 is exactly ×1.5, but 9/15000 / (6/15000) == 1.4999999999999998
    rows = {m: (1 / 15000, 0.2, 0.1) for m in METHODS} | {
        "me_scs": (9 / 15000, 0.2, 0.5), "cma_mae": (6 / 15000, 0.2, 0.4)}
    assert verdicts(_report(rows))[0] == "agrees"
    # 0.1 + 0.2 against 0.3: a tie, not a win
    rows = dict(PAPER_LIKE, me_nov_fit=(0.005, 0.2, 0.1 + 0.2), me_nov_scs=(0.006, 0.2, 0.3))
    assert verdicts(_report(rows))[7] == "tie"


def test_methods_that_repeat_me_scs_are_checked_byte_for_byte(tmp_path):
    header = "evaluations,successes,cvg_success\n"
    # ME-scs seed 0 ends with 3 successful cells, seed 1 with 120 (150 successes): at λ = 100
    # successful elites the repeats may part ways
    (tmp_path / "me_scs_seed0_metrics.csv").write_text(header + "100,3,0.0002\n")
    (tmp_path / "me_nov_scs_seed0_metrics.csv").write_text(header + "100,3,0.0002\n")
    (tmp_path / "me_nov_fit_seed0_metrics.csv").write_text(header + "100,4,0.0002\n")
    (tmp_path / "me_scs_seed1_metrics.csv").write_text(header + "100,150,0.008\n")
    (tmp_path / "me_nov_scs_seed1_metrics.csv").write_text(header + "100,140,0.0075\n")
    lines = paper_findings.repeat_checks(tmp_path, [0, 1])
    assert len(lines) == 3
    assert lines[0].startswith("- me_nov_scs seed 0") and "identical, as expected" in lines[0]
    assert "(3 successful cells" in lines[0]
    assert "differs (ME-scs reached λ successful cells)" in lines[1]
    assert lines[2].startswith("- me_nov_fit seed 0") and "DIFFERS" in lines[2]
    text = paper_findings.markdown(_report(PAPER_LIKE), tmp_path)
    assert "must repeat ME-scs's run exactly" in text and lines[2] in text
    assert "must repeat" not in paper_findings.markdown(_report(PAPER_LIKE))
