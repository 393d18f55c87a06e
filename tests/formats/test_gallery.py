"""The card's grasp gallery: stills at the lift from a fixed camera, an animation."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from pipeline.card.gallery import best_grasps, lift_step, write_gallery

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it


def test_lift_step_is_the_first_closed_and_lifted_step():
    z = np.array([0.1, 0.1, 0.11, 0.13, 0.2])
    pose = np.zeros((5, 7))
    pose[:, 2] = z
    closed = np.array([0, 0, 1, 1, 1.0])
    assert lift_step(pose, closed, rest_z=0.1) == 3
    assert lift_step(pose, np.zeros(5), rest_z=0.1) == 4  # never lifted: the last step


def test_gallery_shows_the_grasps(grasps_h5, world, tmp_path):
    assert best_grasps(grasps_h5, 1) == ["grasp_00000"]  # equal fitness: by name
    names = write_gallery(tmp_path, world, grasps_h5, best=2, animated=2, size=64, gif_size=48,
                          every=20)
    assert names == ["gallery.png", "gallery.gif"]
    still = np.asarray(Image.open(tmp_path / "gallery.png").convert("RGB"))
    assert still.shape == (64, 128, 3) and still.std() > 10  # two tiles, a real picture
    animation = Image.open(tmp_path / "gallery.gif")
    assert animation.n_frames > 5 and animation.size == (96, 48)
    assert write_gallery(tmp_path / "none", world, grasps_h5, among=[]) == []  # none exported
