"""The value every reader returns, and the one error type every reader raises."""

from __future__ import annotations

import mmap
from pathlib import Path

import numpy as np


def srgb_to_linear(c) -> np.ndarray:
    """sRGB-encoded values in [0, 1] (clipped) to linear, the space Blender's colour
    attributes hold (IEC 61966-2-1)."""
    c = np.clip(np.asarray(c, np.float64), 0, 1)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


COMPRESSION = (".gz", ".bz2", ".xz")

# A compressed stream may expand to at most this many times its compressed size (or to the
# bytes a header's fields need, whichever is smaller, where a format has such fields): a
# decompression bomb of a few KB then fails in a fraction of a second instead of filling
# memory. POINTAO_MAX_EXPANSION overrides it (a number, or 0 for no limit): docs/security.md.
EXPANSION = 64
EXPANSION_FLOOR = 1 << 20  # a tiny file may always expand to 1 MB


def max_expansion() -> float:
    """The expansion factor in force: POINTAO_MAX_EXPANSION if set (0 = unlimited), else 64."""
    import os

    text = os.environ.get("POINTAO_MAX_EXPANSION", "").strip()
    if not text:
        return EXPANSION
    try:
        value = float(text)
    except ValueError:
        return EXPANSION
    return float("inf") if value <= 0 else value


def expansion_limit(compressed_bytes: int) -> float:
    """How many bytes ``compressed_bytes`` of compressed data may expand to."""
    return max(compressed_bytes * max_expansion(), EXPANSION_FLOOR)


def expansion_problem(compressed_bytes: int, what="it") -> str:
    factor = max_expansion()
    return (
        f"{what} expands to more than {factor:g} times its {compressed_bytes:,} compressed bytes "
        f"(a decompression bomb?); set POINTAO_MAX_EXPANSION to a larger factor, or 0, to read it anyway"
    )


class CappedStream:
    """A decompressing reader that stops with a ReaderError once more than its limit has come
    out (reads and forward seeks count), and reports damage in the stream as one."""

    def __init__(self, path, raw, compressed_bytes):
        self.path, self.raw, self.compressed = path, raw, compressed_bytes
        self.limit = expansion_limit(compressed_bytes)

    def _damage(self, exc):
        return ReaderError(self.path, f"cannot be decompressed ({exc})")

    def _check(self, pos):
        if pos > self.limit:
            raise ReaderError(self.path, expansion_problem(self.compressed))

    def read(self, n=-1):
        try:
            if n is None or n < 0:
                parts = []
                while block := self.raw.read(1 << 22):
                    parts.append(block)
                    self._check(self.raw.tell())
                return b"".join(parts)
            pos = self.raw.tell()
            data = self.raw.read(int(min(n, self.limit - pos + 1)))
            self._check(self.raw.tell())
            return data
        except ReaderError:
            raise
        except (OSError, EOFError, ValueError, MemoryError) as exc:
            raise self._damage(exc) from None
        except Exception as exc:  # zlib.error, lzma.LZMAError
            if type(exc).__module__ in ("zlib", "_lzma", "lzma", "_bz2", "bz2"):
                raise self._damage(exc) from None
            raise

    def seek(self, offset, whence=0):
        if whence == 0:
            self._check(offset)
            at = self.raw.tell()
            while at < offset:  # forward in steps, so a bad seek stops at the limit
                step = self.read(min(offset - at, 1 << 22))
                if not step:
                    break
                at += len(step)
            if at > offset:
                self.raw.seek(offset)
            return self.raw.tell()
        return self.raw.seek(offset, whence)

    def tell(self):
        return self.raw.tell()

    def close(self):
        self.raw.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_binary(path):
    """The file for reading bytes, decompressed on the fly when it ends in .gz, .bz2 or .xz
    (then through a CappedStream: bounded expansion, damage as ReaderError)."""
    name = str(path).lower()
    if name.endswith(".gz"):
        import gzip as module
    elif name.endswith(".bz2"):
        import bz2 as module
    elif name.endswith(".xz"):
        import lzma as module
    else:
        return open(path, "rb")
    import os

    return CappedStream(path, module.open(path, "rb"), os.path.getsize(path))


