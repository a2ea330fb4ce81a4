"""Point Cloud Library PCD files: DATA ascii, binary and binary_compressed (LZF), FIELDS with
SIZE/TYPE/COUNT (COUNT > 1 gives vector attributes), packed ``rgb``/``rgba`` colours,
organized clouds (WIDTH x HEIGHT, NaN holes dropped later by the importer). NumPy plus a
small LZF decoder."""

from __future__ import annotations

import numpy as np

from .pointset import PointSet, ReaderError, expansion_limit, expansion_problem, read_mapped, rgb8_to_linear

EXTENSIONS = (".pcd",)
KINDS = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("I", 8): "i8",
         ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}  # fmt: skip


FULL_RUNS = b"\x1f" * 64  # 64 literal runs of 32 bytes in a row: incompressible data


def lzf_decompress(src: bytes, size: int) -> bytes:
    """LZF (liblzf's format): literal runs (ctrl < 32: ctrl + 1 bytes) and back references
    (length ctrl >> 5, 7 meaning one more length byte; offset from the low 5 bits + 1 byte).
    Every token is one slice copy (a reference that overlaps its own output repeats its
    period), and 64 full literal runs in a row, the bulk of incompressible data, are one
    NumPy copy, so the cost is per token, never per byte. The output never grows past
    ``size``."""
    src = bytes(src)
    wide = np.frombuffer(src, np.uint8)
    out = bytearray(size)
    i = o = 0
    n = len(src)
    while i < n:
        ctrl = src[i]
        if ctrl < 32:
            if ctrl == 31 and src[i : i + 2112 : 33] == FULL_RUNS and o + 2048 <= size:
                out[o : o + 2048] = wide[i : i + 2112].reshape(64, 33)[:, 1:].tobytes()
                i += 2112
                o += 2048
                continue
            run = ctrl + 1
            if o + run > size or i + 1 + run > n:
                raise ValueError("LZF literal run past the end")
            out[o : o + run] = src[i + 1 : i + 1 + run]
            i += run + 1
            o += run
            continue
        length = ctrl >> 5
        if length == 7:
            if i + 2 >= n:
                raise ValueError("LZF data ends inside a back reference")
            length += src[i + 1]
            i += 1
        elif i + 1 >= n:
            raise ValueError("LZF data ends inside a back reference")
        distance = ((ctrl & 0x1F) << 8) + src[i + 1] + 1
        i += 2
        length += 2
        ref = o - distance
        if ref < 0 or o + length > size:
            raise ValueError("LZF back reference out of range")
        if distance >= length:
            out[o : o + length] = out[ref : ref + length]
        else:  # overlaps itself: the last ``distance`` bytes repeat
            out[o : o + length] = (out[ref:o] * (length // distance + 1))[:length]
        o += length
    if o != size:
        raise ValueError(f"LZF data gave {o:,} bytes, header says {size:,}")
    return bytes(out)


LZF_MAX_RATIO = 88  # a 3-byte back reference gives at most 264 bytes


def read(path) -> PointSet:
    return read_mapped(path, _read)


def _int(words, default):
    try:
        return int(words[0])
    except (TypeError, ValueError, IndexError):
        return default


def _read(path, data) -> PointSet:
    header, pos = {}, 0
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            raise ReaderError(path, "PCD header has no DATA line")
        line = data[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        header[key.upper()] = vals
        if key.upper() == "DATA":
            break
    try:
        fields = header["FIELDS"]
        sizes = [int(v) for v in header["SIZE"]]
        types = [t.upper() for t in header["TYPE"]]
        counts = [int(v) for v in header.get("COUNT", ["1"] * len(fields))]
        n = int(header["POINTS"][0]) if "POINTS" in header else int(header["WIDTH"][0]) * int(header["HEIGHT"][0])
        mode = header["DATA"][0].lower()
    except (KeyError, ValueError, IndexError):
        raise ReaderError(path, "PCD header lacks FIELDS, SIZE, TYPE, POINTS or DATA") from None
    if n < 0 or any(c < 1 for c in counts):
        raise ReaderError(path, f"PCD header is damaged ({n:,} points, counts {counts})")
    if not (len(fields) == len(sizes) == len(types) == len(counts)):
        raise ReaderError(path, "FIELDS, SIZE, TYPE and COUNT have different lengths")
    if len(set(fields)) != len(fields) or any(c != 1 for f, c in zip(fields, counts, strict=True)
                                              if f in ("x", "y", "z", "rgb", "rgba")):  # fmt: skip
        raise ReaderError(path, f"PCD header is damaged (FIELDS {' '.join(fields)}, COUNT {counts})")
    if n * sum(s * c for s, c in zip(sizes, counts, strict=True)) > len(data) * (LZF_MAX_RATIO + 1):
        raise ReaderError(path, f"file is truncated: {n:,} points announced in a file of {len(data):,} bytes")
    try:
        kinds = [KINDS[(t, s)] for t, s in zip(types, sizes, strict=True)]
    except KeyError:
        raise ReaderError(path, "unsupported TYPE/SIZE combination") from None
    cols = {}
    if mode == "ascii":
        rows = data[pos:].split()
        width = sum(counts)
        if len(rows) < n * width:
            raise ReaderError(path, f"file is truncated: {n} points announced")
        try:
            table = np.array(rows[: n * width], dtype=np.float64).reshape(n, width)
        except ValueError:
            raise ReaderError(path, "a data row holds something that is not a number") from None
        at = 0
        for f, k, c in zip(fields, kinds, counts, strict=True):
            block = table[:, at : at + c]
            at += c
            if f in ("rgb", "rgba"):  # packed colour written as a float in ascii files
                block = block.astype(np.float32).view(np.uint32) if k == "f4" else block.astype(np.uint32)
            cols[f] = block[:, 0] if c == 1 else block
    elif mode == "binary":
        dt = np.dtype(
            [(f, "<" + k, (c,)) if c > 1 else (f, "<" + k) for f, k, c in zip(fields, kinds, counts, strict=True)]
        )
        if pos + dt.itemsize * n > len(data):
            raise ReaderError(path, f"file is truncated: {n} points of {dt.itemsize} bytes announced")
        rec = np.frombuffer(data, dt, n, pos)
        cols = {f: rec[f] for f in fields}
    elif mode == "binary_compressed":
        if pos + 8 > len(data):
            raise ReaderError(path, "file is truncated before the compressed sizes")
        csize, usize = (int(v) for v in np.frombuffer(data, "<u4", 2, pos))
        need = sum(np.dtype(k).itemsize * c for k, c in zip(kinds, counts, strict=True)) * n
        if pos + 8 + csize > len(data):
            raise ReaderError(path, f"file is truncated: {csize:,} compressed bytes announced, "
                                    f"{len(data) - pos - 8:,} present")  # fmt: skip
        if usize != need:
            raise ReaderError(path, f"compressed data is damaged: it expands to {usize:,} bytes, "
                                    f"{n:,} points need {need:,}")  # fmt: skip
        if usize > min(csize * LZF_MAX_RATIO + 64, expansion_limit(csize)):
            raise ReaderError(path, expansion_problem(csize, "its LZF data"))
        try:
            raw = lzf_decompress(data[pos + 8 : pos + 8 + csize], usize)
        except (ValueError, IndexError) as exc:
            raise ReaderError(path, f"compressed data is damaged ({exc})") from None
        at = 0  # column-major: every field's values for all points, one field after another
        for f, k, c in zip(fields, kinds, counts, strict=True):
            nbytes = np.dtype(k).itemsize * c * n
            block = np.frombuffer(raw, "<" + k, c * n, at).reshape(n, c)
            at += nbytes
            cols[f] = block[:, 0] if c == 1 else block
    else:
        raise ReaderError(path, f"unknown DATA mode {mode!r}")
    if not all(k in cols for k in "xyz"):
        raise ReaderError(path, f"no x, y, z fields (fields: {', '.join(fields)})")
    xyz = [np.asarray(cols.pop(k)) for k in "xyz"]
    # float32 fields stay float32 (PointSet widens them on demand, with the same values)
    wide = np.float32 if all(c.dtype == np.float32 for c in xyz) else np.float64
    positions = np.empty((n, 3), wide)
    for i, c in enumerate(xyz):
        positions[:, i] = c
    colors = None
    for key in ("rgb", "rgba"):
        if key in cols:
            packed = np.asarray(cols.pop(key))
            packed = packed.view(np.uint32) if packed.dtype == np.float32 else packed.astype(np.uint32)
            channels = [((packed >> shift) & 255).astype(np.uint8) for shift in (16, 8, 0)]
            colors = rgb8_to_linear(*channels, ((packed >> 24) & 255).astype(np.uint8) if key == "rgba" else None)
    meta = {"format": f"pcd ({mode})", "width": _int(header.get("WIDTH"), n), "height": _int(header.get("HEIGHT"), 1),
            "viewpoint": header.get("VIEWPOINT")}  # fmt: skip
    attrs = {k: np.array(v) for k, v in cols.items() if k != "_"}  # copies: nothing may point into the map
    return PointSet(positions, colors=colors, attributes=attrs, metadata=meta)
