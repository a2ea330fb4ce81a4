"""PLY point files: ASCII, binary little and big endian; the vertex element is read, other
elements are skipped. A NumPy parser (no plyfile dependency)."""

from __future__ import annotations

import numpy as np

from .pointset import PointSet, ReaderError, srgb_to_linear

EXTENSIONS = (".ply",)

TYPES = {  # PLY type names and their aliases -> NumPy kinds
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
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
            if not elements:
                raise ReaderError(path, "property before any element")
            if words[1] == "list":
                if len(words) < 5:
                    raise ReaderError(path, f"bad list property {line!r}")
                elements[-1][2].append((words[4], "list", words[2], words[3]))
            else:
                if len(words) < 3 or words[1] not in TYPES:
                    raise ReaderError(path, f"unknown property type in {line!r}")
                elements[-1][2].append((words[2], TYPES[words[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ReaderError(path, f"unknown PLY format {fmt!r}")
    return fmt, elements, body


def read(path) -> PointSet:
    data = open(path, "rb").read()
    fmt, elements, pos = _header(path, data)
    vertex = None
    if fmt == "ascii":
        tokens = data[pos:].split()
        at = 0
        for name, count, props in elements:
            if any(len(p) == 4 for p in props):
                if name == "vertex":
                    raise ReaderError(path, "list properties in the vertex element are not supported")
                for _ in range(count):  # skip rows; a list property is [n, v1 .. vn]
                    for p in props:
                        at += 1 + int(tokens[at]) if len(p) == 4 else 1
                continue
            n = count * len(props)
            if name == "vertex":
                if at + n > len(tokens):
                    raise ReaderError(path, f"file is truncated: {count} vertices announced")
                try:
                    table = np.array(tokens[at : at + n], dtype=np.float64).reshape(count, len(props))
                except ValueError:
                    raise ReaderError(path, "vertex rows hold something that is not a number") from None
                vertex = {p[0]: table[:, i] for i, p in enumerate(props)}
                raw_kinds = {p[0]: p[1] for p in props}
                break
            at += n
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        for name, count, props in elements:
            if any(len(p) == 4 for p in props):
                if name == "vertex":
                    raise ReaderError(path, "list properties in the vertex element are not supported")
                pos = _skip_lists(path, data, pos, count, props, order)
                continue
            dtype = np.dtype([(p[0], order + p[1]) for p in props])
            size = dtype.itemsize * count
            if name == "vertex":
                if pos + size > len(data):
                    raise ReaderError(path, f"file is truncated: {count} vertices announced, "
                                            f"{(len(data) - pos) // max(dtype.itemsize, 1)} present")  # fmt: skip
                table = np.frombuffer(data, dtype=dtype, count=count, offset=pos)
                vertex = {p[0]: table[p[0]] for p in props}  # views; converted where used
                raw_kinds = {p[0]: p[1] for p in props}
                break
            pos += size
    if vertex is None:
        raise ReaderError(path, "no vertex element")
    if not all(k in vertex for k in "xyz"):
        raise ReaderError(path, f"vertex element has no x, y, z (it has {', '.join(vertex) or 'nothing'})")
    n = len(vertex["x"])
    positions = np.empty((n, 3), np.float64)
    for i, k in enumerate("xyz"):
        positions[:, i] = vertex[k]
    colors = None
    for names in COLOR_NAMES:
        if all(n in vertex for n in names):
            colors = np.empty((len(positions), 4), np.float32)
            for i, name in enumerate(names + (("alpha",) if "alpha" in vertex else ())):
                colors[:, i] = channel_to_linear(vertex[name], raw_kinds.get(name, "f4"), alpha=i == 3)
            if "alpha" not in vertex:
                colors[:, 3] = 1.0
            break
    radii = next((vertex[n] for n in RADIUS_NAMES if n in vertex), None)
    used = {"x", "y", "z", "alpha", *sum(COLOR_NAMES, ()), *RADIUS_NAMES}
    attributes = {k: np.ascontiguousarray(v) for k, v in vertex.items() if k not in used}
    return PointSet(positions, radii=radii, colors=colors, attributes=attributes,
                    metadata={"format": f"ply ({fmt})"})  # fmt: skip


_SRGB8 = None


def channel_to_linear(values, kind: str, alpha=False) -> np.ndarray:
    """A colour channel (uchar 0-255, ushort 0-65535 or float 0-1) to linear float32; 8-bit
    channels go through a 256-entry table."""
    global _SRGB8
    v = np.asarray(values)
    if kind == "u1" and v.dtype == np.uint8:
        if alpha:
            return v.astype(np.float32) / 255
        if _SRGB8 is None:
            _SRGB8 = srgb_to_linear(np.arange(256) / 255.0).astype(np.float32)
        return _SRGB8[v]
    scale = 65535.0 if kind == "u2" else 255.0 if kind[0] in "iu" or np.nanmax(v, initial=0) > 1 else 1.0
    c = v.astype(np.float64) / scale
    return (np.clip(c, 0, 1) if alpha else srgb_to_linear(c)).astype(np.float32)


def _skip_lists(path, data, pos, count, props, order):
    """Advance past ``count`` rows of an element with list properties (binary)."""
    for _ in range(count):
        for p in props:
            if len(p) == 4:
                ct = np.dtype(order + TYPES[p[2]])
                it = np.dtype(order + TYPES[p[3]])
                if pos + ct.itemsize > len(data):
                    raise ReaderError(path, "file is truncated inside a list element")
                n = int(np.frombuffer(data, ct, 1, pos)[0])
                pos += ct.itemsize + n * it.itemsize
            else:
                pos += np.dtype(order + p[1]).itemsize
    return pos
