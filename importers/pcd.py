"""Point Cloud Library PCD files: DATA ascii, binary and binary_compressed (LZF), FIELDS with
SIZE/TYPE/COUNT (COUNT > 1 gives vector attributes), packed ``rgb``/``rgba`` colours,
organized clouds (WIDTH x HEIGHT, NaN holes dropped later by the importer). NumPy plus a
small LZF decoder."""

from __future__ import annotations

from bisect import bisect_left, bisect_right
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
# blocks, literal runs as stored blocks) and zlib's inflate, in C, makes the copies.
#
# Token starts: every token's length follows from its first byte, so the start after position
# i is i + TOKEN_BYTES[src[i]]. Walkers started every BLOCK bytes (WARM_UP bytes early) step
# through the data together, one array operation a step for all of them; a walker started
# inside a token soon lands on a true start (the chains of "next start" merge) and follows the
# true chain from there. The true chain enters a block where the walker of the block before
# left it; where that position is on the block's walker's path, the walker's path from there is
# the true chain; where it is not, the true chain is followed from there until it meets the
# walker's path (all such blocks together), and where it never does, in Python for the blocks
# after it. Exact whatever the data; data made so that walkers never merge (parallel chains)
# falls back to pointer doubling on the whole segment, the way before.
TOKEN_BYTES = bytes(c + 2 if c < 32 else 3 if c >= 224 else 2 for c in range(256))  # from the first byte
SEGMENT = 1 << 21  # compressed bytes whose token starts are found at a time (~5 index bytes a byte)
BLOCK, WARM_UP = 1024, 96  # bytes a walker covers, and walks before its block
CHUNK = 1 << 16  # tokens rewritten at a time (their arrays stay in the cache)
PYTHON_STEPS = 1 / 16  # blocks walked in Python: at most a step per 16 bytes, else pointer doubling
STRIDE_DOUBLINGS = 5  # pointer doubling: token starts chained 32 at a time in Python, the rest with arrays
PROBE_TOKENS, LONG_TOKENS = 1000, 12  # ...unless the first 1,000 average 12 input bytes or more
HUFFMAN_LITERALS = 7  # a literal token of at most 7 bytes between references goes as codes (63 bits)
STORED_TOKENS = 2047  # literal tokens a stored block holds at most (65,504 bytes: its length has 16 bits)
NEAR = 8192 + 264  # a token whose output ends this far in cannot reach before the start


def _reversed_bits(code: int, bits: int) -> int:  # Huffman codes go most significant bit first
    return int(f"{code:0{bits}b}"[::-1], 2) if bits else 0


@cache  # built at the first binary_compressed file (40 ms)
def _tables():
    """DEFLATE's fixed Huffman code (RFC 1951, 3.2.5-3.2.6), extra bits included after the
    code: (value, bits) of every literal byte, every length 0-258 (0: nothing) and every
    distance 0-8192 (0: unused); and, for every first two bytes of a token (key = first |
    second << 8), the token's output length, the output it needs before it (length +
    distance for a two-byte reference, length for a three-byte one, whose distance is added
    later, 0 for literals), whether it is a literal run or a three-byte reference, and its
    code as far as the two bytes tell: all of a two-byte reference, the length of a three-byte
    one (255 where it is split), the first literal byte of a literal run."""
    lit = [(_reversed_bits(0x30 + b, 8), 8) if b < 144 else (_reversed_bits(0x190 + b - 144, 9), 9) for b in range(256)]
    base = [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195]
    base += [227, 258]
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
    (lit_v, lit_b), (len_v, len_b), (dist_v, dist_b) = (
        (np.array([v for v, _ in t], np.uint64), np.array([b for _, b in t], np.int64)) for t in (lit, length, dist)
    )
    key = np.arange(1 << 16)
    first, second = key & 255, key >> 8
    literal, wide = first < 32, first >= 224
    out = np.where(literal, first + 1, np.where(wide, 9 + second, (first >> 5) + 2))
    d = np.where(literal | wide, 0, ((first & 31) << 8 | second) + 1)  # a two-byte reference's distance
    need = np.where(literal, 0, out + d)
    part = np.where(out > 258, 255, np.minimum(out, 258))  # a three-byte reference's (first) length
    code = np.where(literal, lit_v[second], len_v[part] | dist_v[d] << len_b[part].astype(np.uint64))
    bits = np.where(literal, lit_b[second], len_b[part] + dist_b[d])
    aligned = _aligned_code(base, extra, dist_base)
    len_code, dist_code = aligned[1], aligned[2]
    code24 = np.where(literal | wide, 0, len_code[np.minimum(out, 257)] | dist_code[d] << np.uint64(11))
    return {
        "aligned": aligned,
        "code24": code24.astype(np.uint64),
        "lit": (lit_v, lit_b),
        "length": (len_v, len_b),
        "dist": (dist_v, dist_b),
        "out": out,
        "need": need,
        "special": literal | wide,
        "code": code,
        "bits": bits,
    }


