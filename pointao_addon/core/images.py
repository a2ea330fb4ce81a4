"""Small image helpers without bpy: linear -> sRGB, PNG writing, side-by-side grids."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    x = np.clip(np.nan_to_num(np.asarray(x, np.float64)), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def to_uint8(image: np.ndarray, srgb: bool = True, alpha_linear: bool = True) -> np.ndarray:
    """Float image (H x W, H x W x 3 or H x W x 4, row 0 = top) to 8-bit."""
    img = np.asarray(image, np.float64)
    if img.ndim == 2:
        img = img[..., None]
    out = np.empty(img.shape, np.float64)
    c = min(img.shape[2], 3)
    out[..., :c] = linear_to_srgb(img[..., :c]) if srgb else np.clip(np.nan_to_num(img[..., :c]), 0, 1)
    if img.shape[2] == 4:
        out[..., 3] = np.clip(np.nan_to_num(img[..., 3]), 0, 1)
    return np.round(out * 255).astype(np.uint8)


def write_png(path, pixels: np.ndarray) -> None:
    """Write an 8-bit H x W, H x W x 3 or H x W x 4 array (row 0 = top) as PNG."""
    px = np.ascontiguousarray(pixels, np.uint8)
    if px.ndim == 2:
        px = px[..., None]
    h, w, c = px.shape
    colour_type = {1: 0, 3: 2, 4: 6}[c]
    raw = b"".join(b"\x00" + px[y].tobytes() for y in range(h))

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, colour_type, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_bytes(png)


def read_png(path) -> np.ndarray:
    """Read an 8-bit, non-interlaced grey, RGB or RGBA PNG (for tests and figures)."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG file"
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + n]
        if kind == b"IHDR":
            w, h, _, ctype = struct.unpack(">IIBB", body[:10])
            c = {0: 1, 2: 3, 6: 4}[ctype]
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * c)
    out = np.zeros((h, w * c), np.int32)
    prev = np.zeros(w * c, np.int32)
    for y in range(h):
        kind, line = raw[y, 0], raw[y, 1:].astype(np.int32)
        if kind == 0:
            cur = line
        elif kind == 2:
            cur = (line + prev) & 255
        else:  # Sub, Average, Paeth run left to right
            cur = line.copy()
            for x in range(w * c):
                a = cur[x - c] if x >= c else 0
                b = prev[x]
                if kind == 1:
                    pred = a
                elif kind == 3:
                    pred = (a + b) // 2
                else:
                    ul = prev[x - c] if x >= c else 0
                    p = a + b - ul
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - ul)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else ul)
                cur[x] = (cur[x] + pred) & 255
        out[y] = cur
        prev = cur
    return out.astype(np.uint8).reshape(h, w, c)


def side_by_side(images, gap: int = 4, fill: int = 255) -> np.ndarray:
    """Horizontal strip of equally tall uint8 images."""
    h = max(im.shape[0] for im in images)
    c = max(im.shape[2] for im in images)
    parts = []
    for i, im in enumerate(images):
        if im.shape[2] < c:
            im = np.concatenate([im, np.full(im.shape[:2] + (c - im.shape[2],), 255, np.uint8)], axis=2)
        parts.append(im)
        if i < len(images) - 1:
            parts.append(np.full((h, gap, c), fill, np.uint8))
    return np.concatenate(parts, axis=1)
