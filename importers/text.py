"""Plain-text point tables: XYZ, PTS, TXT, CSV. The delimiter is sniffed (comma, semicolon,
tab or white space), a header row of names is detected, and a PTS count line is skipped.
Columns named x/y/z (or the first three), r/g/b or red/green/blue (0-255 or 0-1), radius,
intensity and anything else become attributes."""

from __future__ import annotations

import csv
import io
import re

import numpy as np

from .pointset import PointSet, ReaderError, read_bytes, srgb_to_linear

EXTENSIONS = (".pts", ".txt", ".csv")  # .xyz: see xyz.py, which hands numeric tables here
COMPRESSED = True  # also .gz, .bz2, .xz
NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf)$", re.IGNORECASE)


def _open_text(path):
    raw = read_bytes(path)
    if b"\x00" in raw[:4096]:
        raise ReaderError(path, "binary data in a text point file")
    return raw.decode("utf-8", errors="replace")


def sniff(lines):
    """The delimiter every one of the first rows holds: comma, semicolon, tab; else None
    (runs of white space)."""
    for d in (",", ";", "\t"):
        if all(d in ln for ln in lines[:10]):
            return d
    return None


def split(line, delim):
    return next(csv.reader(io.StringIO(line), delimiter=delim)) if delim else line.split()


def read(path) -> PointSet:
    text = _open_text(path)
    lines = [ln for ln in text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
             if ln.strip() and not ln.lstrip().startswith(("#", "//"))]  # fmt: skip
    if not lines:
        raise ReaderError(path, "file is empty")
    delim = sniff(lines)
    first = [c.strip() for c in split(lines[0], delim)]
    if len(first) == 1 and NUMBER.match(first[0]) and len(lines) > 1:  # PTS: a count line
        lines = lines[1:]
        first = [c.strip() for c in split(lines[0], delim)]
    header = None
    if not all(NUMBER.match(c) for c in first):
        header = [c.strip().strip('"').lower() for c in first]
        lines = lines[1:]
    if not lines:
        raise ReaderError(path, "no data rows")
    rows = [split(ln, delim) for ln in lines]
    width = len(header) if header else len(rows[0])
    bad = next((i for i, r in enumerate(rows) if len(r) != width), None)
    if bad is not None:
        raise ReaderError(path, f"row {bad + 1 + (header is not None)} has {len(rows[bad])} columns, expected {width}")
    try:
        table = np.array(rows, dtype=np.float64)
    except ValueError:
        raise ReaderError(path, "a data row holds something that is not a number") from None
    if table.shape[1] < 3:
        raise ReaderError(path, f"need at least 3 columns (x, y, z), found {table.shape[1]}")
    names = header or (["x", "y", "z", "intensity", "r", "g", "b"][: table.shape[1]] if table.shape[1] in (4, 7)
                       else ["x", "y", "z", "r", "g", "b"][: table.shape[1]] if table.shape[1] == 6
                       else ["x", "y", "z"] + [f"col{i}" for i in range(3, table.shape[1])])  # fmt: skip
    cols = {n: table[:, i] for i, n in enumerate(names)}
    try:
        xyz = [cols[n] for n in ("x", "y", "z")]
    except KeyError:
        if header:
            raise ReaderError(path, f"no x, y, z columns among {', '.join(header)}") from None
        raise
    colors = None
    for names_rgb in (("r", "g", "b"), ("red", "green", "blue")):
        if all(n in cols for n in names_rgb):
            rgb = np.column_stack([cols[n] for n in names_rgb])
            lin = srgb_to_linear(rgb / (255.0 if np.nanmax(rgb, initial=0) > 1 else 1.0))
            colors = np.column_stack([lin, np.ones(len(lin))])
            break
    used = {"x", "y", "z", "r", "g", "b", "red", "green", "blue", "radius"}
    attrs = {n: v for n, v in cols.items() if n not in used}
    return PointSet(np.column_stack(xyz), radii=cols.get("radius"), colors=colors, attributes=attrs,
                    metadata={"format": "text", "delimiter": delim or "whitespace", "header": header})  # fmt: skip
