"""LAS and LAZ point clouds through laspy (+ lazrs for LAZ), read in chunks.

Coordinates come out scaled and offset in float64 (the file's original coordinates); RGB
(16-bit) becomes linear colour; intensity, classification, returns, GPS time and extra
bytes become attributes; the header's scales, offsets and CRS record names go to metadata."""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import numpy as np

from .pointset import PointSet, ReaderError, expansion_limit, expansion_problem, in_user_words, srgb_to_linear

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
HEADER_14 = 375
VLR_HEADER = 54
EVLR_HEADER = 60
LASZIP_USER, LASZIP_RECORD = b"laszip encoded", 22204
VARIABLE_CHUNKS = 0xFFFFFFFF  # the chunk size of a LAZ whose chunk table holds each chunk's count
MAX_CHUNK = 1_000_000  # points; writers use 50,000 (LAStools) to a few hundred thousand


class Layout:
    """What the header says about the file, every count and size checked against its bytes."""

    point_count = record_length = data_start = data_end = chunk_size = 0
    compressed = False


def _damaged(path, what):
    return ReaderError(path, f"LAS header is damaged ({what})")


def check_header(path, f, size: int) -> Layout:
    """Every count and size laspy and lazrs will trust, checked against the file before they
    see it: the public header, every VLR and EVLR (a damaged count makes laspy build
    millions of empty records for minutes), the point count times the record length, and
    the LAZ chunk table (a damaged count makes lazrs ask for tens of GB and abort)."""
    f.seek(0)
    head = f.read(HEADER_14)
    if len(head) < HEADER_MIN:
        raise ReaderError(path, f"file is truncated inside the LAS header ({len(head)} of {HEADER_MIN} bytes)")
    minor = head[25]
    header_size, to_points, n_vlrs, fmt, record_length, legacy = struct.unpack_from("<HIIBHI", head, 94)
    if header_size < HEADER_MIN or to_points < header_size or to_points > size:
        raise _damaged(path, f"header size {header_size}, points at byte {to_points}, file {size:,} bytes")
    if n_vlrs * VLR_HEADER > to_points - header_size:
        raise ReaderError(
            path,
            f"LAS header announces {n_vlrs} variable-length records, but the "
            f"{to_points - header_size} bytes before the points hold at most "
            f"{(to_points - header_size) // VLR_HEADER}",
        )
    if record_length == 0:
        raise _damaged(path, "a point record length of 0 bytes")
    lay = Layout()
    lay.record_length, lay.data_start, lay.data_end = record_length, to_points, size
    lay.compressed = bool(fmt & 0xC0)
    lay.point_count = legacy
    laszip = None
    f.seek(header_size)
    vlrs = f.read(to_points - header_size)
    at = 0
    for k in range(n_vlrs):  # each record's length must fit before the points
        if at + VLR_HEADER > len(vlrs):
            raise _damaged(path, f"variable-length record {k + 1} of {n_vlrs} runs into the points")
        user, record, length = vlrs[at + 2 : at + 18].split(b"\0")[0], *struct.unpack_from("<HH", vlrs, at + 18)
        if at + VLR_HEADER + length > len(vlrs):
            raise _damaged(path, f"variable-length record {k + 1} of {n_vlrs} ({length} bytes) runs into the points")
        if user == LASZIP_USER and record == LASZIP_RECORD:
            laszip = vlrs[at + VLR_HEADER : at + VLR_HEADER + length]
        at += VLR_HEADER + length
    if minor >= 4:
        if header_size < HEADER_14 or len(head) < HEADER_14:
            raise _damaged(path, f"a LAS 1.{minor} header of {header_size} bytes, {HEADER_14} needed")
        evlr_start, n_evlrs, lay.point_count = struct.unpack_from("<QIQ", head, 235)
        if n_evlrs:
            _check_evlrs(path, f, size, evlr_start, n_evlrs, to_points)
            lay.data_end = evlr_start
    if lay.compressed:
        if laszip is None or len(laszip) < 16:
            raise ReaderError(path, "a LAZ file without its laszip record (or with a damaged one)")
        lay.chunk_size = struct.unpack_from("<I", laszip, 12)[0]
        if lay.chunk_size == 0:  # lazrs divides by it
            raise ReaderError(path, "the LAZ record is damaged (a chunk size of 0 points)")
        if lay.chunk_size != VARIABLE_CHUNKS and lay.chunk_size > max(lay.point_count, MAX_CHUNK):
            # lazrs allocates by the chunk size (2^31 points: a 2 GB allocation, then an abort)
            raise ReaderError(
                path, f"the LAZ record is damaged (chunks of {lay.chunk_size:,} points, for {lay.point_count:,} points)"
            )
        items = struct.unpack_from("<H", laszip, 32)[0] if len(laszip) >= 34 else 0
        sizes = [struct.unpack_from("<H", laszip, 34 + 6 * k + 2)[0] for k in range(items) if 40 + 6 * k <= len(laszip)]
        if not items or len(sizes) != items or 0 in sizes or sum(sizes) != record_length:
            raise ReaderError(
                path,
                f"the LAZ record is damaged ({items} items of {sum(sizes)} bytes for points of {record_length} bytes)",
            )
        _check_chunk_table(path, f, size, lay)
    return lay


