"""LAS and LAZ point clouds through laspy (+ lazrs for LAZ), read in chunks.

Coordinates come out scaled and offset in float64 (the file's original coordinates); RGB
(16-bit) becomes linear colour; intensity, classification, returns, GPS time and extra
bytes become attributes; the header's scales, offsets and CRS record names go to metadata."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from .pointset import PointSet, ReaderError, in_user_words, srgb_to_linear

EXTENSIONS = (".las", ".laz")
CHUNK = 2_000_000
SKIP = {"X", "Y", "Z", "red", "green", "blue"}


class Columns:
    """Per-dimension arrays filled chunk by chunk: preallocated when the final count is
    known, else collected and joined once at the end."""

    def __init__(self, size):
        self.size, self.at, self.filled, self.parts, self.step = size, 0, {}, {}, 0

    def put(self, name, values):
        if self.size is None:
            self.parts.setdefault(name, []).append(values)
            return
        if name not in self.filled:
            self.filled[name] = np.empty((self.size,) + values.shape[1:], values.dtype)
        self.filled[name][self.at : self.at + len(values)] = values
        self.step = len(values)

    def advance(self):
        self.at += self.step
        self.step = 0

    def arrays(self) -> dict:
        if self.size is None:
            return {k: np.concatenate(v) if len(v) > 1 else v[0] for k, v in self.parts.items()}
        if self.at != self.size:
            raise ValueError(f"{self.at} points stored, {self.size} expected")
        return self.filled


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


HEADER_MIN = 227  # the LAS 1.0-1.2 public header; 1.3 and 1.4 are longer
VLR_HEADER = 54


def check_header(path, head: bytes, size: int):
    """The public header's sizes, checked before laspy sees the file: a damaged count of
    variable-length records (a single flipped byte) makes laspy build millions of empty
    records for minutes."""
    if len(head) < HEADER_MIN:
        raise ReaderError(path, f"file is truncated inside the LAS header ({len(head)} of {HEADER_MIN} bytes)")
    header_size, to_points, n_vlrs = struct.unpack_from("<HII", head, 94)
    if header_size < HEADER_MIN or to_points < header_size or to_points > size:
        raise ReaderError(path, f"LAS header is damaged (header size {header_size}, points at byte {to_points}, "
                                f"file {size} bytes)")  # fmt: skip
    if n_vlrs * VLR_HEADER > to_points - header_size:
        raise ReaderError(path, f"LAS header announces {n_vlrs} variable-length records, but the "
                                f"{to_points - header_size} bytes before the points hold at most "
                                f"{(to_points - header_size) // VLR_HEADER}")  # fmt: skip


def read(path) -> PointSet:
    steps = read_steps(path)
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def read_steps(path, every_nth=1, crop=None):
    """Generator: yields the fraction read after every chunk, returns the PointSet (so a
    modal operator can show progress and stop between chunks). ``every_nth`` and ``crop``
    (original coordinates) are applied chunk by chunk as the file is read, so memory follows
    the points kept, not the file; the PointSet's metadata says so ('thinned')."""
    with open(path, "rb") as f:
        head = f.read(HEADER_MIN)
    if head[:4] != b"LASF":
        raise ReaderError(path, "not a LAS/LAZ file (no 'LASF' signature)")
    check_header(path, head, Path(path).stat().st_size)
    try:
        import laspy
    except ImportError:
        raise ReaderError(path, "reading LAS/LAZ needs the laspy package (bundled with the extension)") from None
    every_nth = max(int(every_nth), 1)
    thinning = every_nth > 1 or crop is not None
    try:
        with laspy.open(str(path)) as reader:
            header = reader.header
            n = int(header.point_count)
            names = [d for d in header.point_format.dimension_names if d not in SKIP]
            has_rgb = all(c in header.point_format.dimension_names for c in ("red", "green", "blue"))
            # without a crop the number of points kept is known: fill preallocated arrays
            # (no second copy at the end); with one, collect the chunks' survivors
            cols = Columns(None if crop is not None else len(range(0, n, every_nth)))
            at = seen = 0  # points read; points inside the crop so far (the stride runs over them)
            for chunk in reader.chunk_iterator(CHUNK):
                m = len(chunk)
                if at + m > n:
                    raise ReaderError(path, "more points than the header announces")
                xyz = np.empty((m, 3), np.float64)
                xyz[:, 0], xyz[:, 1], xyz[:, 2] = chunk.x, chunk.y, chunk.z
                take = slice(None)
                if thinning:
                    inside = np.arange(m)
                    if crop is not None:
                        lo, hi = np.asarray(crop[0], float), np.asarray(crop[1], float)
                        inside = np.flatnonzero(np.all((xyz >= lo) & (xyz <= hi), axis=1))
                    take = inside[(-seen) % every_nth :: every_nth]
                    seen += len(inside)
                cols.put("pos", xyz[take])
                if has_rgb:
                    rgb = np.empty((m, 3), np.uint16)
                    for k, c in enumerate(("red", "green", "blue")):
                        rgb[:, k] = chunk[c]
                    cols.put("rgb", rgb[take])
                for d in names:
                    cols.put(d, np.asarray(chunk[d])[take])
                cols.advance()
                at += m
                yield at / max(n, 1)
    except ReaderError:
        raise
    except Exception as exc:  # laspy raises its own errors for broken headers and data
        raise ReaderError(
            path, in_user_words(exc) or f"cannot be read as LAS/LAZ ({type(exc).__name__}: {exc})"
        ) from None
    if at < n:
        raise ReaderError(path, f"file is truncated: {n} points announced, {at} present")
    joined = cols.arrays()
    pos = joined.pop("pos", np.zeros((0, 3)))
    colors = rgb16_to_linear(joined.pop("rgb")) if has_rgb and "rgb" in joined else None
    attrs = joined
    meta = {
        "format": f"{'laz' if str(path).lower().endswith('.laz') else 'las'} {header.version}",
        "point_format": int(header.point_format.id),
        "scales": np.asarray(header.scales, np.float64).tolist(),
        "offsets": np.asarray(header.offsets, np.float64).tolist(),
        "vlrs": [getattr(v, "description", type(v).__name__) for v in header.vlrs],
    }
    if thinning:
        meta["thinned"] = {"every_nth": every_nth, "crop": crop, "points_in_file": n}
    return PointSet(pos, colors=colors, attributes=attrs, metadata=meta)
