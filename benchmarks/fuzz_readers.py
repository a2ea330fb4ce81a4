"""Fuzzing benchmark of every point reader (issue 14): mutated copies of the real test files,
each read in a forked child under a memory cap and a time limit, and classified.

    .venv/bin/python benchmarks/fuzz_readers.py [--per-reader 3000] [--jobs 2] [--seed 14]
        [--memory-gb 2] [--timeout 10] [--readers las,laz,...] [--keep DIR] [--report FILE.md]

Mutations: bit flips (half of them in the first 512 bytes, where the headers are), byte
inserts and deletes, cuts, splices of two seeds of the same reader, and header-field attacks
on every count and size (binary fields set to 0, 1, -1, 2^31, 2^32-1, 2^63 and sizes near
the file's; numbers in text headers and in E57's XML replaced by extreme ones). E57 pages'
checksums are recomputed after a mutation, so the readers get past their CRC check; a text
format's compressed variants are mutated before or after compression, and some get a
decompression bomb appended (a second gzip/bzip2/xz stream of blank lines).

The reads run in-process in the child (POINTAO_ISOLATE=0): what the checks let through to
lazrs, e57 and pye57 shows up here as a crash, instead of being contained by the child
process the readers use in Blender and the CLI. E57 inputs alternate between pye57 and the
bundled e57 package. Classes: points (read, every frame loaded), ReaderError, other
exception (anything but a ReaderError escaping importers.read), crash (killed by a signal),
hang (over the time limit), over memory (MemoryError, or an allocation failure abort).
Every input that was not 'points' or a clean ReaderError (a wrapped one included) is saved with --keep.

Needs tools/fetch_test_data.py's files in tests/data. Not part of the test suite."""

from __future__ import annotations

import argparse
import bz2
import gzip
import lzma
import os
import random
import re
import resource
import select
import signal
import struct
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
os.environ["POINTAO_ISOLATE"] = "0"

from pointao.importers import ReaderError, read, reader_for  # noqa: E402

sys.path.insert(0, str(ROOT / "tests"))
from hostile import e57_with_xml, e57_xml, fix_e57_pages  # noqa: E402  (E57 pages and their checksums)

CLASSES = ("points", "ReaderError", "other exception", "crash", "hang", "over memory")
MAX_SEED = 400_000  # bytes: bigger real files make a read take most of a second


# ------------------------------------------------------------------------------ seeds
def seeds(work: Path) -> dict[str, list[Path]]:
    """Real files per reader row (LAS and LAZ apart: LAZ goes through lazrs), plus text,
    compressed and .npy seeds written from real points."""
    rows: dict[str, list[Path]] = {}
    for p in sorted(DATA.glob("*/*")):
        if not p.is_file() or not 0 < p.stat().st_size <= MAX_SEED or p.parent.name == "hostile":
            continue
        mod = reader_for(p)
        if mod is None:
            continue
        name = mod.__name__.rsplit(".", 1)[-1]
        name = "laz" if p.suffix.lower() == ".laz" else name
        rows.setdefault(name, []).append(p)
    pts = read(DATA / "laspy" / "simple.las")
    xyz = pts.positions[:200]
    work.mkdir(parents=True, exist_ok=True)
    text = {
        "a.csv": "x,y,z,intensity\n" + "".join(f"{a:.3f},{b:.3f},{c:.3f},{i}\n" for i, (a, b, c) in enumerate(xyz)),
        "b.pts": f"{len(xyz)}\n" + "".join(f"{a:.2f} {b:.2f} {c:.2f} 7 255 0 0\n" for a, b, c in xyz),
        "c.txt": "".join(f"{a:.3f}\t{b:.3f}\t{c:.3f}\n" for a, b, c in xyz),
    }
    for name, body in text.items():
        (work / name).write_text(body)
        rows.setdefault("text", []).append(work / name)
    for name, codec in (("a.csv.gz", gzip), ("b.pts.bz2", bz2), ("c.txt.xz", lzma)):
        (work / name).write_bytes(codec.compress(text[name.split(".")[0] + "." + name.split(".")[1]].encode()))
        rows["text"].append(work / name)
    for src, codec, ext in (
        (DATA / "mdanalysis" / "five.xyz", gzip, ".gz"),
        (DATA / "mdanalysis" / "WIN_wat.lammpstrj", lzma, ".xz"),
    ):
        if src.exists():
            out = work / (src.name + ext)
            out.write_bytes(codec.compress(src.read_bytes()))
            rows["xyz" if src.suffix == ".xyz" else "lammps"].append(out)
    for k, arr in enumerate(
        (xyz.astype(np.float32), np.column_stack([xyz, np.full(len(xyz), 0.1)]), xyz[:20].astype(np.int32))
    ):
        np.save(work / f"p{k}.npy", arr)
        rows.setdefault("npy", []).append(work / f"p{k}.npy")
    return rows


