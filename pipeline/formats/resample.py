"""An episode recorded at the control rate, sampled at another frame rate over the same seconds.

Sample ``i`` of a recording at ``source_fps`` Hz is the state at time ``i / source_fps``; frame
``k`` at ``fps`` Hz is time ``k / fps``. An episode of ``T`` control steps lasts ``T /
source_fps`` s and becomes ``round(T · fps / source_fps)`` frames (224 steps at 24 Hz, 9.33 s:
280 frames at 30 fps). Two rules, one per kind of signal:

* a *state* (a joint position) moves continuously between its samples: :func:`interpolated`
  takes the linear interpolation in time of the recorded samples (the ``T + 1`` observations,
  the one after the last action included, so no frame extrapolates);
* a *command* (a joint target, the gripper's open/close) is what the controller holds for a
  whole control step (ten physics steps at 240 Hz): :func:`held` gives, at each frame, the
  command in force at that instant (a zero-order hold). Interpolating commands would invent
  targets the robot never received, half-closed gripper commands among them; a camera image,
  which cannot be interpolated either, is held the same way (the latest one taken).
"""

from __future__ import annotations

import numpy as np


def frame_count(steps: int, source_fps: int, fps: int) -> int:
    """Frames at ``fps`` covering the ``steps`` samples' seconds at ``source_fps``."""
    return max(1, round(steps * fps / source_fps))


def source_positions(frames: int, source_fps: int, fps: int) -> np.ndarray:
    """Frame ``k``'s time in units of the source's samples: ``k · source_fps / fps``."""
    return np.arange(frames) * (source_fps / fps)


def interpolated(samples: np.ndarray, source_fps: int, fps: int, frames: int) -> np.ndarray:
    """``samples`` (sample ``i`` at ``i / source_fps`` s, one row each) linearly interpolated
    in time at ``frames`` frames of ``fps``; columns independently."""
    samples = np.asarray(samples, dtype=float)
    at = source_positions(frames, source_fps, fps)
    grid = np.arange(len(samples))
    flat = samples.reshape(len(samples), -1)
    out = np.stack([np.interp(at, grid, column) for column in flat.T], axis=1)
    return out.reshape(frames, *samples.shape[1:])


def held_indices(steps: int, source_fps: int, fps: int, frames: int) -> np.ndarray:
    """For each frame, the sample in force then (``⌊k · source_fps / fps⌋``, exact in
    integers), at most the last of ``steps``."""
    return np.minimum(np.arange(frames) * source_fps // fps, steps - 1)


def held(samples: np.ndarray, source_fps: int, fps: int, frames: int) -> np.ndarray:
    """``samples`` (sample ``i`` in force over ``[i, i + 1) / source_fps``) at ``frames``
    frames of ``fps``: a zero-order hold."""
    return np.asarray(samples)[held_indices(len(samples), source_fps, fps, frames)]
