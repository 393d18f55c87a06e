"""State files that carry data, never code: one ``.npz`` read with ``allow_pickle=False``.

A *state tree* is nested dicts (str keys) and lists of JSON values (str, int, float, bool,
None), numpy arrays and numpy scalars. ``pack`` writes it as a single npz archive: the tree as
UTF-8 JSON in the ``meta`` member (a uint8 array), every array (and numpy scalar, as a 0-d
array, so its dtype survives) in a member of its own that the JSON names. One file means a
crash can never leave the JSON of one checkpoint beside the arrays of another; the zip's CRCs
catch a damaged file. Python floats go through ``repr``, which round-trips exactly.

Random generators are stored as ``Generator.bit_generator.state`` (a JSON dict); only the
bit generators numpy uses by default are rebuilt.
"""

from __future__ import annotations

import io
import json
import zipfile
from typing import Any

import numpy as np

_ARRAY, _SCALAR = "__ndarray__", "__scalar__"
_BIT_GENERATORS = {"PCG64": np.random.PCG64}
_FIXED_DATE = (1980, 1, 1, 0, 0, 0)  #: the earliest a zip member can carry


class StateError(ValueError):
    """A state file or tree that cannot be read: truncated, damaged, or not ours."""


def pack(tree: dict, compress: bool = False) -> bytes:
    """The npz bytes of ``tree`` (see the module doc), deflated with ``compress``. The same
    tree gives the same bytes: members carry a fixed date, not the time they were written
    (``np.savez`` stamps the clock's), so files of a rerun compare equal.

    Raises:
        TypeError: a value that is not plain data (an object, a set, an object array).
    """
    arrays: dict[str, np.ndarray] = {}

    def encode(value: Any) -> Any:
        if isinstance(value, np.ndarray | np.generic):
            array = np.asarray(value)
            if array.dtype.hasobject:
                raise TypeError("object arrays are not plain data")
            key = f"a{len(arrays)}"
            arrays[key] = array
            return {_ARRAY if isinstance(value, np.ndarray) else _SCALAR: key}
        if isinstance(value, dict):
            if not all(isinstance(k, str) for k in value):
                raise TypeError("state dict keys must be str")
            return {k: encode(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [encode(v) for v in value]
        if value is None or isinstance(value, bool | int | float | str):
            return value
        raise TypeError(f"not plain data: {type(value).__name__}")

    meta = json.dumps(encode(tree)).encode("utf-8")
    buffer = io.BytesIO()
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(buffer, "w", method) as archive:
        for name, array in {"meta": np.frombuffer(meta, dtype=np.uint8), **arrays}.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_FIXED_DATE)
            info.compress_type = method
            with archive.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, array, allow_pickle=False)
    return buffer.getvalue()


def unpack(data: bytes) -> dict:
    """The state tree ``pack`` wrote.

    Raises:
        StateError: not an npz of ours, truncated, damaged, or holding pickled objects.
    """
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
        tree = json.loads(arrays.pop("meta").tobytes().decode("utf-8"))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeError) as exc:
        raise StateError(f"unreadable ({type(exc).__name__}: {exc})") from None

    def decode(value: Any) -> Any:
        if isinstance(value, dict):
            if len(value) == 1 and (_ARRAY in value or _SCALAR in value):
                key = value.get(_ARRAY, value.get(_SCALAR))
                if key not in arrays:
                    raise StateError(f"names a missing array {key!r}")
                return arrays[key] if _ARRAY in value else arrays[key][()]
            return {k: decode(v) for k, v in value.items()}
        if isinstance(value, list):
            return [decode(v) for v in value]
        return value

    if not isinstance(tree, dict):
        raise StateError("not a state tree")
    return decode(tree)


def rng_state(rng: np.random.Generator) -> dict:
    """``rng``'s full state as JSON data (``bit_generator.state``)."""
    return rng.bit_generator.state


def restore_rng(state: dict) -> np.random.Generator:
    """A generator in exactly the state ``rng_state`` recorded.

    Raises:
        StateError: an unknown bit generator or a malformed state.
    """
    try:
        bit_generator = _BIT_GENERATORS[state["bit_generator"]]()
        bit_generator.state = state
    except (KeyError, TypeError, ValueError) as exc:
        raise StateError(f"bad random generator state ({exc})") from None
    return np.random.Generator(bit_generator)


def array(value: Any, *, dtype: Any = None, shape: tuple | None = None,
          name: str = "array") -> np.ndarray:
    """``value`` checked to be an array (of ``dtype`` and ``shape``, where given; ``-1`` in
    ``shape`` is any length), for loaders of state trees.

    Raises:
        StateError: it is not.
    """
    if not isinstance(value, np.ndarray):
        raise StateError(f"{name}: expected an array, got {type(value).__name__}")
    if dtype is not None and value.dtype != np.dtype(dtype):
        raise StateError(f"{name}: expected dtype {np.dtype(dtype)}, got {value.dtype}")
    if shape is not None and (value.ndim != len(shape) or any(
            want not in (-1, got) for want, got in zip(shape, value.shape, strict=True))):
        raise StateError(f"{name}: expected shape {shape}, got {value.shape}")
    return value
