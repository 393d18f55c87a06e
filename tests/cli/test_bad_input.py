"""Bad input through the real command line: one clear line, exit code 2, nothing left behind.

Every case runs ``pipeline.cli.main`` as the shell would, and checks that it fails with a single
``error: …`` line on stderr (no traceback), and that no stage left anything a later run would
trust (a manifest or a dataset).
"""

from __future__ import annotations

import pytest

from pipeline.cli import main

DRILL = ["--robot", "kuka_wsg50", "--object", "power_drill"]
GENOME_18 = ",".join(["0.1"] * 18)

# (argv, a fragment of the error line). RUN, DATA, FILE, TEXT_STL, EMPTY_OBJ, BAD_YAML and
# PROC are replaced by paths made for each case.
CASES = [
    (["generate", *DRILL, "--seed", "-1"], "--seed must be ≥ 0"),
    (["difficulty", *DRILL, "--seed", "-3"], "--seed must be ≥ 0"),
    (["dataset", *DRILL, "--seed", "-1"], "--seed must be ≥ 0"),
    (["compare", *DRILL, "--seeds=-1"], "--seeds must be ≥ 0"),
    (["compare", *DRILL, "--seeds", "0,a"], "--seeds must be comma-separated integers"),
    (["compare", *DRILL, "--methods", "nope"], "unknown method 'nope'"),
    (["compare", *DRILL, "--methods", ","], "--methods and --seeds must name at least one"),
    (["compare", *DRILL, "--budget", "-5"], "--budget must be positive"),
    (["compare", *DRILL, "--workers", "1000"], "--workers"),
    (["generate", *DRILL, "--budget", "0"], "--budget must be positive"),
    (["generate", *DRILL, "--budget", "-5"], "--budget must be positive"),
    (["generate", *DRILL, "--budget", "1000000000000"], "--budget must be at most"),
    (["generate", *DRILL, "--method", "nope"], "unknown method 'nope'"),
    (["generate", *DRILL, "--batch-size", "0"], "--batch-size must be positive"),
    (["generate", *DRILL, "--initial-population", "-1"], "--initial-population must be positive"),
    (["generate", *DRILL, "--checkpoint-every", "0"], "--checkpoint-every must be positive"),
    (["generate", *DRILL, "--workers", "0"], "--workers must be at least 1"),
    (["generate", *DRILL, "--workers", "1000"], "--workers must be at most"),
    (["generate", *DRILL, "--executor", "dask", "--scheduler", "not a url"],
     "--scheduler must be an address like tcp://host:8786"),
    (["generate", *DRILL, "--scheduler", "tcp://10.0.0.5:8786"],
     "--scheduler needs --executor dask"),
    (["difficulty", *DRILL, "--n-ed", "0"], "--n-ed must be positive"),
    (["difficulty", *DRILL, "--n-ed", "99999999999"], "--n-ed must be at most"),
    (["ingest", "--robot", "../objects/catalogue", "--object", "mug"], "unknown robot"),
    (["ingest", "--robot", "kuka", "--object", "mug"], "unknown robot 'kuka'"),
    (["ingest", "--robot", "BAD_YAML", "--object", "mug"], "is not a robot description"),
    (["ingest", "--robot", "missing.yaml", "--object", "mug"], "robot file missing.yaml"),
    (["ingest", "--object", "powerdrill"], "unknown object 'powerdrill'"),
    (["ingest", "--object", "missing.stl"], "mesh file not found"),
    (["ingest", "--object", "TEXT_STL"], "not an STL file"),
    (["ingest", "--object", "EMPTY_OBJ"], "TEXT"),
    (["ingest", "--object", "FILE.xyz"], "unsupported mesh format"),
    (["ingest", "--object", "mug", "--scale", "0"], "--scale must be a positive number"),
    (["ingest", "--object", "mug", "--scale", "-1"], "--scale must be a positive number"),
    (["ingest", "--object", "mug", "--mass", "-1"], "--mass must be a positive number"),
    (["ingest", "--object", "mug", "--density", "0"], "--density must be a positive number"),
    (["ingest", "--object", "mug", "--vhacd-resolution", "5"], "--vhacd-resolution must be"),
    (["replay", *DRILL, "--robustness-trials", "-1"], "--robustness-trials must be ≥ 0"),
    (["replay", *DRILL, "--cameras", "top"], "unknown camera"),
    (["replay", *DRILL, "--image-size", "8"], "--image-size must be between 16 and 1024"),
    (["replay", *DRILL, "--poses", "-1"], "--poses must be between 0 and"),
    (["replay", *DRILL, "--poses", "3", "--pose-region", "dz=0:1"], "--pose-region: pose region"),
    (["dataset", *DRILL, "--pose-region", "dx=0.1:-0.1"], "--pose-region: pose region dx"),
    (["policy-eval", *DRILL, "--policy", "PROC", "--episodes", "0"], "--episodes must be"),
    (["policy-eval", *DRILL, "--policy", "PROC", "--pose-region", "dyaw=x"], "--pose-region"),
    (["export", *DRILL, "--valid-fraction", "1.5"], "--valid-fraction must be in [0, 1)"),
    (["export", *DRILL, "--dataset-dir", "FILE"], "is a file"),
    (["dataset", *DRILL, "--force", "nosuchstage"], "--force names unknown stage"),
    (["generate", *DRILL, "--force", "export"], "--force export: this command does not run"),
    (["ingest", *DRILL, "--run-dir", "FILE"], "is a file, not a folder"),
    (["ingest", *DRILL, "--run-dir", "PROC"], "cannot write to run folder"),
    (["evaluate", *DRILL, "--genome", "0.1,0.2"], "--genome needs 18 finite genes"),
    (["evaluate", *DRILL, "--genome", "a,b"], "--genome must be comma-separated numbers"),
    (["evaluate", *DRILL, f"--genome={GENOME_18.replace('0.1', 'nan', 1)}"], "finite genes"),
    (["evaluate", *DRILL, f"--genome={GENOME_18.replace('0.1', '2.0', 1)}"],
     "genes must lie in [-1, 1]"),
]