def read_bytes(path) -> bytes:
    """All of a file's bytes, decompressed (see ``open_binary``); a broken compressed stream
    or one that expands past the limit is a ReaderError."""
    with open_binary(path) as f:
        return f.read()


def read_mapped(path, parse):
    """``parse(path, data)`` on the file memory-mapped (read-only): records are read from the
    page cache, not copied whole into memory. ``parse`` must copy out all it keeps; the map is
    closed when it returns (or, if an exception's traceback still holds a view, when that is
    collected)."""
    with open(path, "rb") as f:
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    try:
        return parse(path, mm)
    finally:
        try:
            mm.close()
        except BufferError:
            pass


_PAIR_TABLES: dict = {}


def srgb8_tables() -> dict:
    """sRGB byte -> linear float32 tables: 'one' (256 entries), and two channels per lookup:
    'pair' (index (c0 << 8) | c1 gives the two floats as one uint64), 'opaque' (a channel,
    then 1.0) and 'lin_alpha' (a channel, then a linear alpha)."""
    if not _PAIR_TABLES:
        one = srgb_to_linear(np.arange(256) / 255.0).astype(np.float32)
        pair = np.empty((256, 256, 2), np.float32)
        pair[..., 0], pair[..., 1] = one[:, None], one[None, :]
        lin_alpha = np.empty((256, 256, 2), np.float32)  # (sRGB channel, linear alpha)
        lin_alpha[..., 0], lin_alpha[..., 1] = one[:, None], (np.arange(256) / 255.0).astype(np.float32)[None, :]
        opaque = np.empty((256, 2), np.float32)
        opaque[:, 0], opaque[:, 1] = one, 1.0
        _PAIR_TABLES.update(
            one=one,
            pair=pair.reshape(-1, 2).view(np.uint64).ravel(),
            lin_alpha=lin_alpha.reshape(-1, 2).view(np.uint64).ravel(),
            opaque=opaque.view(np.uint64).ravel(),
        )
    return _PAIR_TABLES


def rgb8_to_linear(r, g, b, a=None) -> np.ndarray:
    """8-bit sRGB channels (and optional 8-bit alpha) to linear RGBA float32 (N, 4), two
    channels per table lookup (the costly part of importing coloured clouds)."""
    t = srgb8_tables()
    n = len(r)
    out = np.empty((n, 4), np.float32)
    packed = out.view(np.uint64)  # (N, 2): (r, g) and (b, a) as one 8-byte value each
    index = np.asarray(r).astype(np.uint16) << 8
    index |= np.asarray(g, np.uint8)
    packed[:, 0] = t["pair"][index]
    if a is None:
        packed[:, 1] = t["opaque"][np.asarray(b, np.uint8)]
    else:
        index = np.asarray(b).astype(np.uint16) << 8
        index |= np.asarray(a, np.uint8)
        packed[:, 1] = t["lin_alpha"][index]
    return out


_CUT_SHORT = (
    "buffer size must be a multiple",
    "failed to fill whole buffer",
    "unexpected end",
    "UnexpectedEof",
    "unexpected eof",
    "truncated",
)


def in_user_words(exc) -> str | None:
    """What a library's exception means for the user's file, when we recognise it (a file
    cut short, a file that may not be read), else None."""
    if isinstance(exc, PermissionError):
        return "permission denied: the file cannot be opened for reading"
    text = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, EOFError) or any(w in text for w in _CUT_SHORT):
        return "the file ends before the data its header announces (cut short while copying or writing?)"
    return None


def complete_frames(path, count, load_last):
    """(frames to keep, note): a time series whose last frame cannot be read (a file cut
    while it was written) keeps the frames before it, and the note says why. Checked when the
    file is opened, so the frame count the import reports is the one that plays."""
    if count < 2:
        return count, None
    try:
        load_last(count - 1)
    except ReaderError as exc:
        return count - 1, f"frame {count} of {count} is incomplete ({exc.problem}) and was left out"
    return count, None


