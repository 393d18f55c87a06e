"""lerobot's own training entry point (``lerobot-train``) trains ACT and diffusion on our export."""

from __future__ import annotations

import pytest

from tests.formats.training import TINY, lerobot_train

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it


@pytest.mark.slow
@pytest.mark.parametrize("policy", sorted(TINY))
def test_lerobot_train_runs_on_the_export(policy, lerobot_root, tmp_path, lerobot_repo_id,
                                          request):
    # The train split only (episode 0 of the fixture's two).
    if policy == "act":
        log = request.getfixturevalue("act_training")[1]
    else:
        log = lerobot_train(policy, lerobot_root, lerobot_repo_id, tmp_path / "train",
                            save=False)
    assert "dataset.num_episodes=1" in log and "step:2 " in log and "End of training" in log
