"""HDF5 in the robomimic layout.

``data`` (attrs ``total``, ``env_args`` JSON), ``data/demo_<i>`` (attr ``num_samples``;
``actions``, ``rewards``, ``dones``, ``states``, ``obs/<key>``; genome, fitness, descriptor,
robustness as attributes) and the filter keys ``mask/train`` and ``mask/valid`` (demo names).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
from pathlib import Path

import h5py
import numpy as np

from pipeline.formats.episodes import Episode


def split(names: list[str], valid_fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """Deterministic train/valid split of demo names (seeded permutation)."""
    if not 0.0 <= valid_fraction < 1.0:
        raise ValueError(f"valid_fraction must be in [0, 1), got {valid_fraction}")
    order = np.random.default_rng(seed).permutation(len(names))
    n_valid = math.ceil(valid_fraction * len(names)) if len(names) > 1 else 0
    valid = sorted(names[i] for i in order[:n_valid])
    train = sorted(names[i] for i in order[n_valid:])
    return train, valid


def write_robomimic(path: Path, episodes: Iterable[Episode], env_args: dict, *,
                    valid_fraction: float = 0.1, seed: int = 0) -> int:
    """Write the episodes to ``path`` (atomically); returns the number of demos."""
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists; refusing to overwrite a dataset")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    names: list[str] = []
    total = 0
    try:
        with h5py.File(tmp, "w") as h5:
            data = h5.create_group("data")
            for i, episode in enumerate(episodes):
                name = f"demo_{i}"
                demo = data.create_group(name)
                demo.attrs["num_samples"] = len(episode)
                for key in ("actions", "rewards", "dones", "states"):
                    demo.create_dataset(key, data=getattr(episode, key), compression="gzip")
                for key, values in episode.obs.items():
                    demo.create_dataset(f"obs/{key}", data=values, compression="gzip")
                for key, value in episode.attrs.items():
                    demo.attrs[key] = np.nan if value is None else value
                demo.attrs["source_grasp"] = episode.name
                names.append(name)
                total += len(episode)
            data.attrs["total"] = total
            data.attrs["env_args"] = json.dumps(env_args)
            train, valid = split(names, valid_fraction, seed)
            h5.create_dataset("mask/train", data=np.array(train, dtype="S"))
            h5.create_dataset("mask/valid", data=np.array(valid, dtype="S"))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return len(names)