# ------------------------------------------------------------------------------ mutations
EXTREME = (0, 1, 2**31 - 1, 2**31, 2**32 - 1, 2**63 - 1, 2**64 - 1, 2**40, 255, 65535)
EXTREME_TEXT = (
    "-1",
    "0",
    "1",
    "4294967295",
    "2147483648",
    "99999999999",
    "18446744073709551615",
    "1e308",
    "nan",
    "-2147483649",
    "200000000",
)
NUMBER = re.compile(rb"-?\d+(\.\d+)?([eE][+-]?\d+)?")


def binary_fields(row: str, data: bytes) -> list[tuple[int, str]]:
    """(offset, struct code) of every count and size a format's binary header holds."""
    if row in ("las", "laz") and len(data) >= 375:
        f = [
            (94, "<H"),
            (96, "<I"),
            (100, "<I"),
            (104, "<B"),
            (105, "<H"),
            (107, "<I"),
            (111, "<I"),
            (227, "<Q"),
            (235, "<Q"),
            (243, "<I"),
            (247, "<Q"),
        ]
        header, to_points, n_vlrs = struct.unpack_from("<HII", data, 94)
        at = header
        for _ in range(min(n_vlrs, 8)):  # every VLR's length, and the laszip record's fields
            if at + 54 > len(data):
                break
            f.append((at + 20, "<H"))
            if data[at + 2 : at + 16] == b"laszip encoded":
                f += [(at + 54 + k, c) for k, c in ((12, "<I"), (16, "<q"), (24, "<q"), (32, "<H"), (36, "<H"))]
            at += 54 + struct.unpack_from("<H", data, at + 20)[0]
        if row == "laz" and to_points + 8 <= len(data):
            f.append((to_points, "<q"))
            table = struct.unpack_from("<q", data, to_points)[0]
            if 0 < table and table + 8 <= len(data):
                f += [(table, "<I"), (table + 4, "<I")]
        if len(data) >= 247:
            evlr = struct.unpack_from("<Q", data, 235)[0]
            if 0 < evlr and evlr + 60 <= len(data):
                f.append((evlr + 20, "<Q"))
        return f
    if row == "gsd" and len(data) >= 256:
        f = [(8, "<Q"), (16, "<Q"), (24, "<Q"), (32, "<Q"), (40, "<I"), (44, "<I")]
        index, count = struct.unpack_from("<QQ", data, 8)
        for k in range(min(count, 64)):
            at = index + 32 * k
            if at + 32 <= len(data):
                f += [(at, "<Q"), (at + 8, "<Q"), (at + 16, "<q"), (at + 24, "<I"), (at + 28, "<H"), (at + 30, "<B")]
        return f
    if row == "e57" and len(data) >= 48:
        return [(8, "<I"), (12, "<I"), (16, "<Q"), (24, "<Q"), (32, "<Q"), (40, "<Q")]
    return []


