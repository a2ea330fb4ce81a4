"""Point Cloud Library PCD files: DATA ascii, binary and binary_compressed (LZF), FIELDS with
SIZE/TYPE/COUNT (COUNT > 1 gives vector attributes), packed ``rgb``/``rgba`` colours,
organized clouds (WIDTH x HEIGHT, NaN holes dropped later by the importer). NumPy plus a
small LZF decoder."""

from __future__ import annotations

from bisect import bisect_right
from functools import cache

import numpy as np

from .pointset import PointSet, ReaderError, expansion_limit, expansion_problem, read_mapped, rgb8_to_linear

EXTENSIONS = (".pcd",)
KINDS = {
    ("F", 4): "f4",
    ("F", 8): "f8",
    ("I", 1): "i1",
    ("I", 2): "i2",
    ("I", 4): "i4",
    ("I", 8): "i8",
    ("U", 1): "u1",
    ("U", 2): "u2",
    ("U", 4): "u4",
    ("U", 8): "u8",
}


# LZF (liblzf's format) is a stream of tokens: a literal run (first byte c < 32: c + 1 bytes
# follow) or a back reference (length c >> 5, 7 meaning one more length byte; distance from the
# low 5 bits and the last byte). Decoded a token at a time in Python it costs about a
# microsecond a token: 5-20 MB/s on the short matches real point data gives, and copies of
# copies defeat array tricks. A back reference is what DEFLATE has too (distances up to 32 KB,
# lengths 3-258), so the tokens are rewritten with array operations as DEFLATE (fixed-Huffman
# blocks, long literal runs as stored blocks) and zlib's inflate, in C, makes the copies.
TOKEN_BYTES = bytes(c + 2 if c < 32 else 3 if c >= 224 else 2 for c in range(256))  # from the first byte
SEGMENT = 1 << 20  # compressed bytes rewritten at a time (bounds the index arrays: ~40 bytes each)
STRIDE_DOUBLINGS = 5  # token starts are chained 32 at a time in Python, the rest with arrays
PROBE_TOKENS, LONG_TOKENS = 1000, 12  # ...unless the first 1,000 average 12 input bytes or more
STORED_RUN = 16  # literal bytes in a row from which they go as a stored block
STORED_TOKENS = 2047  # literal tokens a stored block holds at most (65,504 bytes: its length has 16 bits)


def _reversed_bits(code: int, bits: int) -> int:  # Huffman codes go most significant bit first
    return int(f"{code:0{bits}b}"[::-1], 2) if bits else 0


