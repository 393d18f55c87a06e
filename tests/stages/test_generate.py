"""Generate stage: outputs, resume after kill -9 and SIGTERM, --extend, checkpoints, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from pipeline.cli import main
from pipeline.qd.generation import CHECKPOINT, LEGACY_CHECKPOINT
from pipeline.qd.state import pack, unpack
from pipeline.util.paths import REPO_ROOT

pytestmark = pytest.mark.slow  # real searches, killed and resumed
SMALL = ["--robot", "kuka_wsg50", "--object", "power_drill", "--budget", "30",
         "--batch-size", "10", "--initial-population", "10", "--checkpoint-every", "10"]


def _generate(run_dir, *extra) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "pipeline", "generate", *SMALL,
                             "--run-dir", str(run_dir), *extra], cwd=REPO_ROOT,
                            env=os.environ.copy(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def _outputs(run_dir) -> dict:
    folder = run_dir / "generate"
    return {name: (folder / name).read_text()
            for name in ("outcome_archive.csv", "success_archive.csv", "metrics.csv")}


def test_kill_9_then_resume_equals_an_uninterrupted_run_on_another_executor(tmp_path):
    reference = _generate(tmp_path / "reference", "--executor", "processes", "--workers", "2")
    killed = _generate(tmp_path / "killed", "--executor", "serial")
    checkpoint = tmp_path / "killed" / "generate" / CHECKPOINT
    deadline = time.time() + 300
    while not checkpoint.exists() and time.time() < deadline and killed.poll() is None:
        time.sleep(0.05)
    assert killed.poll() is None, "the run finished before it could be killed"
    os.kill(killed.pid, signal.SIGKILL)
    killed.wait()
    assert not (tmp_path / "killed" / "generate" / "manifest.json").exists()
    resumed = _generate(tmp_path / "killed", "--executor", "serial")
    assert resumed.wait(timeout=600) == 0, resumed.stderr.read()
    assert reference.wait(timeout=600) == 0, reference.stderr.read()
    assert _outputs(tmp_path / "killed") == _outputs(tmp_path / "reference")
    manifest = json.loads((tmp_path / "killed" / "generate" / "manifest.json").read_text())
    assert manifest["config"]["seed"] == 0 and manifest["code_version"] and manifest["packages"]
    summary = manifest["outputs"]["summary"]
    assert summary["evaluations"] == 30 and summary["evals_per_second"] > 0


@pytest.mark.parametrize("flags, message", [
    (["--method", "cma_xx"], "unknown method"),
    (["--budget", "0"], "--budget must be positive"),
    (["--workers", "0"], "--workers must be at least 1"),
    (["--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask"),
])
def test_bad_generate_input_is_one_line(tmp_path, capsys, flags, message):
    args = ["generate", *SMALL, "--run-dir", str(tmp_path / "r"), *flags]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_a_run_dir_from_another_config_is_not_overwritten(tmp_path, capsys):
    run_dir = tmp_path / "r"
    base = ["generate", *SMALL[:4], "--budget", "10", "--batch-size", "10",
            "--initial-population", "10", "--executor", "serial", "--run-dir", str(run_dir)]
    assert main(base) == 0
    before = (run_dir / "generate" / "outcome_archive.csv").read_text()
    capsys.readouterr()
    assert main([*base, "--seed", "1"]) == 2
    assert "another config (seed: 0 → 1); repeat the flags it ran with, pass --force generate" \
        in capsys.readouterr().err
    assert (run_dir / "generate" / "outcome_archive.csv").read_text() == before
    assert main(base) == 0 and "skipped" in capsys.readouterr().out


def _small(run_dir, budget, *extra) -> list[str]:
    return ["generate", *SMALL[:4], "--budget", str(budget), "--batch-size", "10",
            "--initial-population", "10", "--executor", "serial", "--run-dir", str(run_dir),
            *extra]


def test_a_method_spelled_as_in_the_paper_names_the_same_run(tmp_path, capsys):
    assert main(_small(tmp_path / "r", 10, "--method", "ME-scs")) == 0
    capsys.readouterr()
    assert main(_small(tmp_path / "r", 10, "--method", "me_scs")) == 0
    assert "generate: up to date" in capsys.readouterr().out
    summary = json.loads((tmp_path / "r" / "generate" / "summary.json").read_text())
    assert summary["method"] == "me_scs"


def test_extend_continues_a_finished_run_to_the_archive_of_a_longer_one(tmp_path, capsys):
    assert main(_small(tmp_path / "fresh", 30)) == 0
    assert main(_small(tmp_path / "grown", 20)) == 0
    capsys.readouterr()
    assert main(_small(tmp_path / "grown", 30)) == 2  # never silently
    assert "finished 20-evaluation run of this config; pass --extend" in capsys.readouterr().err
    assert main(_small(tmp_path / "grown", 30, "--extend")) == 0
    assert "extending the finished 20-evaluation run to 30" in capsys.readouterr().out
    assert _outputs(tmp_path / "grown") == _outputs(tmp_path / "fresh")
    summary = json.loads((tmp_path / "grown" / "generate" / "summary.json").read_text())
    assert summary["extended_from"] == [20] and summary["equals_a_fresh_run"] is True
    assert main(_small(tmp_path / "grown", 20, "--extend")) == 2  # shrinking is not extending
    assert "another config (budget: 30 → 20)" in capsys.readouterr().err


def test_extending_past_a_cut_generation_says_it_differs(tmp_path, capsys):
    assert main(_small(tmp_path / "r", 15)) == 0  # the second generation of 10 is cut to 5
    assert main(_small(tmp_path / "r", 20, "--extend")) == 0
    assert "cut short" in capsys.readouterr().out
    summary = json.loads((tmp_path / "r" / "generate" / "summary.json").read_text())
    assert summary["extended_from"] == [15] and summary["equals_a_fresh_run"] is False
    assert summary["evaluations"] == 20


def test_extend_refuses_without_the_finished_runs_checkpoint(tmp_path, capsys):
    assert main(_small(tmp_path / "r", 10)) == 0
    (tmp_path / "r" / "generate" / CHECKPOINT).unlink()
    capsys.readouterr()
    assert main(_small(tmp_path / "r", 20, "--extend")) == 2  # not a silent restart from 0
    assert "no checkpoint of its finished run to extend" in capsys.readouterr().err
    assert (tmp_path / "r" / "generate" / "manifest.json").exists()


def _killed_after(evaluations: int):
    """A run_generation that stops at ``evaluations`` (checkpointed) as a kill would."""
    import pipeline.stages.generate as generate_stage

    real = generate_stage.run_generation

    def killed(state, executor, budget, folder, **kw):
        real(state, executor, evaluations, folder, **{**kw, "checkpoint_every": 10})
        raise KeyboardInterrupt
    return killed


def test_an_extension_killed_midway_is_finished_by_its_own_budget(tmp_path, capsys,
                                                                  monkeypatch):
    import pipeline.stages.generate as generate_stage

    real = generate_stage.run_generation
    killed_at_20 = _killed_after(20)

    assert main(_small(tmp_path / "fresh", 30)) == 0
    assert main(_small(tmp_path / "r", 10)) == 0
    monkeypatch.setattr(generate_stage, "run_generation", killed_at_20)
    assert main(_small(tmp_path / "r", 30, "--extend")) == 130
    monkeypatch.setattr(generate_stage, "run_generation", real)
    capsys.readouterr()
    assert main(_small(tmp_path / "r", 10)) == 2  # the old budget no longer describes it
    assert "unfinished run of this config to --budget 30 (20 evaluations done)" in \
        capsys.readouterr().err
    assert main(_small(tmp_path / "r", 30)) == 0
    assert _outputs(tmp_path / "r") == _outputs(tmp_path / "fresh")


def test_sigterm_saves_the_last_generation_and_the_rerun_resumes_there(tmp_path, capsys,
                                                                       monkeypatch):
    import pipeline.stages.generate as generate_stage

    real = generate_stage.run_generation

    def terminated_at_20(state, executor, budget, folder, progress=None, **kw):
        def progress_then_kill(s, rate):
            progress(s, rate)
            if s.evaluations == 20:  # as `kill PID` or a scheduler's timeout would
                os.kill(os.getpid(), signal.SIGTERM)
        return real(state, executor, budget, folder, progress=progress_then_kill, **kw)

    assert main(_small(tmp_path / "fresh", 30)) == 0
    handler = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(generate_stage, "run_generation", terminated_at_20)
    # No periodic checkpoint before the end: only the interrupt can have saved the 20.
    assert main(_small(tmp_path / "r", 30, "--checkpoint-every", "1000")) == 130
    assert "interrupted; rerun the same command to resume" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is handler  # the CLI put the caller's back
    monkeypatch.setattr(generate_stage, "run_generation", real)
    assert main(_small(tmp_path / "r", 30, "--checkpoint-every", "1000")) == 0
    assert "resuming at 20/30 evaluations" in capsys.readouterr().out
    assert _outputs(tmp_path / "r") == _outputs(tmp_path / "fresh")


def test_a_burst_of_sigterms_still_saves_the_last_generation_and_journals_it(tmp_path, capsys,
                                                                             monkeypatch):
    # A sweep's object gets one SIGTERM per exiting thread of its dead Dask worker
    # (PR_SET_PDEATHSIG): the second lands while the first one's save is under way.
    import pipeline.qd.generation as generation
    import pipeline.stages.generate as generate_stage
    from pipeline.core.attempts import attempts

    real_run, real_save = generate_stage.run_generation, generation._save_checkpoint

    def terminated_at_20(state, executor, budget, folder, progress=None, **kw):
        def progress_then_kill(s, rate):
            progress(s, rate)
            if s.evaluations == 20:
                os.kill(os.getpid(), signal.SIGTERM)
        return real_run(state, executor, budget, folder, progress=progress_then_kill, **kw)

    def save_under_a_second_sigterm(folder, packed_state):
        os.kill(os.getpid(), signal.SIGTERM)
        real_save(folder, packed_state)

    monkeypatch.setattr(generate_stage, "run_generation", terminated_at_20)
    monkeypatch.setattr(generation, "_save_checkpoint", save_under_a_second_sigterm)
    run_dir = tmp_path / "r"
    assert main(_small(run_dir, 30, "--checkpoint-every", "1000")) == 130
    assert "interrupted; rerun the same command to resume" in capsys.readouterr().err
    assert [a["outcome"] for a in attempts(run_dir)] == ["interrupted"]
    monkeypatch.setattr(generate_stage, "run_generation", real_run)
    monkeypatch.setattr(generation, "_save_checkpoint", real_save)
    assert main(_small(run_dir, 30, "--checkpoint-every", "1000")) == 0
    assert "resuming at 20/30 evaluations" in capsys.readouterr().out


def _rewrite_checkpoint(run_dir, change) -> None:
    """Apply ``change`` to the state tree of ``run_dir``'s generate checkpoint."""
    path = run_dir / "generate" / CHECKPOINT
    tree = unpack(path.read_bytes())
    change(tree)
    path.write_bytes(pack(tree))


