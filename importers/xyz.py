"""XYZ and extended XYZ particle files (several frames; ``Properties=`` and ``Lattice=`` in
the comment line; species that are not chemical elements). A .xyz file that is a plain
numeric table (LIDaR exports) goes to the text reader instead.

Frames are indexed by byte offset when the file is opened and parsed one at a time, so a
long trajectory is never in memory at once."""

from __future__ import annotations

import re

import numpy as np

from . import text
from .elements import element_radius
from .pointset import PointSet, ReaderError, complete_frames, open_binary

EXTENSIONS = (".xyz", ".extxyz")
COMPRESSED = True  # also .gz, .bz2, .xz
DEFAULT_RADIUS = 0.5
KV = re.compile(r'(\w+)\s*=\s*("[^"]*"|\S+)')


def is_molecular(first_lines) -> bool:
    words = [ln.split() for ln in first_lines[:3]]
    return len(words) >= 3 and len(words[0]) == 1 and words[0][0].isdigit()


INDEX_BLOCK = 1 << 24


class TruncatedFrame(ReaderError):
    """The last frame is cut short; ``frames`` are the complete ones before it, which end at
    byte ``end``."""

    def __init__(self, path, problem, frames, end):
        super().__init__(path, problem)
        self.frames, self.end = frames, end


def index_frames(path):
    """[(offset of the count line, atom count)] for every frame, and the stream's length.
    The file is streamed in 16 MB blocks holding only that block's newline positions (found
    by NumPy), so indexing a long trajectory takes little memory and skips a frame's lines
    by index arithmetic, never line by line in Python."""
    frames = []
    with open_binary(path) as f:
        state = {"buf": b"", "base": 0, "nls": np.zeros(0, np.int64), "eof": False}
        at = k = 0  # start of the current line in buf; index in nls of the first newline >= at

        def refill(at, k):
            """Drop what is before ``at``, read a block; returns the shifted (at, k) or None."""
            more = b"" if state["eof"] else f.read(INDEX_BLOCK)
            if not more:
                state["eof"] = True
                return None
            state["buf"], state["base"] = state["buf"][at:] + more, state["base"] + at
            state["nls"] = np.flatnonzero(np.frombuffer(state["buf"], np.uint8) == 10)
            return 0, 0

        while True:
            while k >= len(state["nls"]) and (moved := refill(at, k)) is not None:
                at, k = moved
            buf, nls = state["buf"], state["nls"]
            if at >= len(buf):
                break
            end = int(nls[k]) if k < len(nls) else len(buf)
            line = buf[at:end].strip()
            start, at, k = state["base"] + at, end + 1, k + 1
            if not line:
                continue
            try:
                count = int(line)
            except ValueError:
                raise ReaderError(path, f"frame {len(frames) + 1}: expected an atom count, got {line[:40]!r}") from None
            if count < 0:
                raise ReaderError(path, f"frame {len(frames) + 1}: negative atom count {count}")
            frames.append((start, count))
            skip = count + 1  # the comment line and the atom lines
            while k + skip > len(state["nls"]):  # the frame goes on past this block
                skip -= len(state["nls"]) - k
                at, k = (int(state["nls"][-1]) + 1, len(state["nls"])) if len(state["nls"]) > k else (at, k)
                moved = refill(at, k)
                if moved is None:  # the end: complete only if just the last line lacks its newline
                    if skip == 1 and at < len(state["buf"]):
                        at, k, skip = len(state["buf"]), len(state["nls"]), 0
                        break
                    raise TruncatedFrame(
                        path, f"frame {len(frames)} is truncated ({count} atoms announced)", frames[:-1], start
                    )
                at, k = moved
            if skip:
                k += skip
                at = int(state["nls"][k - 1]) + 1
        total = state["base"] + len(state["buf"])
    if not frames:
        raise ReaderError(path, "file is empty")
    return frames, total


def parse_comment(comment: str) -> dict:
    return {k.lower(): v.strip('"') for k, v in KV.findall(comment)}


def parse_properties(spec: str):
    """'species:S:1:pos:R:3' -> [(name, kind, ncols)]."""
    parts = spec.split(":")
    if len(parts) % 3:
        raise ValueError(f"malformed Properties={spec}")
    props = [(parts[i], parts[i + 1].upper(), int(parts[i + 2])) for i in range(0, len(parts), 3)]
    if any(not 1 <= n <= 1024 for _, _, n in props):
        raise ValueError(f"a column count out of range in Properties={spec}")
    return props