def _canonical(lengths: list) -> list:  # RFC 1951, 3.2.2: the codes that these code lengths give
    codes, code, count = [0] * len(lengths), 0, [lengths.count(b) for b in range(16)]
    start = [0] * 16
    for b in range(1, 16):
        code = (code + (count[b - 1] if b > 1 else 0)) << 1
        start[b] = code
    for s, b in enumerate(lengths):
        if b:
            codes[s], start[b] = _reversed_bits(start[b], b), start[b] + 1
    return codes


def _aligned_code(base, extra, dist_base):
    """A dynamic Huffman code in which every back reference takes 24 bits: a length code of
    11 bits less its extra bits (lengths 3-257: 256 values in 11 bits), a distance code of 13
    bits less its extra bits (distances 1-8,192 in 13 bits), so that both codes are complete;
    literals 8 or 9 bits and the end of block 9 fill the rest. (the block's header, byte-aligned;
    the 11-bit length codes 0-257, the 13-bit distance codes 0-8192, the end-of-block code)."""
    dist_extra = [max(j // 2 - 1, 0) for j in range(26)]
    lit_len = [8] * 191 + [9] * 66 + [11 - e for e in extra[:-1]]  # literals, end of block, lengths 257-284
    dist_len = [13 - e for e in dist_extra]
    lit, dist = _canonical(lit_len), _canonical(dist_len)
    cl_len = [4] * 15 + [0] + [4, 0, 0]  # the code-length code: 0-14 and 16 (repeat), 4 bits each
    cl = _canonical(cl_len)
    bits, n = 0, 0
    for v, b in [(0, 1), (2, 2), (len(lit_len) - 257, 5), (len(dist_len) - 1, 5), (15, 4)]:
        bits, n = bits | v << n, n + b
    for sym in (16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15):
        bits, n = bits | cl_len[sym] << n, n + 3
    lengths = lit_len + dist_len
    for i, b in enumerate(lengths):
        if i == 1:  # lengths 1-3 (all 8) as "the previous one 3 times": the header then ends on a byte
            bits, n = bits | cl[16] << n, n + 6  # (extra bits 0)
        elif i not in (2, 3):
            bits, n = bits | cl[b] << n, n + 4
    assert n % 8 == 0
    len_code = np.zeros(258, np.uint64)
    for k in range(3, 258):
        i = bisect_right(base, k) - 1
        len_code[k] = lit[257 + i] | (k - base[i]) << (11 - extra[i])
    dist_code = np.zeros(8193, np.uint64)
    for k in range(1, 8193):
        j = bisect_right(dist_base, k) - 1
        dist_code[k] = dist[j] | (k - dist_base[j]) << dist_len[j]
    return bits.to_bytes(n // 8, "little"), len_code, dist_code, lit[256]


def lzf_decompress(src: bytes, size: int) -> bytes:
    """The ``size`` bytes LZF data ``src`` expands to; ValueError when it is damaged (a token
    cut at the end, a reference before the start, more or fewer bytes than ``size``). Every
    token is checked before zlib sees it, and zlib writes at most ``size`` bytes."""
    import zlib

    src = bytes(src)
    n = len(src)
    steps = src.translate(TOKEN_BYTES)
    step = np.frombuffer(steps + bytes(64), np.uint8)  # walkers that pass the end stop there
    wide = np.frombuffer(src, np.uint8)
    parts, carry, carry_bits = [], 2, 3  # a block header: not the last block, fixed Huffman codes
    at = o = 0  # the next token's start in src, the next output byte
    while at < n:
        end = min(at + SEGMENT, n)
        starts = _walked_starts(step, steps, at, end)
        if starts is None:  # chains that do not merge: made so, or long stretches of parallel chains
            starts = _doubled_starts(steps, at, end)
        last = int(starts[-1])
        at = last + steps[last]
        if at > n:
            raise ValueError(
                "LZF literal run past the end" if src[last] < 32 else "LZF data ends inside a back reference"
            )
        for c in range(0, len(starts), CHUNK):
            data, carry, carry_bits, o = _deflate(wide, starts[c : c + CHUNK], o, size, carry, carry_bits)
            parts.append(data)
    # end of block, then an empty last block (header 1, 1, 0 and its end of block)
    parts.append((carry | 3 << (carry_bits + 7)).to_bytes(3, "little")[: (carry_bits + 24) // 8])
    inflate = zlib.decompressobj(-15)  # raw DEFLATE
    pieces, got = [], 0
    try:
        for part in parts:
            pieces.append(inflate.decompress(part, size + 1 - got))
            got += len(pieces[-1])
    except zlib.error as exc:  # cannot happen either: what zlib is given is checked first
        raise ValueError(f"LZF data could not be decoded ({exc})") from None
    if o != size:
        raise ValueError(f"LZF data gave {o:,} bytes, header says {size:,}")
    if got != size or not inflate.eof:  # cannot happen: the tokens were all checked
        raise ValueError(f"LZF data did not decode to {size:,} bytes")
    return b"".join(pieces)


def _walked_starts(step, steps: bytes, at: int, end: int):
    """Starts of the tokens that begin in src[at:end], ``at`` being one, found by walkers
    (see above); None where too many blocks need Python."""
    blocks = -(-(end - at) // BLOCK)
    col = np.arange(blocks)
    first = at + BLOCK * col
    limit = np.minimum(first + BLOCK, end)
    width = (BLOCK + WARM_UP) // 2 + 2  # a walker passes its limit in this many steps (tokens have 2+ bytes)
    path = np.empty((blocks, width), np.int32 if end < 1 << 30 else np.int64)  # walker k's positions, in row k
    pos = np.maximum(first - WARM_UP, at)
    path[:, 0] = pos
    live_cols, live_limit, done = col, limit, np.empty(blocks, np.int64)
    t = 0
    while True:
        t += 1
        pos += step[pos]
        if len(pos) == blocks:
            path[:, t] = pos
        else:
            path[live_cols, t] = pos
        if t & 7 == 0 or t == width - 1:
            live = pos < live_limit
            alive = int(np.count_nonzero(live))
            if alive == 0:
                break
            if alive * 2 < len(pos):  # go on with the walkers that have not passed their limit
                done[live_cols[~live]] = t
                live_cols, pos, live_limit = live_cols[live], pos[live], live_limit[live]
    done[live_cols] = t
    # cnt: the steps a walker takes in its block; the true chain enters block k at entry[k]
    cnt = _first_at_least(path, limit, done)
    exits = path[col, cnt]
    entry = np.concatenate(([at], exits[:-1]))
    below = _first_at_least(path, entry, cnt)
    extras = None
    bad = np.flatnonzero(path[col, below] != entry)
    if len(bad) * 2 > blocks > 8:  # most walkers off the true chain: it runs beside theirs (made so, or runs)
        return None
    if bad.size:
        extras = _resolve(path, step, steps, at, bad, entry, below, cnt, limit, exits)
        if extras is None:
            return None
        if extras.size:  # true starts before their walker's path: in the rows before it, room allowing
            block = (extras - at) // BLOCK
            many = np.bincount(block, minlength=blocks)
            row = below[block] - many[block] + np.arange(len(extras)) - (np.cumsum(many) - many)[block]
            if row.min() >= 0:
                path[block, row] = extras
                below -= many
                extras = None
    taken = cnt - below
    if int(taken.sum()) >= 64 * blocks:  # long rows: a slice each
        starts = np.concatenate([row[b:c] for row, b, c in zip(path, below.tolist(), cnt.tolist(), strict=True)])
    else:
        before = np.cumsum(taken) - taken
        flat = np.arange(int(before[-1] + taken[-1]), dtype=np.int64)
        flat += np.repeat(below - before + col * width, taken)
        starts = path.ravel()[flat]
    if extras is not None:
        starts = np.insert(starts, np.searchsorted(starts, extras), extras)
    return starts.astype(np.int64, copy=False)


def _first_at_least(rows, value, hi):
    """For every row k, the first column up to hi[k] whose value is at least value[k] (rows
    are sorted; hi[k] if none is)."""
    k = np.arange(len(rows))
    lo, hi = np.zeros(len(rows), np.int64), hi.copy()
    while True:
        open_ = lo < hi
        if not open_.any():
            return lo
        mid = (lo + hi) >> 1
        ge = rows[k, mid] >= value
        hi = np.where(ge, mid, hi)
        lo = np.where(ge | ~open_, lo, mid + 1)


def _resolve(path, step, steps: bytes, at: int, bad, entry, below, cnt, limit, exits):
    """Blocks whose entry is not on their walker's path: the true chain is followed from the
    entry until it lands on the walker's path (all of them together), which sets ``below``;
    the starts it passes first are returned (sorted). Where it leaves the block without
    landing there, the next block's entry was wrong: that block, and any after it that this
    moves, is walked in Python. None when that would take more than PYTHON_STEPS steps a
    byte."""
    taken = cnt[bad] - below[bad]
    before = np.cumsum(taken) - taken
    flat = np.arange(int(before[-1] + taken[-1]), dtype=np.int64)
    flat += np.repeat(below[bad] - before + bad * path.shape[1], taken)
    on_path = np.zeros(int(limit[-1]) - at + 64, np.bool_)
    on_path[path.ravel()[flat] - at] = True
    p, lim, which = entry[bad], limit[bad], np.arange(len(bad))
    met, left = np.full(len(bad), -1, np.int64), np.empty(len(bad), np.int64)
    passed = []
    while True:
        out = p >= lim
        hit = on_path[p - at] & ~out  # (a position past the limit is another block's)
        stop = hit | out
        if stop.any():
            met[which[hit]] = p[hit]
            gone = out & ~hit
            left[which[gone]] = p[gone]
            go = ~stop
            which, p, lim = which[go], p[go], lim[go]
            if which.size == 0:
                break
        passed.append(p)
        p = p + step[p]
    extras = np.sort(np.concatenate(passed)) if passed else np.empty(0, np.int64)
    ok = met >= 0
    below[bad[ok]] = _first_at_least(path[bad[ok]], met[ok], cnt[bad[ok]])
    below[bad[~ok]] = cnt[bad[~ok]]
    moved = {k: e for k, e in zip(bad[~ok].tolist(), left[~ok].tolist(), strict=True) if e != exits[k]}
    if not moved:
        return extras
    budget = PYTHON_STEPS * (int(limit[-1]) - at)
    redone = {}
    for k in sorted(moved):
        if k not in moved:  # walked again after a block before it moved
            continue
        e = moved.pop(k)
        k += 1
        while k < len(path):
            walked, row, e = _walk_block(path[k, : cnt[k] + 1].tolist(), steps, e, int(limit[k]))
            budget -= len(walked) + cnt[k]
            if budget < 0:
                return None
            redone[k] = walked
            below[k] = cnt[k] if row < 0 else row
            moved.pop(k, None)
            if e == exits[k]:
                break
            k += 1
    extras = extras[~np.isin((extras - at) // BLOCK, list(redone))]
    return np.sort(np.concatenate((extras, np.array([p for w in redone.values() for p in w], np.int64))))


def _walk_block(path: list, steps: bytes, p: int, lim: int):
    """The true chain from p through a block whose walker visited ``path`` (sorted, up to the
    position where it left the block): (the starts it passes before it lands on the path, the
    row where it does or -1, where the chain leaves the block)."""
    walked, row = [], bisect_left(path, p)
    while p < lim:
        while path[row] < p:
            row += 1
        if path[row] == p:
            return walked, row, path[-1]
        walked.append(p)
        p += steps[p]
    return walked, -1, p


def _doubled_starts(steps: bytes, at: int, end: int) -> np.ndarray:
    """Starts of the tokens that begin in src[at:end], ``at`` being one, by pointer doubling:
    next[i] = i + token length is doubled to next^32, whose chain from ``at`` is short enough
    to walk in Python; the 31 starts between two of its links follow with one array step each.
    Where tokens are long (literal runs of 33 bytes) the chain is walked in Python."""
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


def _deflate(wide, starts, o: int, size: int, carry: int, carry_bits: int):
    """The tokens at ``starts`` (whose output begins at byte ``o``) as DEFLATE after
    ``carry_bits`` bits ``carry`` of a fixed-Huffman block: (whole bytes, the bits left over,
    how many, the output byte after them), ending inside a fixed-Huffman block again. Each
    token is one code of at most 64 bits: a back reference (two of the same distance, 255 bytes
    and the rest, where LZF's length passes DEFLATE's 258), or a literal token of at most
    HUFFMAN_LITERALS bytes between references (a code a byte). Other literal tokens, runs of
    them cut at STORED_TOKENS, become stored blocks: the first token's code ends the block and
    opens the stored one (end of block, stored header, padding to a byte, length, its
    complement, then a new fixed block's header after the bytes), the others have no code,
    and their bytes are put in as they are where the opening leaves room. Checked first: no
    more output than ``size``, no reference before the start."""
    T = _tables()
    key = wide[starts].astype(np.intp)
    key |= np.left_shift(wide[1:][starts], 8, dtype=np.intp)
    out = T["out"][key]
    out[0] += o
    ends = np.cumsum(out)  # output bytes after each token
    out[0] -= o
    if ends[-1] > size:
        raise ValueError(f"LZF data gives more than the {size:,} bytes the header says")
    special = np.flatnonzero(T["special"][key])
    literal = (key[special] & 255) < 32
    lits, longs = special[literal], special[~literal]
    if longs.size:  # three-byte references: the distance from the third byte
        d = ((key[longs] & 31) << 8 | wide[starts[longs] + 2]) + 1
    if o < NEAR:  # later tokens cannot reach before the start (distances are at most 8,192)
        near = int(np.searchsorted(ends, NEAR))
        need = T["need"][key[:near]]
        if longs.size:
            k = int(np.searchsorted(longs, near))
            need[longs[:k]] += d[:k]
        if np.any(ends[:near] < need):
            raise ValueError("LZF back reference out of range")
    if not lits.size:
        block = _aligned(T, key, longs, d if longs.size else None, out, carry, carry_bits)
        if block is not None:
            return (*block, int(ends[-1]))
    tokens = len(starts)
    values, nbits = np.empty(tokens + 1, np.uint64), np.empty(tokens + 1, np.int64)  # [0]: the carry
    values[0], nbits[0] = carry, carry_bits
    np.take(T["code"], key, out=values[1:], mode="clip")
    np.take(T["bits"], key, out=nbits[1:], mode="clip")
    if longs.size:
        (dist_v, dist_b), (len_v, len_b) = T["dist"], T["length"]
        u = longs + 1
        dv, db, lb = dist_v[d], dist_b[d], nbits[u]
        values[u] |= dv << lb.view(np.uint64)
        lb += db
        cut = np.flatnonzero(out[longs] > 258)  # 259-264: 255 bytes, then the rest (4-9) from the same distance
        if cut.size:
            rest = out[longs[cut]] - 255
            values[u[cut]] |= (len_v[rest] | dv[cut] << len_b[rest].view(np.uint64)) << lb[cut].view(np.uint64)
            lb[cut] += len_b[rest] + db[cut]
        nbits[u] = lb
    stored = np.empty(0, np.int64)
    if lits.size:
        length = out[lits]
        keep = length <= HUFFMAN_LITERALS
        joined = np.diff(lits) == 1  # literal tokens in a row (LZF's runs longer than 32 bytes)
        keep[1:] &= ~joined
        keep[:-1] &= ~joined
        more = keep & (length > 1)  # the first byte's code came with the token's
        if more.any():
            coded, left = lits[more], length[more]
            order = np.argsort(-left, kind="stable")  # longest first: the tokens with a j-th byte lead
            coded, left = coded[order], left[order]
            at, u = starts[coded], coded + 1
            v, b = values[u], nbits[u]
            lit_v, lit_b = T["lit"]
            for j in range(2, int(left[0]) + 1):
                k = int(np.searchsorted(-left, -j, "right"))  # tokens with at least j bytes
                byte = wide[at[:k] + j]
                v[:k] |= lit_v[byte] << b[:k].view(np.uint64)
                b[:k] += lit_b[byte]
            values[u], nbits[u] = v, b
        stored = lits[~keep]
    if stored.size:
        opening, pad, nbytes = _openings(stored, values, nbits, ends, out)
    ob = np.empty(tokens + 2, np.int64)  # bit offsets of the codes
    ob[0] = 0
    np.cumsum(nbits, out=ob[1:])
    total = int(ob[-1])
    ob = ob[:-1]
    # the codes (at most 64 bits each) into 64-bit words: a code is in at most two, and bits
    # of different codes never overlap, so adding is or-ing
    words = np.zeros((total >> 6) + 2, np.uint64)
    w, shift = ob >> 6, (ob & 63).view(np.uint64)
    np.add.at(words, w, values << shift)
    w += 1
    np.add.at(words, w, values >> (np.uint64(64) - shift))  # a shift by 64 gives 0
    stream = words.astype("<u8", copy=False).view(np.uint8)[: (total >> 3) + 1]
    if stored.size:  # the stored blocks' bytes, where their openings left room
        lo, hi = int(starts[stored[0]]) + 1, int(starts[stored[-1]] + 1 + out[stored[-1]])
        data = wide[lo:hi][_spans(hi - lo, starts[stored] + 1 - lo, out[stored])]
        hole = (ob[opening] + 42 + pad) >> 3
        if len(hole) <= 64:
            pieces, prev, at = [], 0, 0
            for h, k in zip(hole.tolist(), nbytes.tolist(), strict=True):
                pieces += (stream[prev:h], data[at : at + k])
                prev, at = h, at + k
            pieces.append(stream[prev:])
            stream = np.concatenate(pieces)
        else:
            full = np.empty(len(stream) + len(data), np.uint8)
            mask = _spans(len(full), hole + np.cumsum(nbytes) - nbytes, nbytes)
            full[mask] = data
            full[~mask] = stream
            stream = full
    return stream[:-1].tobytes(), int(stream[-1]), total & 7, int(ends[-1])


def _aligned(T, key, longs, d, out, carry: int, carry_bits: int):
    """Back references only, as one dynamic-Huffman block whose every reference is 24 bits
    (see _aligned_code): after an empty stored block the stream is byte-aligned, so the
    references are just bytes, three each (six for lengths past 257, 255 and the rest, if all
    are). None for a mix of the two. (whole bytes, the bits left over, how many), as _deflate."""
    header, len_code, dist_code, end_code = T["aligned"]
    split = out[longs] > 257 if longs.size else np.zeros(0, np.bool_)
    cuts = int(np.count_nonzero(split))
    if cuts and cuts != len(key):
        return None
    code = T["code24"][key]
    if longs.size:
        dc = dist_code[d] << np.uint64(11)
        code[longs] = len_code[np.where(split, 255, out[longs])] | dc
        if cuts:
            code[longs] |= (len_code[out[longs] - 255] | dc) << np.uint64(24)
    record = 6 if cuts else 3
    lanes, body = code.view(np.uint8).reshape(-1, 8), np.empty((len(code), record), np.uint8)
    for i in range(record):  # (a byte lane at a time: much quicker than one strided copy)
        body[:, i] = lanes[:, i]
    # end of the fixed block (7 bits) and a stored block's header (3), padding, length 0 and its complement
    opening = carry.to_bytes((carry_bits + 17) // 8, "little") + b"\x00\x00\xff\xff"
    tail = end_code | 2 << 9  # end of the block, then a fixed block's header
    return opening + header + body.tobytes() + bytes((tail & 255,)), tail >> 8, 4


def _openings(stored, values, nbits, ends, out):
    """Stored blocks for the literal tokens ``stored`` (runs of them in a row, cut at
    STORED_TOKENS): their codes set (an opening on each block's first token, nothing on the
    others); (the openings' code indices, their padding bits, the blocks' byte counts)."""
    values[stored + 1] = 0
    nbits[stored + 1] = 0
    edge = np.flatnonzero(np.diff(stored) != 1) + 1
    run_begin, run_end = np.concatenate(([0], edge)), np.concatenate((edge, [len(stored)]))
    pieces = (run_end - run_begin + STORED_TOKENS - 1) // STORED_TOKENS
    run = np.repeat(np.arange(len(run_begin)), pieces)
    begin = run_begin[run] + (np.arange(len(run)) - np.repeat(np.cumsum(pieces) - pieces, pieces)) * STORED_TOKENS
    end = np.minimum(begin + STORED_TOKENS, run_end[run])
    head = stored[begin]
    nbytes = ends[stored[end - 1]] - ends[head] + out[head]
    opening = head + 1
    nbits[opening] = 45  # 7 + 3 bits, 16 + 16, 3 (the padding comes next)
    # padding to a byte: the stream is byte-aligned after every stored block, so each pad
    # follows from the bits since the previous opening (or from the start, for the first)
    since = np.cumsum(nbits)[opening] - 45
    pad = np.empty(len(since), np.int64)
    pad[0] = -(since[0] + 10) & 7
    pad[1:] = (since[:-1] - since[1:]) & 7
    nbits[opening] += pad
    size = (nbytes | (nbytes ^ 0xFFFF) << 16).astype(np.uint64)
    values[opening] = size << (10 + pad).astype(np.uint64) | np.uint64(2) << (42 + pad).astype(np.uint64)
    return opening, pad, nbytes


def _spans(size: int, begin, length) -> np.ndarray:
    """A mask of ``size`` that is True in the ranges begin[i] to begin[i] + length[i] (in
    order, not overlapping): gaps and ranges repeated out of False, True, False, ..."""
    end = begin + length
    gap = begin - np.concatenate(([0], end[:-1]))
    runs = np.stack((gap, length), 1).ravel()
    flags = np.zeros(len(runs) + 1, np.bool_)
    flags[1::2] = True
    return np.repeat(flags, np.append(runs, size - int(end[-1])))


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
