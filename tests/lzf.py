"""An LZF compressor in liblzf's format, for the tests and benchmarks/lzf_speed.py (PCD
``binary_compressed``): greedy matches of 3 to 264 bytes found through the last position of
every 3-byte sequence, at most 8,192 bytes back, literal runs of at most 32 bytes. The output
is what liblzf's decoder (and PCL's) reads; the ratio is close to liblzf's, not byte for byte
the same (liblzf hashes and may miss a match this finds). Plain Python: about 1 MB/s.

Also a plain decoder, a token at a time (the reference the array decoder is tested against),
and random token streams of every kind of token."""

from __future__ import annotations

MAX_OFFSET = 1 << 13  # distance - 1 fits in 13 bits
MAX_MATCH = 264  # 2 + 7 + 255
MAX_LITERAL = 32


def _literals(out: bytearray, data: bytes, start: int, end: int) -> None:
    for i in range(start, end, MAX_LITERAL):
        run = data[i : min(i + MAX_LITERAL, end)]
        out.append(len(run) - 1)
        out += run


def lzf_compress(data: bytes, min_match: int = 3) -> bytes:
    """``min_match`` above 3 leaves the shortest matches as literals (fewer, longer tokens)."""
    data = bytes(data)
    n = len(data)
    last: dict[bytes, int] = {}  # 3-byte sequence -> the latest position it started at
    out = bytearray()
    pending = ip = 0  # literals data[pending:ip] not written yet
    while ip + 2 < n:
        key = data[ip : ip + 3]
        ref = last.get(key)
        last[key] = ip
        if ref is None or ip - ref > MAX_OFFSET:
            ip += 1
            continue
        limit = min(MAX_MATCH, n - ip)
        length = 3
        while length < limit and data[ref + length] == data[ip + length]:
            length += 1
        if length < min_match:
            ip += 1
            continue
        _literals(out, data, pending, ip)
        off = ip - ref - 1
        code = length - 2
        if code < 7:
            out += bytes(((code << 5) | (off >> 8), off & 0xFF))
        else:
            out += bytes(((7 << 5) | (off >> 8), code - 7, off & 0xFF))
        for p in range(ip + 1, min(ip + length, n - 2)):  # every position inside the match is a candidate
            last[data[p : p + 3]] = p
        ip += length
        pending = ip
    _literals(out, data, pending, n)
    return bytes(out)


def lzf_reference(src: bytes, size: int | None = None) -> bytes:
    """What LZF data ``src`` expands to, a token at a time; ValueError where it is damaged (a
    token cut at the end, a reference before the start, other than ``size`` bytes if given)."""
    out = bytearray()
    i, n = 0, len(src)
    while i < n:
        c = src[i]
        i += 1
        if c < 32:  # c + 1 literal bytes
            if i + c + 1 > n:
                raise ValueError("literal run past the end")
            out += src[i : i + c + 1]
            i += c + 1
            continue
        length = c >> 5
        if length == 7:
            if i >= n:
                raise ValueError("cut reference")
            length += src[i]
            i += 1
        if i >= n:
            raise ValueError("cut reference")
        back = ((c & 31) << 8 | src[i]) + 1
        i += 1
        if back > len(out):
            raise ValueError("reference before the start")
        for _ in range(length + 2):  # byte by byte: the copy may overlap what it writes
            out.append(out[-back])
        if size is not None and len(out) > size:
            raise ValueError("more than the size")
    if size is not None and len(out) != size:
        raise ValueError("not the size")
    return bytes(out)


def random_tokens(rng, tokens: int, literal_share: float = 0.3, long_share: float = 0.2) -> tuple[bytes, int]:
    """A valid LZF stream of ``tokens`` random tokens: literal runs of 1-32 bytes (often in a
    row), references of every length (3-264) from every distance the output allows; (the
    stream, its output size)."""
    out, size = bytearray(), 0
    for _ in range(tokens):
        if size == 0 or rng.random() < literal_share:
            k = int(rng.integers(1, 33)) if rng.random() < 0.5 else int(rng.integers(1, 8))
            out.append(k - 1)
            out += rng.integers(0, 256, k, dtype="u1").tobytes()
            size += k
            continue
        far = int(rng.integers(1, min(size, 8192 if rng.random() < 0.5 else 4) + 1))  # far or overlapping
        length = int(rng.integers(9, 265)) if rng.random() < long_share else int(rng.integers(3, 9))
        if length < 9:
            out += bytes(((length - 2) << 5 | (far - 1) >> 8, (far - 1) & 255))
        else:
            out += bytes((7 << 5 | (far - 1) >> 8, length - 9, (far - 1) & 255))
        size += length
    return bytes(out), size