class ReaderError(ValueError):
    """A file could not be read; the message names the file and the problem."""

    def __init__(self, path, problem: str):
        self.path = str(path)
        problem = " ".join(str(problem).split())  # one line: a library's message may hold several
        self.problem = problem if len(problem) <= 400 else problem[:397] + "..."
        super().__init__(f"{Path(path).name}: {problem}")


class PointSet:
    """What every reader returns: points in the file's original coordinates.

    ``positions`` is (N, 3) float64. A reader whose file stores float32 coordinates may hand
    them over as float32: they are kept as they are (``stored_positions``) and widened to
    float64 the first time ``positions`` is asked for, with exactly the same values. The
    importer works from ``stored_positions`` and so never pays for the float64 copy."""

    def __init__(
        self, positions, radii=None, colors=None, attributes=None, metadata=None, frame_count=1, load_frame=None
    ):
        p = np.asarray(positions)
        if p.dtype != np.float32:
            p = np.asarray(p, np.float64)
        self._stored = p.reshape(-1, 3)
        self._wide = self._stored if p.dtype == np.float64 else None
        self._column_bounds = None
        n = len(self._stored)
        self.radii = None if radii is None else np.asarray(radii, np.float32).reshape(n)
        self.colors = None if colors is None else np.asarray(colors, np.float32).reshape(n, 4)
        self.attributes = {} if attributes is None else attributes  # name -> (N,) or (N, k) arrays
        self.metadata = {} if metadata is None else metadata
        self.frame_count = frame_count
        # load_frame(i) -> PointSet of frame i, read from disk when asked (time series)
        self.load_frame = load_frame

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) float64, original coordinates."""
        if self._wide is None:
            self._wide = self._stored.astype(np.float64)
        return self._wide

    @property
    def stored_positions(self) -> np.ndarray:
        """The positions as the reader holds them: float64, or float32 where the file stores
        float32 (the same values as ``positions``)."""
        return self._stored

    @property
    def count(self) -> int:
        return len(self._stored)

    def __repr__(self):
        return f"PointSet({self.count} points, frames={self.frame_count}, metadata={self.metadata!r})"

    def column_bounds(self):
        """(lo, hi) per column of the stored positions, NaN for a column holding NaN
        (computed once: the importer asks for it twice)."""
        if self._column_bounds is None:
            self._column_bounds = column_bounds(self._stored)
        return self._column_bounds

    def bounds(self) -> np.ndarray:
        """[[xmin, ymin, zmin], [xmax, ymax, zmax]] over finite points."""
        lo, hi = self.column_bounds()
        if np.isfinite(lo).all() and np.isfinite(hi).all():
            return np.array([lo, hi], np.float64)
        p = self._stored[np.all(np.isfinite(self._stored), axis=1)]
        if len(p) == 0:
            return np.zeros((2, 3))
        return np.array([p.min(0), p.max(0)], np.float64)


def column_bounds(a, columns=3):
    """Per-column minimum and maximum of the first ``columns`` columns of an (N, k) array
    (positions, or positions + radius). NaN anywhere in a column makes that column's bounds
    NaN and an infinity shows up as one, so finite bounds also prove every value finite. A
    C-contiguous array is reduced as rows of 1,024 points (1,024 k values wide, which NumPy
    vectorises; a strided column reduction it does not, and an axis-0 min of (N, 4) points is
    about 8x slower still)."""
    a = np.asarray(a)
    n, width = len(a), a.shape[1]
    if n == 0:
        return np.full(columns, np.nan), np.full(columns, np.nan)
    k = n // 1024 * 1024 if a.flags.c_contiguous else 0
    out = []
    for op in (np.minimum, np.maximum):
        parts = (
            [op.reduce(a[:, i], axis=0) for i in range(columns)]
            if k == 0
            else op.reduce(op.reduce(a[:k].reshape(-1, 1024 * width), axis=0).reshape(1024, width), axis=0)[:columns]
        )
        if 0 < k < n:
            parts = op(parts, op.reduce(a[k:, :columns], axis=0))
        out.append(np.asarray(parts, np.float64))
    return out[0], out[1]
