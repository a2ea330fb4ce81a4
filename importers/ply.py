"""PLY point files: ASCII, binary little and big endian; the vertex element is read, other
elements are skipped. A NumPy parser (no plyfile dependency)."""

from __future__ import annotations

import numpy as np

from .pointset import PointSet, ReaderError, read_mapped, rgb8_to_linear, srgb8_tables, srgb_to_linear

EXTENSIONS = (".ply",)

TYPES = {  # PLY type names and their aliases -> NumPy kinds
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
COLOR_NAMES = (("red", "green", "blue"), ("r", "g", "b"), ("diffuse_red", "diffuse_green", "diffuse_blue"))
RADIUS_NAMES = ("radius", "scale", "point_size")


def _header(path, data: bytes):
    if not data.startswith(b"ply"):
        raise ReaderError(path, "not a PLY file (no 'ply' signature)")
    end = data.find(b"end_header")
    if end < 0:
        raise ReaderError(path, "PLY header has no end_header line")
    nl = data.find(b"\n", end)
    body = nl + 1 if nl >= 0 else len(data)
    lines = data[:end].decode("ascii", errors="replace").replace("\r", "").split("\n")
    fmt, elements = None, []
    for line in lines[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1] if len(words) > 1 else None
        elif words[0] == "element":
            if len(words) < 3 or not words[2].isdigit():
                raise ReaderError(path, f"bad element line {line!r}")
            elements.append([words[1], int(words[2]), []])
        elif words[0] == "property":
            if len(words) < 3:
                raise ReaderError(path, f"bad property line {line!r}")
            if not elements:
                raise ReaderError(path, "property before any element")
            if words[1] == "list":
                if len(words) < 5 or words[2] not in TYPES or words[3] not in TYPES:
                    raise ReaderError(path, f"bad list property {line!r}")
                elements[-1][2].append((words[4], "list", words[2], words[3]))
            else:
                if len(words) < 3 or words[1] not in TYPES:
                    raise ReaderError(path, f"unknown property type in {line!r}")
                elements[-1][2].append((words[2], TYPES[words[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ReaderError(path, f"unknown PLY format {fmt!r}")
    return fmt, elements, body


HEAD_CHUNK = 1 << 16


def read(path) -> PointSet:
    with open(path, "rb") as f:
        data = f.read(HEAD_CHUNK)
        if b"end_header" not in data and len(data) == HEAD_CHUNK:
            data += f.read()
    fmt, elements, pos = _header(path, data)
    if fmt == "ascii":
        return _read_ascii(path, elements, pos)
    # binary: memory-mapped, the records read from the page cache without a copy of the file
    return read_mapped(path, lambda path, mm: _read_binary(path, mm, fmt, elements, pos))


def _read_ascii(path, elements, pos) -> PointSet:
    # one row per line, as every writer does it; an element with list properties is walked
    # row by row, the others are parsed as one block of numbers
    lines = [ln for ln in open(path, "rb").read()[pos:].split(b"\n") if ln.strip()]
    at = 0
    for name, count, props in elements:
        rows = lines[at : at + count]
        at += count
        if name != "vertex":
            continue
        if len({p[0] for p in props}) != len(props):  # (the columns' dict would keep the last)
            raise ReaderError(path, f"element {name!r} names a property twice")
        if len(rows) < count:
            raise ReaderError(path, f"file is truncated: {count} vertices announced, {len(rows)} present")
        kinds = {p[0]: p[1] for p in props if len(p) != 4}
        if any(len(p) == 4 for p in props):
            vertex = _ascii_rows_with_lists(path, rows, props)
        else:
            tokens = b" ".join(rows).split()
            if len(tokens) != count * len(props):
                raise ReaderError(path, f"vertex rows hold {len(tokens)} values, {count} x {len(props)} announced")
            try:
                table = np.array(tokens, dtype=np.float64).reshape(count, len(props))
            except ValueError:
                raise ReaderError(path, "vertex rows hold something that is not a number") from None
            vertex = {p[0]: table[:, i] for i, p in enumerate(props)}
        return _pointset(path, "ascii", vertex, kinds, _positions(path, vertex))
    raise ReaderError(path, "no vertex element")


def _read_binary(path, mm, fmt, elements, pos) -> PointSet:
    order = "<" if fmt == "binary_little_endian" else ">"
    for name, count, props in elements:
        if any(len(p) == 4 for p in props):
            if name == "vertex":  # rows of varying length: walked one by one (rare, and slow)
                bound_rows(path, mm, pos, count, props, order)
                vertex, _ = _binary_rows(path, mm, pos, count, props, order)
                kinds = {p[0]: p[1] for p in props if len(p) != 4}
                return _pointset(path, fmt, vertex, kinds, _positions(path, vertex))
            pos = skip_rows(path, mm, pos, count, props, order)
            continue
        if len({p[0] for p in props}) != len(props):
            raise ReaderError(path, f"element {name!r} names a property twice")
        dtype = np.dtype([(p[0], order + p[1]) for p in props])
        if name == "vertex" and dtype.itemsize == 0:
            raise ReaderError(path, "vertex element has no properties")
        size = dtype.itemsize * count
        if name != "vertex":
            pos += size
            continue
        if pos + size > len(mm):
            raise ReaderError(
                path,
                f"file is truncated: {count} vertices announced, {(len(mm) - pos) // max(dtype.itemsize, 1)} present",
            )
        raw = np.frombuffer(mm, np.uint8, count=size, offset=pos)
        table = raw.view(dtype)
        vertex = {p[0]: table[p[0]] for p in props}  # views into the map; copied where kept
        positions = _packed_positions(raw, dtype, order) if "x" in vertex else None
        if positions is None:
            positions = _positions(path, vertex)
        return _pointset(path, fmt, vertex, {p[0]: p[1] for p in props}, positions)
    raise ReaderError(path, "no vertex element")


def _pointset(path, fmt, vertex, raw_kinds, positions) -> PointSet:
    """The PointSet of a vertex table: colours, radii, attributes; every array it keeps is
    its own (none is a view of the file's bytes)."""
    colors = None
    for names in COLOR_NAMES:
        if all(n in vertex for n in names):
            names_a = names + (("alpha",) if "alpha" in vertex else ())
            chans = [vertex[n] for n in names_a]
            if all(raw_kinds.get(n) == "u1" and c.dtype == np.uint8 for n, c in zip(names_a, chans, strict=True)):
                colors = rgb8_to_linear(*chans)
                break
            colors = np.empty((len(positions), 4), np.float32)
            for i, name in enumerate(names_a):
                colors[:, i] = channel_to_linear(vertex[name], raw_kinds.get(name, "f4"), alpha=i == 3)
            if "alpha" not in vertex:
                colors[:, 3] = 1.0
            break
    radii = next((np.array(vertex[n], np.float32) for n in RADIUS_NAMES if n in vertex), None)
    used = {"x", "y", "z", "alpha", *sum(COLOR_NAMES, ()), *RADIUS_NAMES}
    attributes = {k: np.array(v, v.dtype.newbyteorder("=")) for k, v in vertex.items() if k not in used}
    return PointSet(positions, radii=radii, colors=colors, attributes=attributes, metadata={"format": f"ply ({fmt})"})


def _positions(path, vertex) -> np.ndarray:
    if not all(k in vertex for k in "xyz"):
        raise ReaderError(path, f"vertex element has no x, y, z (it has {', '.join(vertex) or 'nothing'})")
    n = len(vertex["x"])
    kind = np.float32 if all(vertex[k].dtype == np.float32 for k in "xyz") else np.float64
    positions = np.empty((n, 3), kind)
    for i, k in enumerate("xyz"):
        positions[:, i] = vertex[k]
    return positions


def _packed_positions(raw, dtype, order):
    """x, y, z stored next to each other as float or double (the common layout): copied out
    of the records as one block per point, then viewed as (N, 3). None for other layouts."""
    fields = dtype.fields
    if not all(k in fields for k in "xyz"):
        return None
    (tx, ox), (ty, oy), (tz, oz) = (fields[k][:2] for k in "xyz")
    if not (tx == ty == tz and tx.kind == "f" and oy == ox + tx.itemsize and oz == oy + tx.itemsize):
        return None
    block = np.dtype({"names": ["p"], "formats": [f"V{3 * tx.itemsize}"], "offsets": [ox], "itemsize": dtype.itemsize})
    xyz = raw.view(block)["p"].copy().view(order + tx.str[1:]).reshape(-1, 3)
    return xyz if xyz.dtype.isnative else xyz.astype(xyz.dtype.newbyteorder("="))


def channel_to_linear(values, kind: str, alpha=False) -> np.ndarray:
    """A colour channel (uchar 0-255, ushort 0-65535 or float 0-1) to linear float32; 8-bit
    channels go through a 256-entry table."""
    v = np.asarray(values)
    if kind == "u1" and v.dtype == np.uint8:
        if alpha:
            return v.astype(np.float32) / 255
        return srgb8_tables()["one"][v]
    scale = 65535.0 if kind == "u2" else 255.0 if kind[0] in "iu" or np.nanmax(v, initial=0) > 1 else 1.0
    c = v.astype(np.float64) / scale
    return (np.clip(c, 0, 1) if alpha else srgb_to_linear(c)).astype(np.float32)


def _ascii_rows_with_lists(path, rows, props):
    """The scalar columns of ASCII vertex rows that also hold lists (a list is its length,
    then that many values). A row that ends before a list has it empty, as some writers do."""
    cols = {p[0]: np.empty(len(rows)) for p in props if len(p) != 4}
    for i, row in enumerate(rows):
        words, at = row.split(), 0
        try:
            for p in props:
                if len(p) == 4:
                    at += 1 + int(words[at]) if at < len(words) else 0
                else:
                    cols[p[0]][i] = float(words[at])
                    at += 1
        except IndexError:
            raise ReaderError(path, f"vertex row {i + 1} has too few values") from None
        except ValueError:
            raise ReaderError(path, f"vertex row {i + 1} holds something that is not a number") from None
    return cols


def _binary_rows(path, data, pos, count, props, order, keep=True):
    """Walk ``count`` binary rows of an element with list properties from byte ``pos``:
    (the scalar columns, or None without ``keep``; the position after the rows)."""
    cols = {p[0]: np.empty(count) for p in props if len(p) != 4} if keep else None
    for i in range(count):
        for p in props:
            if len(p) == 4:
                ct, it = np.dtype(order + TYPES[p[2]]), np.dtype(order + TYPES[p[3]])
                if pos + ct.itemsize > len(data):
                    raise ReaderError(path, "file is truncated inside an element with lists")
                pos += ct.itemsize + int(np.frombuffer(data, ct, 1, pos)[0]) * it.itemsize
            else:
                dt = np.dtype(order + p[1])
                if keep:
                    if pos + dt.itemsize > len(data):
                        raise ReaderError(path, "file is truncated inside the vertex element")
                    cols[p[0]][i] = np.frombuffer(data, dt, 1, pos)[0]
                pos += dt.itemsize
    return cols, pos


def bound_rows(path, data, pos, count, props, order):
    """Rows with lists are at least their scalars and list lengths long: more rows than the
    bytes left can hold is a truncated file, found before any row is walked."""
    least = sum(np.dtype(order + (TYPES[p[2]] if len(p) == 4 else p[1])).itemsize for p in props)
    if count * least > len(data) - pos:
        raise ReaderError(
            path,
            f"file is truncated: an element of {count:,} rows of at least {least} bytes "
            f"announced, {len(data) - pos:,} bytes left",
        )


def skip_rows(path, data, pos, count, props, order) -> int:
    """The position after ``count`` rows of an element with lists that is not read (faces,
    edges). The rows are bounded by the bytes first (each is at least its fixed part long).
    With one list property, runs of rows whose lists have the same length (all triangles,
    all quads) are stepped over with one NumPy comparison each, so a mesh's 8 million faces
    take milliseconds instead of a minute; other layouts are walked row by row."""
    bound_rows(path, data, pos, count, props, order)
    lists = [k for k, p in enumerate(props) if len(p) == 4]
    if len(lists) != 1:
        return _binary_rows(path, data, pos, count, props, order, keep=False)[1]
    k = lists[0]
    before = sum(np.dtype(order + p[1]).itemsize for p in props[:k])
    after = sum(np.dtype(order + p[1]).itemsize for p in props[k + 1 :])
    ct, it = np.dtype(order + TYPES[props[k][2]]), np.dtype(order + TYPES[props[k][3]])
    width, signed, big = ct.itemsize, ct.kind == "i", order == ">"
    done, block, size, last, streak = 0, 64, len(data), -1, 0
    while done < count:
        at = pos + before
        if at + width > size:
            raise ReaderError(path, "file is truncated inside an element with lists")
        c = (
            data[at]
            if width == 1 and not signed
            else int.from_bytes(data[at : at + width], "big" if big else "little", signed=signed)
        )
        if c < 0:
            raise ReaderError(path, f"file is damaged: a list of {c} items")
        streak, last = (streak + 1, c) if c == last else (0, c)
        row = before + width + c * it.itemsize + after
        if streak < 16:  # row by row (Python), until a run of equal lists shows
            pos += row
            done += 1
            continue
        m = min(block, count - done, (size - at - width) // row + 1)
        same = np.ndarray((m,), ct, buffer=data, offset=at, strides=(row,)) == c
        run = m if same.all() else max(int(np.argmin(same)), 1)
        pos += run * row
        done += run
        block, streak = (min(block * 2, 1 << 20), streak) if run == m else (64, 0)
    if pos > size:
        raise ReaderError(path, "file is truncated inside an element with lists")
    return pos
