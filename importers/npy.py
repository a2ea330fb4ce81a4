"""NumPy .npy arrays: N x 3 (x, y, z) or N x 4 (x, y, z, radius) numbers."""

from __future__ import annotations

import numpy as np

from .pointset import PointSet, ReaderError

EXTENSIONS = (".npy",)


def read(path) -> PointSet:
    try:
        arr = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ReaderError(path, "file not found") from None
    except (ValueError, OSError, EOFError) as exc:
        raise ReaderError(path, f"not a readable .npy array ({exc})") from None
    if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiu":
        raise ReaderError(path, f"expected a numeric array, got dtype {getattr(arr, 'dtype', '?')}")
    if arr.ndim != 2 or arr.shape[1] not in (3, 4):
        raise ReaderError(path, f"expected an N x 3 or N x 4 array (x, y, z[, radius]), got shape {arr.shape}")
    arr = arr.astype(np.float64)
    radii = arr[:, 3] if arr.shape[1] == 4 else None
    return PointSet(arr[:, :3], radii=radii, metadata={"format": "npy"})
