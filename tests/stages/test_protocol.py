"""The protocol switch: what ``--protocol`` / ``--fidelity`` record, without simulating."""

from __future__ import annotations

from dataclasses import replace

import pytest

from pipeline.cli import build_parser
from pipeline.core.rundir import RunDir
from pipeline.sim.fidelity import FULL, FULL_SOLVER_ITERATIONS, Fidelity, fidelity
from pipeline.stages.difficulty import Difficulty
from pipeline.stages.generate import Generate


def _settings(stage, argv: list[str], tmp_path) -> dict:
    args = build_parser().parse_args([stage.name, "--object", "power_drill", *argv])
    return stage.settings(stage.configure(args), RunDir(tmp_path))


@pytest.mark.parametrize("stage", [Difficulty(), Generate()], ids=lambda s: s.name)
def test_paper_protocol_records_what_runs_before_fidelity_recorded(stage, tmp_path):
    # Runs of the paper's protocol keep their settings (and config hashes): no fidelity key,
    # no closing key (the palmar reflex alone).
    paper = _settings(stage, ["--protocol", "paper"], tmp_path)
    assert "fidelity" not in paper and "closing" not in paper
    assert "fidelity" not in _settings(stage, ["--protocol", "fast", "--fidelity", "full"],
                                       tmp_path)


@pytest.mark.parametrize("stage", [Difficulty(), Generate()], ids=lambda s: s.name)
def test_fast_protocol_is_the_default_and_records_its_fidelity(stage, tmp_path):
    default = _settings(stage, [], tmp_path)
    assert default == _settings(stage, ["--protocol", "fast"], tmp_path)
    # the paper's physics, outcome stops, and the hand closing at waypoint 2 when untouched
    assert default["fidelity"] == fidelity("outcome").to_dict()
    assert default["fidelity"]["solver_iterations"] == FULL_SOLVER_ITERATIONS
    assert default["closing"] == "waypoint"
    screen = _settings(stage, ["--fidelity", "fast", "--closing", "touch"], tmp_path)
    assert screen["fidelity"]["solver_iterations"] < FULL_SOLVER_ITERATIONS
    assert "closing" not in screen


@pytest.mark.parametrize("stage", [Difficulty(), Generate()], ids=lambda s: s.name)
def test_a_robot_without_a_described_gripper_takes_its_yamls_protocol(stage, tmp_path):
    allegro = _settings(stage, ["--robot", "kuka_allegro"], tmp_path)
    # its fast_protocol: block: the paper's physics in search, and the untouched hand closed
    # early (waypoint_close_step), which its pinches need
    assert allegro["closing"] == "waypoint"
    assert allegro["fidelity"] == fidelity("outcome").to_dict()
    if stage.name == "generate":
        assert allegro["params"]["approach_shares"] == "bandit"
        assert allegro["prior"]["pinch_centre"] is not None


def test_robustness_trials_follow_the_protocol_unless_given():
    from pipeline.stages.replay import Replay

    def trials(argv):
        args = build_parser().parse_args(["replay", "--object", "mug", *argv])
        return Replay().configure(args).robustness.trials

    assert trials(["--protocol", "paper"]) == 10
    assert trials([]) == trials(["--protocol", "fast"]) < 10
    assert trials(["--protocol", "fast", "--robustness-trials", "7"]) == 7


def test_search_options_follow_the_protocol_where_the_method_uses_them(tmp_path):
    paper = _settings(Generate(), ["--protocol", "paper"], tmp_path)
    fast = _settings(Generate(), [], tmp_path)
    assert paper.get("prior", "uniform") == "uniform" and fast["prior"]["kind"] == "grasp"
    allegro = _settings(Generate(), ["--robot", "kuka_allegro"], tmp_path)
    assert allegro["prior"]["kind"] == "object"  # no grasp: block in its YAML
    assert fast["params"]["fill"] == "fresh" and fast["params"]["success_sigma"] == 0.1
    # A CMA method keeps its own start and fills no batch: the fast protocol asks for neither.
    cma = _settings(Generate(), ["--method", "cma_me"], tmp_path)
    assert cma.get("prior", "uniform") == "uniform" and cma["params"]["fill"] == "elites"
    given = _settings(Generate(), ["--prior", "uniform", "--fill", "elites"], tmp_path)
    assert given.get("prior", "uniform") == "uniform" and given["params"]["fill"] == "elites"


def test_compare_configs_use_the_papers_fidelity():
    from pipeline.seeding.search_config import generate_config

    assert generate_config("kuka_wsg50", "power_drill", "me_scs", 100, 0).fidelity == FULL


def test_fidelity_rejects_unknown_names_and_nonsense():
    with pytest.raises(ValueError, match="fidelity must be one of"):
        fidelity("draft")
    with pytest.raises(ValueError, match="solver_iterations"):
        Fidelity("broken", solver_iterations=0)


@pytest.mark.parametrize("name", ["full", "fast"])
def test_a_world_simulates_at_its_fidelity_after_every_reset(name, ingested):
    from pipeline.sim.bullet import pb
    from pipeline.sim.robot_config import load_robot_config
    from pipeline.sim.scene import World

    wanted = fidelity(name).solver_iterations
    with World(load_robot_config("kuka_wsg50"), ingested("power_drill"),
               fidelity=fidelity(name)) as world:
        for _ in range(2):  # the rebuild of every reset keeps it
            params = pb.getPhysicsEngineParameters(physicsClientId=world.client)
            assert params["numSolverIterations"] == wanted
            world.reset()


def test_a_robot_yaml_overrides_the_fast_protocol_and_flags_override_both(tmp_path,
                                                                          monkeypatch):
    from pipeline.sim import robot_config

    real = robot_config.load_robot_config

    def screened(name):  # a robot whose YAML measured the 20-iteration screen to pay
        return replace(real(name), fast_protocol={"fidelity": "fast"})

    monkeypatch.setattr(robot_config, "load_robot_config", screened)
    wsg50 = _settings(Generate(), ["--robot", "kuka_wsg50"], tmp_path)
    assert wsg50["fidelity"] == fidelity("fast").to_dict()
    assert wsg50["prior"]["kind"] == "grasp"  # the rest of the fast protocol stays
    given = _settings(Generate(), ["--robot", "kuka_wsg50", "--fidelity", "outcome"], tmp_path)
    assert given["fidelity"] == fidelity("outcome").to_dict()
    paper = _settings(Difficulty(), ["--robot", "kuka_wsg50", "--protocol", "paper"], tmp_path)
    assert "fidelity" not in paper


def test_an_unknown_fast_protocol_setting_is_a_clear_error(monkeypatch):
    from pipeline.core.protocols import protocol_settings
    from pipeline.sim import robot_config
    from pipeline.util.errors import UserError

    real = robot_config.load_robot_config

    def with_typo(name):
        return replace(real(name), fast_protocol={"fidelty": "full"})

    monkeypatch.setattr(robot_config, "load_robot_config", with_typo)
    with pytest.raises(UserError, match="unknown fast_protocol setting.*fidelty"):
        protocol_settings("fast", "kuka_allegro")
