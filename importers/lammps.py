"""LAMMPS text dumps (``dump atom`` / ``dump custom``): several timesteps, coordinates as
x, xu, xs or xsu (image flags ix iy iz applied to wrapped ones), orthogonal and triclinic boxes
with the right origin, atoms sorted by id, the atom count may change between frames, extra
and string columns, plain, .gz, .bz2 or .xz, LF or CRLF.

Opening indexes the timesteps by byte offset; each frame is parsed when asked for."""

from __future__ import annotations

import io

import numpy as np

from .elements import element_radius
from .pointset import PointSet, ReaderError, complete_frames, open_binary

EXTENSIONS = (".lammpstrj", ".dump", ".lammps")
COMPRESSED = True  # also .gz, .bz2, .xz
COORDS = (
    ("x", "y", "z", "wrapped"),
    ("xu", "yu", "zu", "unwrapped"),
    ("xs", "ys", "zs", "scaled"),
    ("xsu", "ysu", "zsu", "scaled unwrapped"),
)
DEFAULT_RADIUS = 0.5


TIMESTEP = b"ITEM: TIMESTEP"
INDEX_BLOCK = 1 << 24


def index_frames(path):
    """Byte offsets (in the decompressed stream) of every 'ITEM: TIMESTEP' line, found by
    searching 16 MB blocks (several GB/s; a long trajectory is indexed in seconds)."""
    offsets, start, tail = [], 0, b""
    try:
        with open_binary(path) as f:
            while block := f.read(INDEX_BLOCK):
                buf = tail + block  # the previous block's last bytes: a marker split by the boundary
                at = start - len(tail)  # stream offset of buf[0]
                i = buf.find(TIMESTEP)
                while i >= 0:
                    line_start = buf[i - 1 : i] == b"\n" if i else at == 0
                    if line_start and (not offsets or at + i > offsets[-1]):
                        offsets.append(at + i)
                    i = buf.find(TIMESTEP, i + 1)
                tail = buf[-(len(TIMESTEP) + 1) :]
                start += len(block)
    except (OSError, EOFError) as exc:
        raise ReaderError(path, f"cannot be read ({exc})") from None
    if not offsets:
        raise ReaderError(path, "not a LAMMPS dump (no 'ITEM: TIMESTEP')")
    return offsets


def _box(path, header: str, lines):
    words = header.split()[3:]
    tilt = len(words) >= 3 and words[:3] == ["xy", "xz", "yz"]
    try:
        vals = [[float(v) for v in ln.split()] for ln in lines]
    except ValueError:
        raise ReaderError(path, "box bounds are not numbers") from None
    if len(vals) != 3 or any(len(v) < (3 if tilt else 2) for v in vals):
        raise ReaderError(path, "box bounds need three lines of 'lo hi' (and a tilt factor)")
    if not tilt:
        lo = np.array([v[0] for v in vals])
        h = np.diag([v[1] - v[0] for v in vals])
        return lo, h, False
    (xlb, xhb, xy), (ylb, yhb, xz), (zlo, zhi, yz) = (v[:3] for v in vals)
    # the dump holds the bounding box of the tilted cell: take the tilt back out
    xlo = xlb - min(0.0, xy, xz, xy + xz)
    xhi = xhb - max(0.0, xy, xz, xy + xz)
    ylo = ylb - min(0.0, yz)
    yhi = yhb - max(0.0, yz)
    h = np.array([[xhi - xlo, xy, xz], [0.0, yhi - ylo, yz], [0.0, 0.0, zhi - zlo]])
    return np.array([xlo, ylo, zlo]), h, True


