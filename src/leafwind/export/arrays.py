"""Arrays to bytes: ``.npy``, ``.npz`` and ``.csv``, written atomically by one writer."""

from __future__ import annotations

import io
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from leafwind._io import write_bytes_atomic
from leafwind.errors import ExportError

__all__ = ["ARRAY_SUFFIXES", "array_bytes", "check_array_path", "npz_bytes", "save_array"]

ARRAY_SUFFIXES = (".npy", ".csv")


def check_array_path(path: str | os.PathLike[str], name: str = "output") -> Path:
    """``path`` if its suffix is one :func:`save_array` writes, else an ExportError."""
    p = Path(path)
    if p.suffix.lower() not in ARRAY_SUFFIXES:
        raise ExportError(
            f"{name} must end in {' or '.join(ARRAY_SUFFIXES)}, got {str(path)!r}"
        )
    if p.exists() and p.is_dir():
        raise ExportError(f"{name} is a directory, expected a file: {str(path)!r}")
    return p


def array_bytes(array: np.ndarray, suffix: str) -> bytes:
    """Serialise ``array`` as ``.npy`` (any shape) or ``.csv`` (1-D or 2-D, one row a line)."""
    suffix = suffix.lower()
    if suffix == ".npy":
        buf = io.BytesIO()
        np.save(buf, np.ascontiguousarray(array), allow_pickle=False)
        return buf.getvalue()
    if suffix == ".csv":
        arr = np.atleast_2d(np.asarray(array))
        if arr.ndim != 2:
            raise ExportError(f"csv output needs a 1-D or 2-D array, got shape {array.shape}")
        buf = io.StringIO()
        fmt = "%.9g" if arr.dtype == np.float32 else "%.17g"
        np.savetxt(buf, arr, delimiter=",", fmt=fmt)
        return buf.getvalue().encode()
    raise ExportError(f"array suffix must be one of {ARRAY_SUFFIXES}, got {suffix!r}")


def npz_bytes(arrays: Mapping[str, Any], *, compressed: bool = True) -> bytes:
    """Serialise named arrays as one ``.npz`` archive (no pickles)."""
    buf = io.BytesIO()
    clean = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in clean.items():
        if v.dtype == object:
            raise ExportError(f"npz entry {k!r} is not a numeric or string array")
    (np.savez_compressed if compressed else np.savez)(buf, **clean)
    return buf.getvalue()


def save_array(path: str | os.PathLike[str], array: np.ndarray) -> Path:
    """Write ``array`` to ``path`` (``.npy`` or ``.csv``, by suffix), atomically."""
    p = check_array_path(path)
    return write_bytes_atomic(p, array_bytes(array, p.suffix))