def attack_field(rng, row, data: bytes) -> bytearray:
    out = bytearray(data)
    fields = binary_fields(row, data)
    if fields and rng.random() < 0.7:
        at, code = rng.choice(fields)
        width = struct.calcsize(code)
        lo, hi = (
            (-(2 ** (8 * width - 1)), 2 ** (8 * width - 1) - 1) if code[-1].islower() else (0, 2 ** (8 * width) - 1)
        )
        value = rng.choice(EXTREME + (len(data), len(data) - 1, len(data) + 1, len(data) // 2, -1, -(2**31)))
        value = min(max(value, lo), hi) if rng.random() < 0.5 else value % (hi - lo + 1) + lo
        struct.pack_into(code, out, at, value)
        if row == "e57":
            fix_e57_pages(out, [at // 1024])
        return out
    if row == "e57" and len(data) >= 48:  # a number in the XML (recordCount, fileOffset, minimum, maximum, ...)
        _, xml = e57_xml(data)
        hits = list(NUMBER.finditer(xml))
        if hits:
            m = rng.choice(hits)
            return e57_with_xml(data, xml[: m.start()] + rng.choice(EXTREME_TEXT).encode() + xml[m.end() :])
        return out
    head = bytes(data[:4096])  # text headers: PLY/PCD counts, XYZ count lines, LAMMPS items
    hits = list(NUMBER.finditer(head))
    if not hits:
        return out
    m = rng.choice(hits)
    return bytearray(head[: m.start()] + rng.choice(EXTREME_TEXT).encode() + head[m.end() :] + data[4096:])


def mutate(rng: random.Random, row: str, data: bytes, other: bytes) -> tuple[str, bytearray]:
    kind = rng.choice(("flip", "flip", "insert", "delete", "splice", "field", "field"))
    out = bytearray(data)
    n = len(out)
    if kind == "flip":
        for _ in range(rng.choice((1, 1, 2, 4, 8))):
            at = rng.randrange(min(n, 512)) if rng.random() < 0.5 else rng.randrange(n)
            out[at] ^= 1 << rng.randrange(8)
    elif kind == "insert":
        at = rng.randrange(n + 1)
        what = (
            bytes([rng.randrange(256)]) * rng.randrange(1, 64)
            if rng.random() < 0.5
            else rng.randbytes(rng.randrange(1, 64))
        )
        out[at:at] = what
    elif kind == "delete":
        if rng.random() < 0.5:
            del out[rng.randrange(1, n) :]  # a cut
        else:
            at = rng.randrange(n)
            del out[at : at + rng.randrange(1, 256)]
    elif kind == "splice":
        out = bytearray(data[: rng.randrange(n + 1)] + other[rng.randrange(len(other) + 1) :])
    else:
        out = attack_field(rng, row, data)
    if row == "e57" and kind != "field" and rng.random() < 0.8 and len(out) >= 1024:
        fix_e57_pages(out)  # past the checksum, to the parsers
    if not out:
        out = bytearray(b"\0")
    return kind, out


CODECS = {".gz": gzip, ".bz2": bz2, ".xz": lzma}
BOMBS: dict = {}


def bomb(ext: str) -> bytes:
    """A second compressed stream of 64 MB of blank lines (a few KB compressed)."""
    if ext not in BOMBS:
        import zlib

        c = {
            ".gz": lambda: zlib.compressobj(9, zlib.DEFLATED, 31),
            ".bz2": lambda: bz2.BZ2Compressor(9),
            ".xz": lzma.LZMACompressor,
        }[ext]()
        BOMBS[ext] = b"".join(c.compress(b"\n" * (1 << 24)) for _ in range(4)) + c.flush()
    return BOMBS[ext]


def make_input(rng, row, seed: Path, others: list[Path]) -> tuple[str, bytes]:
    raw = seed.read_bytes()
    other = rng.choice(others).read_bytes()
    codec = CODECS.get(seed.suffix)
    if codec is None:
        kind, out = mutate(rng, row, raw, other)
        return kind, bytes(out)
    r = rng.random()
    if r < 0.1:
        return "bomb", raw + bomb(seed.suffix)
    if r < 0.55:  # mutate what is inside, then compress again
        inner = codec.decompress(raw)
        kind, out = mutate(rng, row, inner, inner)
        return kind + " (inside)", codec.compress(bytes(out))
    kind, out = mutate(rng, row, raw, other)
    return kind + " (compressed)", bytes(out)


# ------------------------------------------------------------------------------ running
def classify(path: Path) -> str:
    """In the child: read, load every frame (up to 50), touch the arrays."""
    try:
        ps = read(path)
        for i in range(1, min(ps.frame_count, 50)):
            ps.load_frame(i)
        with np.errstate(all="ignore"):  # the harness's own sum of damaged values: no warning of ours
            float(np.asarray(ps.stored_positions, np.float64).sum())
        return "points"
    except ReaderError as exc:
        if isinstance(exc.__cause__, MemoryError) or "not enough memory" in exc.problem:
            return "over memory\t" + exc.problem
        cause = exc.__cause__
        return "ReaderError\t" + (f"[{type(cause).__name__}] " if cause is not None else "") + exc.problem
    except MemoryError:
        return "over memory\tMemoryError"
    except BaseException as exc:  # a PanicException is a BaseException
        return f"other exception\t{type(exc).__name__}: {str(exc)[:300]}"


class Slot:
    """One concurrent child: its input file, its stderr file, its pipe."""

    def __init__(self, work: Path, k: int):
        self.dir = work / f"slot{k}"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.err = self.dir / "stderr"
        self.pid = None

    def start(self, name: str, data: bytes, memory: int):
        for old in self.dir.glob("input*"):
            old.unlink()
        self.path = self.dir / ("input" + name)
        self.path.write_bytes(data)
        self.data = data
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child
            try:
                os.close(r)
                fd = os.open(self.err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
                os.dup2(fd, 2)
                null = os.open(os.devnull, os.O_WRONLY)
                os.dup2(null, 1)
                resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
                result = classify(self.path)
            except BaseException as exc:
                result = f"other exception\t{type(exc).__name__}: {exc}"
            os.write(w, result.encode("utf-8", "replace")[:4000])
            os._exit(0)
        os.close(w)
        self.pid, self.pipe, self.t0 = pid, r, time.monotonic()

    def finish(self, timeout: float):
        """(class, detail, seconds, peak RSS in MB, stderr bytes) once the child is done."""
        left = max(self.t0 + timeout - time.monotonic(), 0)
        ready, _, _ = select.select([self.pipe], [], [], left)
        text = os.read(self.pipe, 4096).decode("utf-8", "replace") if ready else None
        if text is None:
            os.kill(self.pid, signal.SIGKILL)
        _, status, usage = os.wait4(self.pid, 0)
        seconds = time.monotonic() - self.t0
        os.close(self.pipe)
        self.pid = None
        noise = self.err.read_bytes()[:2000] if self.err.exists() else b""
        rss = usage.ru_maxrss / 1024
        if text is None:
            return "hang", f"over {timeout:g} s", seconds, rss, noise
        if os.WIFSIGNALED(status) or not text:
            sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else 0
            if b"memory allocation of" in noise:
                return "over memory", f"native allocation failure (signal {sig})", seconds, rss, noise
            name = signal.Signals(sig).name if sig else f"exit {os.WEXITSTATUS(status)}"
            return "crash", name + ": " + noise.decode("utf-8", "replace").strip()[-200:], seconds, rss, noise
        cls, _, detail = text.partition("\t")
        return cls, detail, seconds, rss, noise


def fuzz_row(row, files, args, slots, memory, base_rss, notes):
    """Run one reader's inputs; (counts, wrapped, stderr, slowest, peak MB, seconds, seeds)."""
    rng = random.Random(f"{args.seed}-{row}")
    counts = dict.fromkeys(CLASSES, 0)
    stats = {"wrapped": 0, "noisy": 0, "slowest": 0.0, "biggest": 0.0}
    t_row = time.monotonic()
    weights = [1.0 if f.stat().st_size <= 64_000 else 0.15 for f in files]  # big seeds: slow reads
    queue, running = list(range(args.per_reader)), []

    def collect(slot, meta):
        cls, detail, seconds, rss, noise = slot.finish(args.timeout)
        cls = cls if cls in counts else "other exception"
        counts[cls] += 1
        stats["slowest"], stats["biggest"] = max(stats["slowest"], seconds), max(stats["biggest"], rss - base_rss)
        if noise.strip():
            stats["noisy"] += 1
            notes.append((row, "stderr", meta[1], f"{seconds:.2f} s", noise.decode("utf-8", "replace")[-200:]))
        wrapped = cls == "ReaderError" and detail.startswith("[")
        if wrapped:
            stats["wrapped"] += 1
            notes.append((row, "wrapped", meta[1], f"{seconds:.2f} s", detail[:200]))
        if cls not in ("points", "ReaderError") or seconds > 1.0 or wrapped:
            notes.append((row, cls, meta[1], f"{seconds:.2f} s", detail[:200]))
            if args.keep:
                args.keep.mkdir(parents=True, exist_ok=True)
                label = "wrapped" if wrapped else cls.replace(" ", "_")
                name = f"{row}-{meta[0]:05d}-{label}{slot.path.name[5:]}"
                (args.keep / name).write_bytes(slot.data)

    while queue or running:
        while queue and len(running) < len(slots):
            i = queue.pop(0)
            seed = rng.choices(files, weights)[0]
            kind, data = make_input(rng, row, seed, files)
            slot = next(s for s in slots if s.pid is None)
            name = "".join(seed.suffixes[-2:]) if seed.suffix in CODECS else seed.suffix
            library = ""
            if row == "e57":  # alternate the two E57 libraries (the child inherits this)
                library = "e57" if i % 2 else "pye57"
                os.environ["POINTAO_E57_READER"] = library
            slot.start(name, data, memory)
            running.append((slot, (i, f"{kind} of {seed.name}" + (f" ({library})" if library else ""))))
        collect(*running.pop(0))
    return (
        counts,
        stats["wrapped"],
        stats["noisy"],
        stats["slowest"],
        stats["biggest"],
        time.monotonic() - t_row,
        len(files),
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    # 3,000 a reader: about 20 minutes on a loaded two-core machine; docs/benchmarks/fuzz.md has
    # the 10,000 a reader (--per-reader 10000, about an hour there)
    ap.add_argument("--per-reader", type=int, default=3_000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--memory-gb", type=float, default=2.0)
    ap.add_argument("--timeout", type=float, default=10.0)
    ap.add_argument("--readers", help="comma-separated rows (default: all)")
    ap.add_argument("--keep", type=Path, help="folder for the inputs not read cleanly (wrapped errors too)")
    ap.add_argument("--report", type=Path, help="write the Markdown table here")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="pointao-fuzz-"))
    rows = seeds(work / "seeds")
    if args.readers:
        rows = {k: v for k, v in rows.items() if k in args.readers.split(",")}
    memory = int(args.memory_gb * (1 << 30))
    base_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    slots = [Slot(work, k) for k in range(args.jobs)]
    table, notes, started = {}, [], time.monotonic()
    for row, files in rows.items():
        table[row] = result = fuzz_row(row, files, args, slots, memory, base_rss, notes)
        counts, wrapped, noisy, slowest, biggest, seconds, _ = result
        print(
            f"{row:7s} {args.per_reader:6d} inputs  "
            + "  ".join(f"{k} {v}" for k, v in counts.items())
            + f"  (wrapped {wrapped}, stderr {noisy}, slowest {slowest:.2f} s, +{biggest:.0f} MB, "
            f"{seconds:.0f} s)",
            flush=True,
        )
    report = render(table, notes, args, time.monotonic() - started)
    print(report)
    if args.report:
        args.report.write_text(report)
    return 0


def render(table, notes, args, total) -> str:
    lines = [
        "| reader | seeds | inputs | " + " | ".join(CLASSES) + " | wrapped | stderr | slowest | peak MB | minutes |",
        "|---" * (len(CLASSES) + 8) + "|",
    ]
    for row, (counts, wrapped, noisy, slowest, biggest, seconds, n_seeds) in table.items():
        lines.append(
            f"| {row} | {n_seeds} | {sum(counts.values()):,} | "
            + " | ".join(f"{counts[c]:,}" for c in CLASSES)
            + f" | {wrapped} | {noisy} | {slowest:.2f} s | {biggest:.0f} | {seconds / 60:.1f} |"
        )
    lines.append("")
    lines.append(
        f"{total / 60:.1f} minutes, --per-reader {args.per_reader} --jobs {args.jobs} --seed {args.seed} "
        f"--memory-gb {args.memory_gb:g} --timeout {args.timeout:g}"
    )
    if notes:
        lines += ["", "| reader | class | input | time | detail |", "|---|---|---|---|---|"]
        for row, cls, what, seconds, detail in notes[:300]:
            lines.append(f"| {row} | {cls} | {what} | {seconds} | {detail.replace('|', '/')} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