def _numeric_table(rows: list[bytes], n: int, names) -> dict | None:
    """All-numeric atom rows parsed in one go by NumPy's C text parser (several times faster
    than splitting rows in Python); None when the rows are not n complete numeric rows."""
    if len(rows) != n or not names:
        return None
    try:
        table = np.loadtxt(io.BytesIO(b"".join(rows)), dtype=np.float64, ndmin=2, comments=None)
    except ValueError:  # a string column or a ragged row
        return None
    if table.shape != (n, len(names)):
        return None
    return {name: table[:, k].copy() for k, name in enumerate(names)}


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_frame(path, offset: int, index: int, end: int | None = None) -> PointSet:
    """Timestep block ``index``, from byte ``offset`` to ``end`` (the next block; None for the
    last, which the frame index guarantees holds no other) of the decompressed stream."""
    with open_binary(path) as f:
        f.seek(offset)
        lines = (f.read(end - offset) if end is not None else f.read()).split(b"\n")
    lines = [ln + b"\n" for ln in lines[:-1]] + ([lines[-1]] if lines[-1] else [])
    head = next((k for k, ln in enumerate(lines) if ln.startswith(b"ITEM: ATOMS")), len(lines) - 1) + 1
    text = [ln.decode("utf-8", errors="replace").rstrip("\r\n") for ln in lines[:head]]
    where = f"timestep block {index + 1}"
    try:
        i_step = next(i for i, t in enumerate(text) if t.startswith("ITEM: TIMESTEP"))
        step = int(text[i_step + 1].split()[0])
        i_n = next(i for i, t in enumerate(text) if t.startswith("ITEM: NUMBER OF ATOMS"))
        n = int(text[i_n + 1].split()[0])
        i_box = next(i for i, t in enumerate(text) if t.startswith("ITEM: BOX BOUNDS"))
        i_atoms = next(i for i, t in enumerate(text) if t.startswith("ITEM: ATOMS"))
    except (StopIteration, IndexError, ValueError):
        raise ReaderError(path, f"{where}: missing or malformed ITEM sections") from None
    if n < 0:
        raise ReaderError(path, f"{where}: NUMBER OF ATOMS is {n}")
    origin, h, triclinic = _box(path, text[i_box], text[i_box + 1 : i_box + 4])
    names = text[i_atoms].split()[2:]
    kind = next((c for c in COORDS if all(a in names for a in c[:3])), None)
    if kind is None:
        raise ReaderError(path, f"{where}: no coordinate columns (x y z, xu yu zu, xs ys zs or xsu ysu zsu) in {names}")
    cols = _numeric_table(lines[i_atoms + 1 : i_atoms + 1 + n], n, names)
    if cols is None:  # string columns, or something wrong: row by row, to say what
        rows = [t.decode("utf-8", errors="replace").split() for t in lines[i_atoms + 1 : i_atoms + 1 + n] if t.strip()]
        if len(rows) < n:
            raise ReaderError(path, f"{where}: {n} atoms announced, {len(rows)} present (truncated?)")
        bad = next((k for k, r in enumerate(rows) if len(r) != len(names)), None)
        if bad is not None:
            raise ReaderError(path, f"{where}, atom row {bad + 1}: {len(rows[bad])} columns, header names {len(names)}")
        table = np.array(rows, dtype=object).reshape(n, len(names))
        cols = {}
        for k, name in enumerate(names):
            try:
                cols[name] = table[:, k].astype(np.float64)
            except ValueError:
                cols[name] = table[:, k].astype(str)  # a string column (element names, labels)
    numeric = (*kind[:3], "id", "type", "mol", "ix", "iy", "iz", "radius", "diameter")
    bad = next((a for a in numeric if a in cols and cols[a].dtype.kind == "U"), None)
    if bad is not None:
        row = next(i for i, v in enumerate(cols[bad]) if not _is_number(v))
        raise ReaderError(path, f"{where}, atom row {row + 1}: column {bad!r} holds {cols[bad][row]!r}, not a number")
    r = np.column_stack([cols.pop(a) for a in kind[:3]])
    if kind[3].startswith("scaled"):
        r = origin + r @ h.T
    if kind[3] in ("wrapped", "scaled") and all(a in cols for a in ("ix", "iy", "iz")):
        images = np.column_stack([cols[a] for a in ("ix", "iy", "iz")])
        r = r + images @ h.T  # unwrap with the image flags
    order = np.argsort(cols["id"], kind="stable") if "id" in cols else np.arange(n)
    r = r[order]
    attrs, meta = (
        {},
        {
            "format": "lammps dump",
            "timestep": step,
            "triclinic": triclinic,
            "box_origin": origin,
            "box_matrix": h,
            "coordinates": kind[3],
        },
    )
    for name, v in cols.items():
        v = v[order]
        if v.dtype.kind == "U":
            labels = sorted(set(v.tolist()))
            attrs[name] = np.searchsorted(labels, v).astype(np.int32)
            meta[f"{name}_names"] = labels
        else:
            attrs[name] = v.astype(np.int64) if name in ("id", "type", "mol", "ix", "iy", "iz") else v
    radii = None
    for key in ("radius", "diameter"):
        if key in attrs:
            radii = attrs.pop(key) * (0.5 if key == "diameter" else 1.0)
    named = next((k for k in ("element", "species") if f"{k}_names" in meta), None)
    if radii is None and named:  # dump_modify element ...: van der Waals radii by element
        table = np.array([element_radius(e) or DEFAULT_RADIUS for e in meta[f"{named}_names"]], np.float32)
        radii = table[attrs[named]]
    return PointSet(r, radii=radii, attributes=attrs, metadata=meta)


def read(path) -> PointSet:
    offsets = index_frames(path)
    ends = offsets[1:] + [None]
    first = read_frame(path, offsets[0], 0, ends[0])
    keep, note = complete_frames(path, len(offsets), lambda i: read_frame(path, offsets[i], i, ends[i]))
    del offsets[keep:]
    if note:
        first.metadata["frames_note"] = note
    first.metadata["frames"] = len(offsets)
    first.frame_count = len(offsets)

    def load(i):
        if not 0 <= i < len(offsets):
            raise IndexError(f"frame {i} of {len(offsets)}")
        return read_frame(path, offsets[i], i, ends[i])

    first.load_frame = load
    return first
