"""The grasp evaluation on real physics: grasps lift, misses give no descriptor, knocks fail."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim.evaluation import evaluate
from pipeline.sim.robot_config import load_robot_config
from pipeline.sim.scene import World
from tests.sim.grasps import GRASPS, KNOCKS_OVER_DRILL, NEVER_TOUCHES

pytestmark = pytest.mark.slow  # real physics end to end


def _world(robot: str, obj: str, ingested) -> World:
    return World(load_robot_config(robot), ingested(obj, robot))


@pytest.mark.parametrize("robot, obj", sorted(GRASPS))
def test_committed_genome_grasps_and_lifts(robot, obj, ingested):
    with _world(robot, obj, ingested) as world:
        result = evaluate(world, np.array(GRASPS[(robot, obj)]), record=True)
        rest_z = world.object_rest_position[2]
    assert result.valid and result.success, result.to_dict()
    assert 0.0 < result.fitness <= 1.0
    assert result.descriptor is not None and result.touch_step is not None
    lo, hi = world.robot_config.workspace.low - 0.3, world.robot_config.workspace.high + 0.3
    assert np.all(result.descriptor > lo) and np.all(result.descriptor < hi)
    trajectory = result.trajectory
    final_z = trajectory["object_pose"][-1, 2]
    assert final_z > rest_z + 0.02  # lifted, not just tipped (a tipped mug rises ~1 cm)
    assert trajectory["gripper_closed"][-1] == 1.0 and trajectory["n_contacts"][-1] > 0


def test_genome_that_never_touches(ingested):
    with _world("kuka_wsg50", "power_drill", ingested) as world:
        result = evaluate(world, np.array(NEVER_TOUCHES))
    assert result.descriptor is None and not result.touched
    assert result.fitness == 0.0 and not result.success and result.valid
    assert result.touch_step is None and result.energy > 0


def test_knocking_the_object_over_is_a_failure(ingested):
    with _world("kuka_wsg50", "power_drill", ingested) as world:
        result = evaluate(world, np.array(KNOCKS_OVER_DRILL), record=True)
    assert result.touched and not result.success and result.fitness == 0.0
    _, _, _, *quat = result.trajectory["object_pose"][-1]
    up = np.array([2 * (quat[0] * quat[2] + quat[3] * quat[1]),
                   2 * (quat[1] * quat[2] - quat[3] * quat[0]),
                   1 - 2 * (quat[0] ** 2 + quat[1] ** 2)])
    assert np.degrees(np.arccos(np.clip(up[2], -1, 1))) > 45  # the drill lies on its side


def test_genes_are_clipped(ingested):
    genome = np.array(GRASPS[("kuka_wsg50", "power_drill")])
    inflated = genome.copy()
    inflated[2] = 5.0  # far outside [-1, 1]: must behave exactly as 1.0
    clipped = inflated.copy()
    clipped[2] = 1.0
    with _world("kuka_wsg50", "power_drill", ingested) as world:
        assert evaluate(world, inflated).to_dict() == evaluate(world, clipped).to_dict()


def test_piecewise_schedule_is_a_different_controller(ingested):
    genome = np.array(GRASPS[("kuka_wsg50", "power_drill")])
    with _world("kuka_wsg50", "power_drill", ingested) as world:
        piecewise = evaluate(world, genome, schedule="piecewise", record=True)
        smooth = evaluate(world, genome, record=True)
    assert piecewise.sim_steps > 0
    steps = min(len(piecewise.trajectory["arm_targets"]), len(smooth.trajectory["arm_targets"]))
    assert not np.allclose(piecewise.trajectory["arm_targets"][:steps],
                           smooth.trajectory["arm_targets"][:steps])


def test_wrong_genome_size_is_refused(ingested):
    with _world("kuka_allegro", "mug", ingested) as world, pytest.raises(ValueError,
                                                                         match="shape"):
        evaluate(world, np.zeros(18))


def test_user_mesh_from_a_file_is_ingested_and_grasped(tmp_path):
    from pipeline.objects.assets import asset_from_manifest, ingest_object
    from tests import meshes
    from tests.sim.grasps import USER_BOX_WSG50

    cfg = load_robot_config("kuka_wsg50")
    manifest = ingest_object(str(meshes.box(tmp_path)), robot=cfg, log=lambda *a: None)
    assert manifest["source"]["origin"] == "file"
    with World(cfg, asset_from_manifest(manifest)) as world:
        result = evaluate(world, np.array(USER_BOX_WSG50))
    assert result.success and result.fitness > 0, result.to_dict()