def read_frame(path, data: bytes, offset: int, count: int, index: int) -> PointSet:
    lines = data[offset:].split(b"\n", count + 2)
    comment = lines[1].decode("utf-8", errors="replace").rstrip("\r")
    meta = parse_comment(comment)
    rows = [ln.decode("utf-8", errors="replace").split() for ln in lines[2 : 2 + count]]
    try:
        props = parse_properties(meta["properties"]) if "properties" in meta else [("species", "S", 1), ("pos", "R", 3)]
    except ValueError as exc:
        raise ReaderError(path, f"frame {index + 1}: {exc}") from None
    width = sum(p[2] for p in props)
    bad = next((i for i, r in enumerate(rows) if len(r) < width), None)
    if bad is not None:
        raise ReaderError(path, f"frame {index + 1}, atom {bad + 1}: {len(rows[bad])} columns, expected {width}")
    cols, at = {}, 0
    for name, kind, n in props:
        block = [r[at : at + n] for r in rows]
        at += n
        if kind == "S":
            cols[name] = np.array([b[0] if n == 1 else " ".join(b) for b in block], dtype=object)
        else:
            try:
                arr = np.array(block, dtype=np.float64 if kind == "R" else np.int64 if kind == "I" else object)
            except ValueError:
                raise ReaderError(
                    path, f"frame {index + 1}: column {name!r} holds something that is not a number"
                ) from None
            except OverflowError:  # an integer column's value past 64 bits
                raise ReaderError(
                    path, f"frame {index + 1}: column {name!r} holds an integer too large for 64 bits"
                ) from None
            if kind == "L":
                arr = np.isin(np.char.upper(arr.astype(str)), ["T", "TRUE", "1"])
            cols[name] = arr[:, 0] if n == 1 else arr
    if "pos" not in cols:
        raise ReaderError(path, f"frame {index + 1}: no pos column in Properties")
    species = cols.pop("species", None)
    radii = None
    attrs = {}
    if species is not None:
        names = sorted(set(species.tolist()))
        attrs["species"] = np.searchsorted(names, species).astype(np.int32)
        table = {s: element_radius(s) for s in names}
        radii = np.array([table[s] if table[s] is not None else DEFAULT_RADIUS for s in species], np.float32)
        meta["species_names"] = names
    if "radius" in cols:
        radii = cols.pop("radius")
    positions = cols.pop("pos")
    for name, v in cols.items():
        if v.dtype == object and v.ndim == 1:  # a string column (labels): category codes + names
            labels = sorted(set(v.tolist()))
            attrs[name] = np.searchsorted(labels, v.astype(str)).astype(np.int32)
            meta[f"{name}_names"] = labels
        elif v.dtype != object:
            attrs[name] = v
    if "lattice" in meta:  # nine numbers, space or comma separated (both are written)
        try:
            meta["lattice"] = np.array(re.split(r"[\s,]+", meta["lattice"].strip()), np.float64).reshape(3, 3)
        except ValueError:
            raise ReaderError(path, f"frame {index + 1}: Lattice= does not hold nine numbers") from None
    meta["format"] = "extxyz" if "properties" in meta or "lattice" in meta else "xyz"
    meta["comment"] = comment
    return PointSet(positions, radii=radii, attributes=attrs, metadata=meta)


def read(path) -> PointSet:
    with open_binary(path) as f:
        head = f.read(4096).decode("utf-8", errors="replace").replace("\r", "").split("\n")
    head = [ln for ln in head if ln.strip()]
    if not head:
        raise ReaderError(path, "file is empty")
    if not is_molecular(head):
        return text.read(path)
    cut = None
    try:
        frames, total = index_frames(path)  # offsets into the stream as it is (LF or CRLF)
    except TruncatedFrame as exc:
        if not exc.frames:
            raise
        frames, total = exc.frames, exc.end
        cut = f"frame {len(frames) + 1} of {len(frames) + 1} is incomplete ({exc.problem}) and was left out"
    ends = [off for off, _ in frames[1:]] + [total]

    def frame(i):
        with open_binary(path) as f:  # only this frame's bytes (a seek in compressed files)
            f.seek(frames[i][0])
            data = f.read(ends[i] - frames[i][0]).replace(b"\r\n", b"\n")
        return read_frame(path, data, 0, frames[i][1], i)

    first = frame(0)
    keep, note = complete_frames(path, len(frames), frame)
    del frames[keep:]
    note = cut or note
    if note:
        first.metadata["frames_note"] = note
    first.metadata["frames"] = len(frames)

    def load(i):
        if not 0 <= i < len(frames):
            raise IndexError(f"frame {i} of {len(frames)}")
        return frame(i)

    first.frame_count = len(frames)
    first.load_frame = load
    return first