def test_a_checkpoint_of_older_search_code_starts_over_not_resumes(tmp_path, capsys,
                                                                    monkeypatch):
    import pipeline.stages.generate as generate_stage

    real = generate_stage.run_generation
    killed_at_20 = _killed_after(20)

    assert main(_small(tmp_path / "fresh", 30)) == 0
    monkeypatch.setattr(generate_stage, "run_generation", killed_at_20)
    assert main(_small(tmp_path / "r", 30)) == 130
    monkeypatch.setattr(generate_stage, "run_generation", real)
    # as written before the method's search changed (its class raised STATE_VERSION since)
    _rewrite_checkpoint(tmp_path / "r", lambda tree: tree["method"].update(
        version=tree["method"]["version"] - 1))
    capsys.readouterr()
    assert main(_small(tmp_path / "r", 30)) == 0
    out = capsys.readouterr().out
    assert "older version of the search code; starting over" in out and "resuming" not in out
    assert _outputs(tmp_path / "r") == _outputs(tmp_path / "fresh")


def test_a_checkpoint_that_never_recorded_a_cut_extends_but_cannot_vouch_for_exactness(
        tmp_path):
    assert main(_small(tmp_path / "r", 10)) == 0
    _rewrite_checkpoint(tmp_path / "r", lambda tree: tree.update(truncated=None, budget=None))
    assert main(_small(tmp_path / "r", 20, "--extend")) == 0
    summary = json.loads((tmp_path / "r" / "generate" / "summary.json").read_text())
    assert summary["extended_from"] == [10] and summary["equals_a_fresh_run"] is None