def _paths(tmp_path) -> dict[str, str]:
    (tmp_path / "a_file").write_text("not a folder")
    (tmp_path / "notes.stl").write_text("these are my notes, not a mesh\n" * 20)
    (tmp_path / "empty.obj").write_text("")
    (tmp_path / "bad.yaml").write_text("name: not a robot\n")
    return {"RUN": str(tmp_path / "run"), "FILE.xyz": str(tmp_path / "a_file.xyz"),
            "FILE": str(tmp_path / "a_file"), "TEXT_STL": str(tmp_path / "notes.stl"),
            "EMPTY_OBJ": str(tmp_path / "empty.obj"), "BAD_YAML": str(tmp_path / "bad.yaml"),
            "PROC": "/proc/qd-grasp-cannot-be-here"}


def test_the_table_covers_every_stage_command_and_no_case_twice():
    assert {argv[0] for argv, _ in CASES} >= {"ingest", "difficulty", "generate", "replay",
                                               "export", "dataset", "evaluate", "compare",
                                               "policy-eval"}
    assert len({tuple(argv) for argv, _ in CASES}) == len(CASES)


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(a[:1] + a[-2:]) for a, _ in CASES])
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(argv, message, tmp_path, capsys,
                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)  # default run folders and datasets land here, if anywhere
    paths = _paths(tmp_path)
    if paths["FILE.xyz"] and "FILE.xyz" in argv:
        (tmp_path / "a_file.xyz").write_text("x")
    argv = [paths.get(a, a) for a in argv]
    if "--run-dir" not in argv and argv[0] not in ("evaluate", "compare", "policy-eval"):
        argv += ["--run-dir", paths["RUN"]]
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    if message != "TEXT":
        assert message in lines[0]
    assert not list(tmp_path.rglob("manifest.json"))  # no stage finished
    assert not (tmp_path / "datasets").exists()
