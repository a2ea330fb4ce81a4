"""LAS and LAZ point clouds through laspy (+ lazrs for LAZ), read in chunks.

Coordinates come out scaled and offset in float64 (the file's original coordinates); RGB
(16-bit) becomes linear colour; intensity, classification, returns, GPS time and extra
bytes become attributes; the header's scales, offsets and CRS record names go to metadata."""

from __future__ import annotations

import numpy as np

from .pointset import PointSet, ReaderError, srgb_to_linear

EXTENSIONS = (".las", ".laz")
CHUNK = 2_000_000
SKIP = {"X", "Y", "Z", "red", "green", "blue"}


def rgb16_to_linear(rgb) -> np.ndarray:
    """LAS colour channels (uint16, sRGB-encoded) to linear RGBA float32 through a 65,536-entry
    table. The standard scales them to 0-65535, but many writers store 8-bit values in the
    16-bit fields; a file whose channels never exceed 255 is read as 8-bit."""
    bits8 = len(rgb) == 0 or int(rgb.max()) <= 255
    table = srgb_to_linear(np.arange(65536) / (255.0 if bits8 else 65535.0)).astype(np.float32)
    out = np.empty((len(rgb), 4), np.float32)
    out[:, :3] = table[rgb]
    out[:, 3] = 1.0
    return out


def read(path) -> PointSet:
    steps = read_steps(path)
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def read_steps(path):
    """Generator: yields the fraction read after every chunk, returns the PointSet (so a
    modal operator can show progress and stop between chunks)."""
    with open(path, "rb") as f:
        if f.read(4) != b"LASF":
            raise ReaderError(path, "not a LAS/LAZ file (no 'LASF' signature)")
    try:
        import laspy
    except ImportError:
        raise ReaderError(path, "reading LAS/LAZ needs the laspy package (bundled with the extension)") from None
    try:
        with laspy.open(str(path)) as reader:
            header = reader.header
            n = int(header.point_count)
            names = [d for d in header.point_format.dimension_names if d not in SKIP]
            has_rgb = all(c in header.point_format.dimension_names for c in ("red", "green", "blue"))
            pos = np.empty((n, 3), np.float64)
            rgb = np.empty((n, 3), np.uint16) if has_rgb else None
            attrs = {d: None for d in names}
            at = 0
            for chunk in reader.chunk_iterator(CHUNK):
                m = len(chunk)
                if at + m > n:
                    raise ReaderError(path, "more points than the header announces")
                pos[at : at + m, 0] = chunk.x
                pos[at : at + m, 1] = chunk.y
                pos[at : at + m, 2] = chunk.z
                if has_rgb:
                    for k, c in enumerate(("red", "green", "blue")):
                        rgb[at : at + m, k] = chunk[c]
                for d in names:
                    v = np.asarray(chunk[d])
                    if attrs[d] is None:
                        attrs[d] = np.empty((n,) + v.shape[1:], v.dtype)
                    attrs[d][at : at + m] = v
                at += m
                yield at / max(n, 1)
    except ReaderError:
        raise
    except Exception as exc:  # laspy raises its own errors for broken headers and data
        raise ReaderError(path, f"cannot be read as LAS/LAZ ({type(exc).__name__}: {exc})") from None
    if at < n:
        raise ReaderError(path, f"file is truncated: {n} points announced, {at} present")
    colors = None
    if has_rgb:
        colors = rgb16_to_linear(rgb)
    attrs = {k: v for k, v in attrs.items() if v is not None}
    meta = {
        "format": f"{'laz' if str(path).lower().endswith('.laz') else 'las'} {header.version}",
        "point_format": int(header.point_format.id),
        "scales": np.asarray(header.scales, np.float64).tolist(),
        "offsets": np.asarray(header.offsets, np.float64).tolist(),
        "vlrs": [getattr(v, "description", type(v).__name__) for v in header.vlrs],
    }
    return PointSet(pos, colors=colors, attributes=attrs, metadata=meta)