class _Payload:
    """Unpickling it creates ``path``, as a crafted checkpoint could run any command."""

    def __init__(self, path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_a_crafted_pickle_checkpoint_is_refused_never_executed(tmp_path, capsys):
    import pickle

    sentinel = tmp_path / "pwned"
    folder = tmp_path / "r" / "generate"
    folder.mkdir(parents=True)
    (folder / LEGACY_CHECKPOINT).write_bytes(pickle.dumps(_Payload(sentinel)))
    capsys.readouterr()
    assert main(_small(tmp_path / "r", 10)) == 2
    line = _one_line(capsys.readouterr().err)
    assert LEGACY_CHECKPOINT in line and "never loaded" in line and "--force generate" in line
    assert not sentinel.exists()
    assert main(_small(tmp_path / "r", 10, "--force", "generate")) == 0  # the way out
    assert not sentinel.exists() and not (folder / LEGACY_CHECKPOINT).exists()
    assert (folder / CHECKPOINT).exists()


@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_a_damaged_checkpoint_is_one_line_and_force_generate_gets_past_it(
        tmp_path, capsys, monkeypatch, damage):
    import pipeline.stages.generate as generate_stage

    real = generate_stage.run_generation
    assert main(_small(tmp_path / "fresh", 30)) == 0
    monkeypatch.setattr(generate_stage, "run_generation", _killed_after(20))
    assert main(_small(tmp_path / "r", 30)) == 130
    monkeypatch.setattr(generate_stage, "run_generation", real)
    path = tmp_path / "r" / "generate" / CHECKPOINT
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3] if damage == "truncated" else b"\x00garbage" * 50)
    capsys.readouterr()
    for _ in range(2):  # every rerun says the same, nothing is overwritten meanwhile
        assert main(_small(tmp_path / "r", 30)) == 2
        line = _one_line(capsys.readouterr().err)
        assert str(path) in line and "--force generate" in line
    assert main(_small(tmp_path / "r", 30, "--force", "generate")) == 0
    assert _outputs(tmp_path / "r") == _outputs(tmp_path / "fresh")
