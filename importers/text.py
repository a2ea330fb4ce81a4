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


def _is_data(line: str) -> bool:
    return bool(line.strip()) and not line.lstrip().startswith(("#", "//"))


def _data_lines(text: str):
    """The non-blank, non-comment lines, one at a time (never a list of the whole file)."""
    for line in io.StringIO(text):
        if _is_data(line):
            yield line.rstrip("\n")


def read(path) -> PointSet:
    text = _open_text(path).replace("\r\n", "\n").replace("\r", "\n")
    head = []  # the first data lines: enough to sniff the delimiter, a count line, a header
    for line in _data_lines(text):
        head.append(line)
        if len(head) == 12:
            break
    if not head:
        raise ReaderError(path, "file is empty")
    delim = sniff(head)
    skip = 0  # data lines before the table
    first = [c.strip() for c in split(head[0], delim)]
    if len(first) == 1 and NUMBER.match(first[0]) and len(head) > 1:  # PTS: a count line
        skip = 1
        first = [c.strip() for c in split(head[1], delim)]
    header = None
    if not all(NUMBER.match(c) for c in first):
        header = [c.strip().strip('"').lower() for c in first]
        skip += 1
    if len(head) <= skip:
        raise ReaderError(path, "no data rows")
    table = _table(path, text, delim, skip, header)
    if table.shape[1] < 3:
        raise ReaderError(path, f"need at least 3 columns (x, y, z), found {table.shape[1]}")
    names = header or (
        ["x", "y", "z", "intensity", "r", "g", "b"][: table.shape[1]]
        if table.shape[1] in (4, 7)
        else ["x", "y", "z", "r", "g", "b"][: table.shape[1]]
        if table.shape[1] == 6
        else ["x", "y", "z"] + [f"col{i}" for i in range(3, table.shape[1])]
    )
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
    return PointSet(
        np.column_stack(xyz),
        radii=cols.get("radius"),
        colors=colors,
        attributes=attrs,
        metadata={"format": "text", "delimiter": delim or "whitespace", "header": header},
    )


def _table(path, text, delim, skip, header):
    """The numbers after the ``skip`` leading data lines, parsed by NumPy's C reader (the
    memory is the table's); on failure the first bad row is found line by line and named."""
    at = 0
    for _ in range(skip):  # past the count line and the header, without copying the text
        while at < len(text):
            end = text.find("\n", at) + 1 or len(text)
            line, at = text[at:end], end
            if _is_data(line):
                break
    if re.search(r"(?m)^[ \t]*//", text):  # '//' comment lines: NumPy takes one comment marker
        body = io.StringIO("".join(line + "\n" for line in _data_lines(text[at:])))
    else:
        body = io.StringIO(text)
        body.seek(at)
    try:
        table = np.loadtxt(
            body, dtype=np.float64, delimiter=delim, comments="#", ndmin=2, quotechar='"' if delim else None
        )
    except ValueError:
        table = None
    width = len(header) if header else None
    if table is not None and (width is None or table.shape[1] == width) and len(table):
        return table
    for i, line in enumerate(_data_lines(text[at:])):
        row = split(line, delim)
        width = len(row) if width is None else width
        if len(row) != width:
            raise ReaderError(path, f"row {i + 1 + (header is not None)} has {len(row)} columns, expected {width}")
        if not all(NUMBER.match(c.strip()) for c in row):
            break
    raise ReaderError(path, "a data row holds something that is not a number")
