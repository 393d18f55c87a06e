"""The card's grasp gallery: stills at the lift from a fixed camera, an animation."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from pipeline.card.gallery import lift_step, varied_grasps, write_gallery

pytestmark = pytest.mark.slow  # a real replay (session fixture) behind it


def test_lift_step_is_the_first_closed_and_lifted_step():
    z = np.array([0.1, 0.1, 0.11, 0.13, 0.2])
    pose = np.zeros((5, 7))
    pose[:, 2] = z
    closed = np.array([0, 0, 1, 1, 1.0])
    assert lift_step(pose, closed, rest_z=0.1) == 3
    assert lift_step(pose, np.zeros(5), rest_z=0.1) == 4  # never lifted: the last step


def test_the_gallery_shows_one_grasp_per_cell_spread_over_the_behaviour_space(tmp_path):
    import h5py

    path = tmp_path / "grasps.h5"
    # cell 1 holds the three fittest; cells 2 and 3 lie near it, cell 4 far away
    rows = [("a", 1, 0.9, [0, 0, 0]), ("b", 1, 0.8, [0, 0, 0.01]), ("c", 1, 0.7, [0, 0, 0.02]),
            ("d", 2, 0.6, [0.05, 0, 0]), ("e", 3, 0.5, [0.06, 0, 0]), ("f", 4, 0.4, [1, 1, 1])]
    with h5py.File(path, "w") as h5:
        for name, cell, fitness, descriptor in rows:
            group = h5.create_group(name)
            group.attrs.update(cell=cell, fitness=fitness, descriptor=descriptor)
    assert varied_grasps(path, 3) == ["a", "f", "e"]  # fittest, farthest, then the next farthest
    assert varied_grasps(path, 5) == ["a", "f", "e", "d", "b"]  # 4 cells, then the fittest left
    assert varied_grasps(path, 2, among=["b", "c", "d"]) == ["b", "d"]


def test_gallery_shows_the_grasps(grasps_h5, world, tmp_path):
    assert varied_grasps(grasps_h5, 1) == ["grasp_00000"]  # equal fitness: by name
    names = write_gallery(tmp_path, world, grasps_h5, best=2, animated=2, size=64, gif_size=48,
                          every=20)
    assert names == ["gallery.png", "gallery.gif"]
    still = np.asarray(Image.open(tmp_path / "gallery.png").convert("RGB"))
    assert still.shape == (64, 128, 3) and still.std() > 10  # two tiles, a real picture
    animation = Image.open(tmp_path / "gallery.gif")
    assert animation.n_frames > 5 and animation.size == (96, 48)
    assert write_gallery(tmp_path / "none", world, grasps_h5, among=[]) == []  # none exported
