"""The comparison study: a real-physics smoke run of all 15 methods, the report, bad input."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from scipy.stats import mannwhitneyu

from pipeline.cli import main
from pipeline.qd.methods import METHODS
from pipeline.study.comparison import study_runs
from pipeline.study.report import method_style
from pipeline.study.statistics import significance, top10_per_seed


@pytest.mark.slow
def test_every_method_runs_on_the_real_domain_and_lands_in_the_report(tmp_path, capsys):
    out = tmp_path / "study"
    args = ["compare", "--robot", "kuka_wsg50", "--object", "power_drill", "--methods", "all",
            "--budget", "8", "--batch-size", "4", "--initial-population", "4", "--seeds", "0",
            "--executor", "serial", "--out", str(out)]
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text(),
                        parse_constant=pytest.fail)  # strict JSON: no NaN or Infinity
    rows = {row["method"]: row for row in report["summary"]}
    assert set(rows) == set(METHODS)
    for method in METHODS:
        summary = json.loads((out / method / "seed0" / "generate" / "summary.json").read_text())
        assert summary["evaluations"] == 8 and summary["method"] == method
        assert rows[method]["runs"] == "1/1"
    for plot in ("cvg_success.png", "cvg_outcome.png", "top10_fitness.png"):
        assert (out / plot).read_bytes()[:4] == b"\x89PNG"
    markdown = (out / "report.md").read_text()
    assert all(f"| {m} |" in markdown for m in METHODS)
    capsys.readouterr()
    assert main(args) == 0  # everything finished: nothing reruns
    assert capsys.readouterr().out.count("generate: up to date") == len(METHODS)
    other_budget = [a if a != "8" else "12" for a in args]
    assert main(other_budget) == 2  # a finished run of another budget is not mixed in
    assert "finished 8-evaluation run of this config; pass --extend" in capsys.readouterr().err


@pytest.mark.parametrize("flags, message", [
    (["--methods", "me_scs,cma_xx"], "unknown method 'cma_xx'"),
    (["--seeds", "0,a"], "--seeds must be comma-separated integers"),
    (["--budget", "-5"], "--budget must be positive"),
])
def test_bad_input_fails_before_running_anything(tmp_path, capsys, flags, message):
    out = tmp_path / "study"
    assert main(["compare", "--object", "power_drill", "--out", str(out), *flags]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_an_interrupted_study_stops_as_interrupted_not_as_a_failed_run(tmp_path, capsys,
                                                                        monkeypatch):
    import pipeline.stages.generate as generate_stage

    def interrupted(*_args, **_kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(generate_stage, "run_generation", interrupted)
    out = tmp_path / "study"
    assert main(["compare", "--object", "power_drill", "--methods", "random,me_scs",
                 "--budget", "10", "--executor", "serial", "--out", str(out)]) == 130
    captured = capsys.readouterr()
    assert "run 2/2" not in captured.out  # the study stopped at the interrupt
    assert captured.err.count("interrupted; rerun the same command to resume") == 1
    assert "failed or conflicts" not in captured.err


def test_significance_is_mann_whitney_against_me_scs_holm_corrected():
    rng = np.random.default_rng(0)
    finals = []
    for method, centre in [("me_scs", 0.05), ("me_rand", 0.01), ("random", 0.049)]:
        for seed in range(6):
            finals.append({"method": method, "seed": seed,
                           "cvg_success": centre + 1e-4 * rng.standard_normal(),
                           "top10": ";".join(f"{v:.4f}" for v in rng.uniform(0, 1, 10))})
    final = pd.DataFrame(finals)
    table = significance(final, ["me_scs", "me_rand", "random"]).set_index("method")
    raw = [mannwhitneyu(final[final.method == m].cvg_success,
                        final[final.method == "me_scs"].cvg_success).pvalue
           for m in ("me_rand", "random")]
    assert table.loc["me_rand", "p_cvg_success"] == pytest.approx(raw[0])
    # Holm: the smallest p is multiplied by the number of tests, the next by one fewer
    low, high = sorted(raw)
    assert sorted(table["p_cvg_success_holm"]) == pytest.approx(
        [min(1, 2 * low), min(1, max(2 * low, high))])
    assert table.loc["me_rand", "p_cvg_success_holm"] < 0.05
    per_seed = [top10_per_seed(final, m) for m in ("random", "me_scs")]
    assert len(per_seed[0]) == 6  # one value per seed, not ten
    assert table.loc["random", "p_top10"] == pytest.approx(mannwhitneyu(*per_seed).pvalue)


def test_a_seed_with_fewer_than_ten_successes_counts_the_missing_ones_as_zero():
    final = pd.DataFrame([{"method": "ns", "top10": "0.9;0.8"}, {"method": "ns", "top10": None}])
    assert top10_per_seed(final, "ns") == pytest.approx([0.17, 0.0])


def test_first_success_median_counts_a_seed_that_never_succeeded_as_latest():
    from pipeline.study.report import _markdown, _summary_table

    final = pd.DataFrame([{"method": m, "seed": k, "first_success_at": first,
                           "cvg_success": 0.0, "cvg_outcome": 0.0, "success_ratio": 0.0,
                           "outcome_ratio": 0.0, "successes": 0, "evals_per_second": 1.0,
                           "top10": None}
                          for m, firsts in [("me_scs", [70, 90, None]), ("ns", [None, None, 5])]
                          for k, first in enumerate(firsts)])
    summary = _summary_table(final, ["me_scs", "ns"], [0, 1, 2]).set_index("method")
    assert summary.loc["me_scs", "first_success_median"] == 90
    assert np.isinf(summary.loc["ns", "first_success_median"])
    tests = significance(final, ["me_scs", "ns"])
    markdown = _markdown(summary.reset_index(), tests, "r", "o", 100, [0, 1, 2])
    assert "| 0 | 90 |" in markdown and "| 0 | none |" in markdown
    # the correction is over the comparisons made, not the methods listed
    assert "Holm-corrected over the 1 comparison with finished runs" in markdown
    assert "smallest attainable p is 0.1 " in markdown


def test_tied_values_get_the_exact_p_value_not_the_normal_approximation():
    from pipeline.study.statistics import mann_whitney

    # 3 seeds against 3 with ties (equal cell counts are common): exact p = 0.1, the smallest
    # attainable; scipy's default approximation would say 0.072
    assert mann_whitney([1, 1, 2], [3, 3, 4]) == pytest.approx(0.1)
    assert mann_whitney([0, 0], [0, 0]) == 1.0


def test_curves_interpolate_between_logged_batches():
    from pipeline.study.statistics import curve_quartiles

    # a CMA run logs after each 540-evaluation batch; a ME run every 100
    cma = pd.DataFrame({"evaluations": [540, 1080], "cvg_success": [0.0, 0.0054]})
    me = pd.DataFrame({"evaluations": np.arange(100, 1100, 100),
                       "cvg_success": np.arange(1, 11) * 1e-4})
    curves = {("cma_mae", 0): cma, ("me_scs", 0): me}
    q = curve_quartiles(curves, "cma_mae", "cvg_success", 1000).set_index("evaluations")
    assert q.loc[1000.0, "median"] == pytest.approx(0.0054 * 460 / 540)  # not 0.0 (at 540)
    q = curve_quartiles(curves, "me_scs", "cvg_success", 1000).set_index("evaluations")
    assert q.loc[50.0, "median"] == pytest.approx(0.5e-4)  # from (0, 0)
    assert q.loc[1000.0, "median"] == pytest.approx(1e-3)


def test_the_top10_plot_counts_missing_fitnesses_as_zero():
    from pipeline.study.statistics import top10

    final = pd.DataFrame([{"method": "ns", "top10": "0.9"}, {"method": "ns", "top10": None}])
    assert list(top10(final, "ns")) == [0.9]
    assert sorted(top10(final, "ns", padded=True)) == [0.0] * 19 + [0.9]


def test_every_method_is_drawn_in_its_own_colour():
    styles = {m: method_style(m) for m in METHODS}
    assert len({s["color"] for s in styles.values()}) == len(METHODS)
    assert styles["me_scs"]["linewidth"] > styles["me_rand"]["linewidth"]
    assert styles["cma_mae"]["linestyle"] != styles["ns"]["linestyle"] != styles["me_fit"][
        "linestyle"]


def test_study_runs_are_one_directory_per_method_and_seed(tmp_path):
    runs = study_runs(["me_scs", "ns"], [0, 1], tmp_path, budget=100)
    assert [(r.method, r.seed) for r in runs] == [("me_scs", 0), ("me_scs", 1), ("ns", 0),
                                                  ("ns", 1)]
    assert runs[3].run_dir == tmp_path / "ns" / "seed1" and not runs[3].finished
    manifest = runs[3].run_dir / "generate" / "manifest.json"
    manifest.parent.mkdir(parents=True)
    manifest.write_text('{"config": {"budget": 50}}')  # finished, but still to be extended
    assert not runs[3].finished
    manifest.write_text('{"config": {"budget": 100}}')
    assert runs[3].finished


def test_a_study_split_over_processes_reports_every_seed_found(tmp_path):
    from pipeline.study.comparison import seeds_on_disk

    for folder in ("me_scs/seed0", "ns/seed3", "ns/seedx", "other/seed9"):
        (tmp_path / folder).mkdir(parents=True)
    assert seeds_on_disk(["me_scs", "ns"], tmp_path) == [0, 3]
    kept = tmp_path / "kept"
    kept.mkdir()
    for name in ("ns_seed5_summary.json", "me_nov_scs_seed7_summary.json", "ns_seedx_summary.json"):
        (kept / name).write_text("{}")
    assert seeds_on_disk(["me_scs", "ns"], tmp_path, kept) == [0, 3, 5]


@pytest.mark.slow
def test_runs_kept_in_results_survive_their_run_directories(tmp_path, capsys):
    import shutil

    out, results = tmp_path / "study", tmp_path / "kept"
    args = ["compare", "--object", "power_drill", "--methods", "random", "--budget", "4",
            "--seeds", "0", "--executor", "serial", "--out", str(out), "--results", str(results)]
    assert main(args) == 0
    for name in ("summary.json", "metrics.csv", "manifest.json"):
        assert (results / f"random_seed0_{name}").read_bytes() == \
            (out / "random" / "seed0" / "generate" / name).read_bytes()
    first = json.loads((results / "report.json").read_text())["summary"]
    assert not (out / "report.json").exists()  # the report goes to --results
    shutil.rmtree(out)
    capsys.readouterr()
    assert main(args) == 0
    assert "kept in" in capsys.readouterr().out  # not run again
    assert not (out / "random").exists()
    assert json.loads((results / "report.json").read_text())["summary"] == first
    # --report-only: the seeds asked for, and every method kept in --results
    assert main(["compare", "--object", "power_drill", "--methods", "me_scs", "--budget", "4",
                 "--seeds", "0,1", "--report-only", "--out", str(out),
                 "--results", str(results)]) == 0
    rows = {r["method"]: r["runs"] for r in
            json.loads((results / "report.json").read_text())["summary"]}
    assert rows == {"me_scs": "0/2", "random": "1/2"}


@pytest.mark.parametrize("change, message", [
    (["--budget", "6"], "(budget: 4 → 6)"),
    (["--budget", "6", "--extend"], "(budget: 4 → 6)"),
    (["--batch-size", "2"], "params.batch_size: 100 → 2"),
    (["--object", "mug"], "object: \"power_drill\" → \"mug\""),
])
def test_a_results_folder_keeping_other_settings_is_refused_before_running(tmp_path, capsys,
                                                                           change, message):
    results = tmp_path / "kept"
    args = ["compare", "--object", "power_drill", "--methods", "random", "--budget", "4",
            "--seeds", "0", "--executor", "serial", "--out", str(tmp_path / "a"),
            "--results", str(results)]
    assert main(args) == 0
    kept = (results / "random_seed0_summary.json").read_bytes()
    other = [*args[:-4], "--out", str(tmp_path / "b"), "--results", str(results)]
    for flag, value in zip(change[::2], change[1::2], strict=False):
        other = other[:other.index(flag) + 1] + [value] + other[other.index(flag) + 2:] \
            if flag in other else [*other, flag, value]
    if "--extend" in change:
        other.append("--extend")
    capsys.readouterr()
    assert main(other) == 2
    err = capsys.readouterr().err
    assert "keeps a random seed 0 run of other settings" in err and message in err
    assert not (tmp_path / "b").exists()  # nothing ran
    assert (results / "random_seed0_summary.json").read_bytes() == kept


def test_a_half_kept_run_does_not_count(tmp_path):
    (tmp_path / "ns_seed0_summary.json").write_text('{"evaluations": 10}')
    run = study_runs(["ns"], [0], tmp_path / "out", 10, results=tmp_path)[0]
    assert not run.is_kept and not run.finished  # the summary is written last
    (tmp_path / "ns_seed0_metrics.csv").write_text("evaluations\n10\n")
    assert run.finished_kept and run.finished and run.kept_config() is None