@cache  # built at the first binary_compressed file (30 ms)
def _deflate_tables():
    """(value, bits) of every literal byte, every length 0-258 (0: nothing) and every distance
    0-8192 (0: unused) in DEFLATE's fixed Huffman code (RFC 1951, 3.2.5-3.2.6), extra bits
    included after the code."""
    lit = [(_reversed_bits(0x30 + b, 8), 8) if b < 144 else (_reversed_bits(0x190 + b - 144, 9), 9) for b in range(256)]
    base = [
        3,
        4,
        5,
        6,
        7,
        8,
        9,
        10,
        11,
        13,
        15,
        17,
        19,
        23,
        27,
        31,
        35,
        43,
        51,
        59,
        67,
        83,
        99,
        115,
        131,
        163,
        195,
        227,
        258,
    ]
    extra = [0] * 8 + [k for k in range(1, 6) for _ in range(4)] + [0]
    length = [(0, 0)] * 3
    for n in range(3, 259):
        i = bisect_right(base, n) - 1  # length codes 257 + i
        code, bits = (1 + i, 7) if i < 23 else (0xC0 + i - 23, 8)  # 257-279: 7 bits; 280-285: 8 bits
        length.append((_reversed_bits(code, bits) | (n - base[i]) << bits, bits + extra[i]))
    dist_base = [j + 1 if j < 4 else (2 + (j & 1)) << (j // 2 - 1) | 1 for j in range(26)]  # 1, 2, 3, 4, 5, 7, 9, 13..
    dist = [(0, 0)]
    for d in range(1, 8193):
        j = bisect_right(dist_base, d) - 1
        dist.append((_reversed_bits(j, 5) | (d - dist_base[j]) << 5, 5 + max(j // 2 - 1, 0)))
    return [
        (np.array([v for v, _ in t], np.uint64), np.array([b for _, b in t], np.uint64)) for t in (lit, length, dist)
    ]


def lzf_decompress(src: bytes, size: int) -> bytes:
    """The ``size`` bytes LZF data ``src`` expands to; ValueError when it is damaged (a token
    cut at the end, a reference before the start, more or fewer bytes than ``size``). Every
    token is checked before zlib sees it, and zlib writes at most ``size`` bytes."""
    import zlib

    src = bytes(src)
    n = len(src)
    steps = src.translate(TOKEN_BYTES)
    wide = np.frombuffer(src, np.uint8)
    inflate = zlib.decompressobj(-15)  # raw DEFLATE
    parts, carry, carry_bits = [], 2, 3  # a block header: not the last block, fixed Huffman codes
    at = o = 0  # the next token's start in src, the next output byte
    while at < n:
        starts = _token_starts(steps, at, min(at + SEGMENT, n))
        last = int(starts[-1])
        at = last + steps[last]
        if at > n:
            raise ValueError(
                "LZF literal run past the end" if src[last] < 32 else "LZF data ends inside a back reference"
            )
        ctrl = wide[starts].astype(np.int64)
        lit = ctrl < 32
        code = ctrl >> 5
        long = code == 7
        length = np.where(lit, ctrl + 1, code + 2)
        length[long] += wide[starts[long] + 1]
        distance = ((ctrl & 31) << 8) + wide[starts + 1 + long] + 1
        ends = np.cumsum(length) + o
        if ends[-1] > size:
            raise ValueError(f"LZF data gives more than the {size:,} bytes the header says")
        if np.any(~lit & (ends - length < distance)):
            raise ValueError("LZF back reference out of range")
        o = int(ends[-1])
        data, carry, carry_bits = _deflate(wide, starts, lit, length, distance, carry, carry_bits)
        parts.append(data)
    # end of block, then an empty last block (header 1, 1, 0 and its end of block)
    parts.append((carry | 3 << (carry_bits + 7)).to_bytes(3, "little")[: (carry_bits + 24) // 8])
    try:
        out = b"".join(inflate.decompress(part, size + 1) for part in parts)
    except zlib.error as exc:  # cannot happen either: what zlib is given is checked first
        raise ValueError(f"LZF data could not be decoded ({exc})") from None
    if o != size:
        raise ValueError(f"LZF data gave {o:,} bytes, header says {size:,}")
    if len(out) != size or not inflate.eof:  # cannot happen: the tokens were all checked
        raise ValueError(f"LZF data did not decode to {size:,} bytes")
    return out


def _token_starts(steps: bytes, at: int, end: int) -> np.ndarray:
    """Starts of the tokens that begin in src[at:end], ``at`` being one: next[i] = i + token
    length is doubled to next^32, whose chain from ``at`` is short enough to walk in Python;
    the 31 starts between two of its links follow with one array step each. Where tokens are
    long (incompressible data: literal runs of 33 bytes) the chain is walked in Python."""
    m = end - at
    here, links, p = steps[at:end], [], 0
    add = links.append
    while p < m and len(links) < PROBE_TOKENS:  # long tokens (literal runs): walking them is cheaper
        add(p)
        p += here[p]
    if p >= m or p >= LONG_TOKENS * len(links):
        while p < m:
            add(p)
            p += here[p]
        return np.array(links, np.int64) + at
    nxt = np.arange(m + 1, dtype=np.int64)
    nxt[:m] += np.frombuffer(steps, np.uint8, m, at)
    np.minimum(nxt, m, out=nxt)  # a token that runs past ``end`` ends the chain
    far = nxt
    for _ in range(STRIDE_DOUBLINGS):
        far = far[far]
    links, p, jump = [], 0, memoryview(far)
    while p < m:
        links.append(p)
        p = jump[p]
    rows = [np.array(links, np.int64)]
    for _ in range((1 << STRIDE_DOUBLINGS) - 1):
        rows.append(nxt[rows[-1]])
    starts = np.stack(rows, 1).ravel()
    return starts[starts < m] + at


def _deflate(wide, starts, lit, length, distance, carry: int, carry_bits: int):
    """The tokens as DEFLATE after ``carry_bits`` bits ``carry`` of a fixed-Huffman block:
    (whole bytes, the bits left over, how many), ending inside a fixed-Huffman block again.
    A back reference is one code (two references of the same distance, 255 bytes and the
    rest, where LZF's length passes DEFLATE's 258). A run of literal tokens of at least
    STORED_RUN bytes becomes a stored block (its bytes copied as they are: end of block,
    stored header, padding to a byte, length, its complement, the bytes, then a new fixed
    block's header); shorter runs are one code a byte."""
    LIT, LENGTH, DISTANCE = _deflate_tables()
    tokens = len(lit)
    before = np.concatenate(([0], np.cumsum(length)))  # output bytes before each token
    # runs of literal tokens long enough for stored blocks, cut at STORED_TOKENS tokens
    edges = np.flatnonzero(lit[1:] != lit[:-1]) + 1
    run_begin, run_end = np.concatenate(([0], edges)), np.concatenate((edges, [tokens]))
    keep = lit[run_begin] & (before[run_end] - before[run_begin] >= STORED_RUN)
    run_begin, run_end = run_begin[keep], run_end[keep]
    pieces = (run_end - run_begin + STORED_TOKENS - 1) // STORED_TOKENS
    piece_of_run = np.repeat(np.arange(len(run_begin)), pieces)
    piece = np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    chunk = run_begin[piece_of_run] + piece * STORED_TOKENS  # the first token of each stored block
    chunk_end = np.minimum(chunk + STORED_TOKENS, run_end[piece_of_run])
    inside = np.zeros(tokens + 1, np.int64)
    np.add.at(inside, run_begin, 1)
    np.add.at(inside, run_end, -1)
    stored = np.cumsum(inside[:-1]) > 0
    # codes a token: a byte each for literals outside stored blocks, one a reference, two a
    # stored block (its opening and the next block's header) on its first token, none the rest
    count = np.where(lit, length, 1)
    count[stored] = 0
    count[chunk] = 2
    first = np.cumsum(count) - count
    at = np.where(lit & ~stored, starts + 1, starts) - first
    byte = wide[np.repeat(at, count) + np.arange(int(first[-1] + count[-1]))]
    values, bits = LIT[0][byte], LIT[1][byte]
    ref = np.flatnonzero(~lit)
    k, d = np.minimum(length[ref], 258), distance[ref]
    dv, db = DISTANCE[0][d], DISTANCE[1][d]
    code, code_bits = LENGTH[0][k] | dv << LENGTH[1][k], LENGTH[1][k] + db
    cut = np.flatnonzero(k == 258)
    cut = cut[length[ref[cut]] > 258]  # 259-264: 255 bytes, then the rest (4-9) from the same distance
    if len(cut):
        rest = length[ref[cut]] - 255
        first_bits = LENGTH[1][255] + db[cut]
        code[cut] = (
            LENGTH[0][255] | dv[cut] << LENGTH[1][255] | (LENGTH[0][rest] | dv[cut] << LENGTH[1][rest]) << first_bits
        )
        code_bits[cut] = first_bits + LENGTH[1][rest] + db[cut]
    values[first[ref]], bits[first[ref]] = code, code_bits
    advance = bits.copy()  # the bits a code moves the stream on: a stored block's bytes too
    opening = first[chunk]
    nbytes = (before[chunk_end] - before[chunk]).astype(np.uint64)
    bits[opening], bits[opening + 1], values[opening + 1] = 42, 3, 2  # 7 + 3 zero bits, 16 + 16; next header
    advance[opening], advance[opening + 1] = 42 + 8 * nbytes, 3
    # padding to a byte: the stream is byte-aligned after every stored block, so each pad
    # follows from the bits since the previous block (or the carry, for the first)
    end = np.cumsum(advance) + np.uint64(carry_bits)
    since = end[opening] - advance[opening]
    since[1:] -= end[opening[:-1]]
    pad = (np.uint64(0) - since - np.uint64(10)) & np.uint64(7)
    values[opening] = (nbytes | (nbytes ^ np.uint64(0xFFFF)) << np.uint64(16)) << (np.uint64(10) + pad)
    bits[opening] += pad
    advance[opening] += pad
    end = np.cumsum(advance) + np.uint64(carry_bits)
    stream, total = _pack(values, bits, end - advance, int(end[-1]), carry)
    if len(chunk):  # the stored blocks' bytes, where their openings left room
        kept = np.flatnonzero(stored)
        hole = ((end[opening] - advance[opening] + bits[opening]) >> np.uint64(3)).astype(np.int64)
        stream[_spans(len(stream), hole, nbytes.astype(np.int64))] = wide[
            _spans(len(wide), starts[kept] + 1, length[kept])
        ]
    whole = total >> 3
    return stream[:whole].tobytes(), int(stream[whole]), total & 7


def _spans(size: int, begin, length) -> np.ndarray:
    """A mask of ``size`` that is True in the ranges begin[i] to begin[i] + length[i] (in
    order, not overlapping): gaps and ranges repeated out of False, True, False, ..."""
    end = begin + length
    gap = begin - np.concatenate(([0], end[:-1]))
    runs = np.stack((gap, length), 1).ravel()
    flags = np.zeros(len(runs) + 1, np.bool_)
    flags[1::2] = True
    return np.repeat(flags, np.append(runs, size - int(end[-1])))


def _pack(values, bits, begin, total: int, carry: int):
    """The codes (``bits`` of ``values`` each, least significant first, at bit ``begin``)
    as bytes, after the bits ``carry``; (the bytes, ``total`` bits in all). A code has at most
    60 bits, so it is in at most two 64-bit words; the gaps between codes stay zero."""
    word, shift = begin >> np.uint64(6), begin & np.uint64(63)
    words = np.zeros((total >> 6) + 2, np.uint64)
    heads = np.flatnonzero(np.concatenate(([True], word[1:] != word[:-1])))
    words[word[heads]] = np.bitwise_or.reduceat(values << shift, heads)
    over = np.flatnonzero(shift + bits > np.uint64(64))
    words[word[over] + np.uint64(1)] |= values[over] >> (np.uint64(64) - shift[over])
    words[0] |= np.uint64(carry)
    return words.astype("<u8").view(np.uint8), total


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
    if len(set(fields)) != len(fields) or any(
        c != 1 for f, c in zip(fields, counts, strict=True) if f in ("x", "y", "z", "rgb", "rgba")
    ):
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
            raise ReaderError(
                path, f"file is truncated: {csize:,} compressed bytes announced, {len(data) - pos - 8:,} present"
            )
        if usize != need:
            raise ReaderError(
                path, f"compressed data is damaged: it expands to {usize:,} bytes, {n:,} points need {need:,}"
            )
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
    meta = {
        "format": f"pcd ({mode})",
        "width": _int(header.get("WIDTH"), n),
        "height": _int(header.get("HEIGHT"), 1),
        "viewpoint": header.get("VIEWPOINT"),
    }
    attrs = {k: np.array(v) for k, v in cols.items() if k != "_"}  # copies: nothing may point into the map
    return PointSet(positions, colors=colors, attributes=attrs, metadata=meta)
