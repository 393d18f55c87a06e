"""One source for every default: each flag's default is its frozen config's, so changing one
cannot silently leave the other behind; a flag added without a config default fails here."""

from __future__ import annotations

import argparse

import pytest

from pipeline.cli import build_parser
from pipeline.core.stage import Execution
from pipeline.objects.ingestion import IngestConfig
from pipeline.objects.mesh import DecompositionParams
from pipeline.qd.methods import MethodParams
from pipeline.seeding.search_config import GenerateConfig
from pipeline.stages.difficulty import DifficultyConfig
from pipeline.stages.export import ExportConfig
from pipeline.stages.replay import ReplayConfig
from pipeline.validation.poses import PoseOptions, PoseRegion
from pipeline.validation.validate import RobustnessOptions

#: flag dest → the config default it must equal
CONFIG_DEFAULTS = {
    "scale": IngestConfig.scale, "mass": IngestConfig.mass, "density": IngestConfig.density,
    "vhacd_resolution": IngestConfig.vhacd_resolution, "force_search": IngestConfig.force_search,
    "n_ed": DifficultyConfig.n_ed, "seed": GenerateConfig.seed,
    "method": GenerateConfig.method,
    "checkpoint_every": GenerateConfig.checkpoint_every, "extend": GenerateConfig.extend,
    "batch_size": MethodParams.batch_size, "initial_population": MethodParams.initial_population,
    "grasps": ReplayConfig.grasps, "image_size": RobustnessOptions.image_size,
    "poses": PoseOptions.count, "pose_seed": PoseOptions.seed,
    "valid_fraction": ExportConfig.valid_fraction, "clean_only": ExportConfig.clean_only,
    "executor": Execution.executor, "workers": Execution.workers,
    "scheduler": Execution.scheduler,
}
#: flags whose default is the protocol's or the robot's (None: decided per protocol and robot;
#: --budget: the robot YAML's default_budget, test_search_config) or a choice
#: that no config holds as such (a path, a camera list, the protocol's name)
NOT_CONFIG = {"help", "robot", "object", "run_dir", "force", "protocol", "fidelity", "prior",
              "budget",
              "closing", "ed_precision",
              "success_sigma", "fill", "approach_shares", "robustness_trials", "init_from",
              "cameras",
              "pose_region", "dataset_dir"}
STAGE_COMMANDS = ("ingest", "difficulty", "generate", "replay", "export", "dataset")


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in build_parser()._actions
                  if isinstance(a, argparse._SubParsersAction))
    return {name: action.choices[name] for name in STAGE_COMMANDS}


@pytest.mark.parametrize("command", STAGE_COMMANDS)
def test_every_flag_defaults_to_its_config_field(command):
    parser = _subparsers()[command]
    seen = {}
    for flag in parser._actions:
        if flag.dest in NOT_CONFIG:
            continue
        assert flag.dest in CONFIG_DEFAULTS, f"--{flag.dest} has no config default to follow"
        seen[flag.dest] = flag.default
    assert seen == {k: CONFIG_DEFAULTS[k] for k in seen}


def test_the_seeds_and_the_pose_region_agree_across_configs():
    assert DifficultyConfig.seed == GenerateConfig.seed
    region = _subparsers()["replay"].get_default("pose_region")
    assert PoseRegion.parse(region) == PoseOptions.region
    assert IngestConfig.vhacd_resolution == DecompositionParams.resolution