def _check_evlrs(path, f, size, start, count, to_points):
    if start < to_points or start > size or count * EVLR_HEADER > size - start:
        raise ReaderError(
            path,
            f"LAS header announces {count:,} extended records from byte {start:,}, "
            f"which a file of {size:,} bytes cannot hold",
        )
    at = start
    for k in range(count):
        f.seek(at)
        rec = f.read(EVLR_HEADER)
        length = struct.unpack_from("<Q", rec, 20)[0] if len(rec) == EVLR_HEADER else None
        if length is None or at + EVLR_HEADER + length > size:
            raise ReaderError(path, f"file is truncated inside extended record {k + 1} of {count:,}")
        at += EVLR_HEADER + length


def _check_chunk_table(path, f, size, lay):
    """The chunk table lazrs reads (an offset at the start of the point data, or in the last
    8 bytes when the writer could not go back): its chunk count must fit the data before it,
    and every chunk holds at least one point."""
    start = lay.data_start
    f.seek(start)
    raw = f.read(8)
    if len(raw) < 8:
        raise ReaderError(path, "file is truncated before the LAZ point data")
    table = struct.unpack("<q", raw)[0]
    if table <= start:
        f.seek(size - 8)
        table = struct.unpack("<q", f.read(8))[0]
        if table <= start:
            return  # no chunk table: lazrs reads the chunks in order
    if table + 8 > size:
        raise ReaderError(
            path,
            f"the file ends before the data its header announces (truncated: the LAZ "
            f"chunk table is at byte {table:,}, the file has {size:,})",
        )
    f.seek(table)
    _version, chunks = struct.unpack("<II", f.read(8))
    room = table - (start + 8)
    if chunks > room or chunks > max(lay.point_count, 1):
        raise ReaderError(
            path,
            f"the LAZ chunk table announces {chunks:,} chunks, but the {room:,} bytes of "
            f"point data and {lay.point_count:,} points hold at most "
            f"{min(room, max(lay.point_count, 1)):,}",
        )
    lay.data_end = table


def check_counts(path, lay: Layout):
    """The points announced against the bytes that hold them: all of them in a LAS; for a
    LAZ, at most the decompression cap's expansion of its compressed data."""
    n, size = lay.point_count, lay.record_length
    room = max(lay.data_end - lay.data_start, 0)
    if not lay.compressed:
        if n * size > room:
            raise ReaderError(
                path,
                f"the file ends before the data its header announces (truncated: "
                f"{n:,} points announced, {room // size:,} present)",
            )
    elif n * size > expansion_limit(room):
        raise ReaderError(path, f"{n:,} points announced: " + expansion_problem(room, "the LAZ data"))


def precheck(path):
    """The checks before laspy and lazrs see the file, run in this process before a child is
    started for a LAZ read."""
    with open(path, "rb") as f:
        if f.read(4) != b"LASF":
            raise ReaderError(path, "not a LAS/LAZ file (no 'LASF' signature)")
        lay = check_header(path, f, Path(path).stat().st_size)
    check_counts(path, lay)
    return lay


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
    lay = precheck(path)
    logging.getLogger("laspy").setLevel(logging.ERROR)  # its warnings about a file would go to stderr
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
            if n != lay.point_count:
                raise ReaderError(path, f"LAS header point counts disagree ({n:,} and {lay.point_count:,})")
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
    except BaseException as exc:  # laspy's own errors; lazrs's Rust panics (a BaseException)
        if isinstance(exc, (KeyboardInterrupt, SystemExit, GeneratorExit)):
            raise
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
