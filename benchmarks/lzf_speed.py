"""LZF decoding speed (PCD binary_compressed, issue 14: at least 50 MB/s expanded), in MB/s of
output, median of --repeats runs, on four kinds of data:

* scan: an organized 640 x 480 depth-camera frame of a smooth surface (float32 x, y, z with
  millimetre depth steps, packed rgb of a smooth texture), stored column by column as PCD does,
  compressed with tests/lzf.py (liblzf's format): mostly short matches between literals;
* short matches: every token a 3-byte copy from a random distance (the worst case: the most
  tokens per output byte, copies of copies);
* incompressible: random bytes (literal runs of 32 bytes);
* runs: one value repeated (264-byte copies).

    .venv/bin/python benchmarks/lzf_speed.py [--repeats 5] [--compare-with REV]

--compare-with REV also times importers/pcd.py as it was at git revision REV, interleaved with
the current one (the same machine load for both). Not part of the test suite."""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from pointao.importers.pcd import lzf_decompress  # noqa: E402

from lzf import lzf_compress  # noqa: E402


def scan(width=640, height=480) -> bytes:
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    z = np.round((1.5 + 0.4 * np.sin(u / 60) * np.cos(v / 45) + 0.002 * u) * 1000) / 1000
    f = 525.0 * width / 640
    x, y = (u - width / 2) * z / f, (v - height / 2) * z / f
    r = (128 + 100 * np.sin(u / 40)).astype(np.uint32)
    g = (128 + 100 * np.cos(v / 30)).astype(np.uint32)
    rgb = ((r << 16) | (g << 8) | 90).astype(np.uint32).view(np.float32)
    return b"".join(c.astype("<f4").tobytes() for c in (x, y, z, rgb))


def short_matches(tokens=2_000_000) -> tuple[bytes, int]:
    rng = np.random.default_rng(14)
    head = b"\x1f" + rng.integers(0, 256, 32, dtype=np.uint8).tobytes()
    begins = 32 + 3 * np.arange(tokens)
    off = np.minimum(rng.integers(1, 8193, tokens), begins) - 1
    body = np.empty((tokens, 2), np.uint8)
    body[:, 0], body[:, 1] = (1 << 5) | (off >> 8), off & 0xFF  # length 3 (code 1), distance off + 1
    return head + body.tobytes(), 32 + 3 * tokens


def runs(size=8_000_000) -> tuple[bytes, int]:
    refs = (size - 12) // 264
    return b"\x0b" + bytes(12) + b"\xe0\xff\x00" * refs, 12 + 264 * refs


def old_decoder(rev: str):
    text = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{rev}:importers/pcd.py"], check=True, capture_output=True, text=True
    ).stdout
    text = text.replace("from .pointset import", "from pointao.importers.pointset import")
    path = Path(tempfile.mkdtemp()) / "pcd_old.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("pcd_old", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.lzf_decompress


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--compare-with", metavar="REV")
    args = ap.parse_args(argv)
    t = time.perf_counter()
    raw = scan()
    cases = {"scan": (lzf_compress(raw), len(raw))}
    print(f"scan: {len(raw):,} bytes compressed to {len(cases['scan'][0]):,} in {time.perf_counter() - t:.0f} s")
    cases["short matches"] = short_matches()
    rng = np.random.default_rng(5)
    noise = rng.integers(0, 256, 8_000_000, dtype=np.uint8).tobytes()
    cases["incompressible"] = (lzf_compress(noise), len(noise))
    cases["runs"] = runs()
    decoders = {"current": lzf_decompress}
    if args.compare_with:
        decoders[args.compare_with] = old_decoder(args.compare_with)
    print("| data | compressed | expanded | " + " | ".join(f"{k} MB/s" for k in decoders) + " |")
    print("|---|---|---|" + "---|" * len(decoders))
    for name, (comp, size) in cases.items():
        times = {k: [] for k in decoders}
        expected = None
        for _ in range(args.repeats):
            for k, decode in decoders.items():
                t = time.perf_counter()
                got = decode(comp, size)
                times[k].append(time.perf_counter() - t)
                expected = expected or got
                assert got == expected, f"{k} decodes {name} differently"
        speeds = " | ".join(f"{size / statistics.median(times[k]) / 1e6:.1f}" for k in decoders)
        print(f"| {name} | {len(comp):,} | {size:,} | {speeds} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
