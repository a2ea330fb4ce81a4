"""An LZF compressor in liblzf's format, for the tests and benchmarks/lzf_speed.py (PCD
``binary_compressed``): greedy matches of 3 to 264 bytes found through the last position of
every 3-byte sequence, at most 8,192 bytes back, literal runs of at most 32 bytes. The output
is what liblzf's decoder (and PCL's) reads; the ratio is close to liblzf's, not byte for byte
the same (liblzf hashes and may miss a match this finds). Plain Python: about 1 MB/s."""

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
