"""NumPy .npy arrays: N x 3 (x, y, z) or N x 4 (x, y, z, radius) numbers."""

from __future__ import annotations

import numpy as np

from .pointset import PointSet, ReaderError

EXTENSIONS = (".npy",)


def check_header(path):
    """The array header against the file: a shape the bytes after it cannot hold (or a
    negative one) is refused before NumPy allocates it."""
    import os

    fmt = np.lib.format
    with open(path, "rb") as f:
        head = f.read(12)
    if len(head) < 10 or head[:6] != b"\x93NUMPY":
        raise ReaderError(path, "not a readable .npy array (no '\\x93NUMPY' signature)")
    length = int.from_bytes(head[8:10] if head[6] == 1 else head[8:12], "little")
    if length > 10000:
        raise ReaderError(path, f"the .npy header is damaged (a header of {length:,} bytes announced)")
    try:
        with open(path, "rb") as f:
            version = fmt.read_magic(f)
            read_header = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            shape, _fortran, dtype = read_header(f, max_header_size=10000)
            start = f.tell()
    except Exception as exc:  # NumPy's header parser raises ValueError, SyntaxError, tokenize errors
        raise ReaderError(path, f"not a readable .npy array ({exc})") from None
    if any(int(d) < 0 for d in shape):
        raise ReaderError(path, f"the .npy header is damaged (shape {shape})")
    need = int(np.prod(shape, dtype=object)) * dtype.itemsize
    have = os.path.getsize(path) - start
    if need > have:
        raise ReaderError(
            path,
            f"the file ends before the data its header announces (truncated: shape {shape} "
            f"needs {need:,} bytes, {have:,} present)",
        )


def read(path) -> PointSet:
    check_header(path)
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
