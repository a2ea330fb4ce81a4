"""The hostile-file corpus of issue 14: small files that once took a reader (or the process)
down, each with the words its one-line error must hold.

    .venv/bin/python tests/hostile.py        # (re)writes tests/data/hostile/ (about 2 minutes)

The files are committed; the few big ones (megabytes, quick to make) are built by
``build_big`` when the test runs. Everything here is written from scratch with laspy, pye57
and the standard library: nothing comes from the fetched test data. tests/data/hostile/fuzz/
holds inputs benchmarks/fuzz_readers.py found (copied there by hand, kept as they were)."""

from __future__ import annotations

import bz2
import gzip
import lzma
import struct
import sys
import zlib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent / "data" / "hostile"

# name -> words the one-line error holds
EXPECTED = {
    "laz_chunk_count.laz": "chunk table announces 4,294,967,295 chunks",
    "laz_chunk_offset.laz": "chunk table is at byte",
    "laz_items.laz": "LAZ record is damaged",
    "laz_chunk_size.laz": "chunks of 2,147,483,648 points",
    "las14_evlr_count.las": "4,294,967,295 extended records",
    "las14_evlr_length.las": "truncated inside extended record 1",
    "las_points.las": "truncated: 200,000,000 points announced, 10 present",
    "las_vlr_length.las": "variable-length record 1 of 1",
    "e57_record_count.e57": "announces 2,000,000,000 points",
    "e57_record_count_2e7.e57": "announces 20,000,000 points",
    "e57_xml_length.e57": "E57 header is damaged",
    "e57_doctype.e57": "document type",
    "e57_page_checksum.e57": "the file is damaged: an E57 page checksum does not match (the page at byte 0)",
    "pcd_usize.pcd": "expands to 3,000,000,000 bytes",
    "pcd_points.pcd": "truncated",
    "bomb.csv.gz": "expands to more than 64 times",
    "bomb.txt.bz2": "expands to more than 64 times",
    "bomb_count_blank.xyz.xz": "expands to more than 64 times",
    "bomb.dump.xz": "expands to more than 64 times",
    "bomb.lammpstrj.bz2": "expands to more than 64 times",
    "lammps_negative_atoms.lammpstrj": "NUMBER OF ATOMS is -1",
    "npy_negative_shape.npy": "shape (-1, 3)",
    "npy_huge_shape.npy": "truncated",
    "npy_header_length.npy": "header is damaged",
    "gsd_index.gsd": "truncated inside the index",
    "ply_faces_count.ply": "truncated",
    # causes the first fuzzing rounds found (their inputs were not kept then): written again by hand
    "ply_ascii_property_twice.ply": "element 'vertex' names a property twice",  # was read: x from the 4th column
    "ply_list_type.ply": "bad list property",
    "pcd_vector_x.pcd": "PCD header is damaged (FIELDS x y z, COUNT [2, 1, 1])",
    "pcd_vector_rgb.pcd": "PCD header is damaged (FIELDS x y z rgb, COUNT [1, 1, 1, 2])",
    "pcd_width_nan.pcd": "PCD header lacks FIELDS, SIZE, TYPE, POINTS or DATA",
    "xyz_properties_zero.xyz": "a column count out of range in Properties=species:S:1:pos:R:0",
    "xyz_properties_huge.xyz": "a column count out of range in Properties=species:S:1:pos:R:100000000000000000000",
}
# tests/data/hostile/fuzz/ inputs whose error once was a library's words wrapped in one line
# (importers._unforeseen); the others there need only a one-line error that is not wrapped
EXPECTED_FUZZ = {
    "xyz-00734-wrapped.xyz": "frame 1: column 'molid' holds an integer too large for 64 bits",
    "e57-01756-wrapped.e57": "E57 XML declares a character encoding that cannot be read (unknown encoding: UTF-1)",
    "gsd-08997-wrapped.gsd": "frame 1: no particles/position for 490 particles",  # its positions are characters
    "gsd-09390-wrapped.gsd": None,  # read: its type ids are characters, so they count as missing
}
# built when the test runs (megabytes)
EXPECTED_BIG = {
    "e57_deep_xml.e57": "nests deeper than 64 levels",
    "ply_faces_first.ply": None,  # 8 M one-byte face rows before the vertices: read, quickly
    "pcd_lzf_bomb.pcd": "expands to more than 64 times",
}


# ------------------------------------------------------------------------------ E57 pages
def _crc32c_table():
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


CRC32C = _crc32c_table()


def crc32c(data: bytes) -> int:
    c = 0xFFFFFFFF
    for x in data:
        c = CRC32C[(c ^ x) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF


def fix_e57_pages(data: bytearray, pages=None) -> bytearray:
    """The CRC-32C (big-endian) at the end of every 1,024-byte page (or of ``pages``) redone."""
    for p in range(len(data) // 1024) if pages is None else pages:
        at = p * 1024
        if at + 1024 <= len(data):
            data[at + 1020 : at + 1024] = struct.pack(">I", crc32c(bytes(data[at : at + 1020])))
    return data


def e57_xml(data: bytes):
    """(physical offset, logical bytes) of an E57 file's XML section."""
    at, length = struct.unpack_from("<QQ", data, 24)
    out, pos = bytearray(), at
    while len(out) < length and pos < len(data):
        end = pos - pos % 1024 + 1020
        out += data[pos : min(end, pos + length - len(out))]
        pos = end + 4
    return at, bytes(out)


def e57_with_xml(data: bytes, xml: bytes) -> bytearray:
    """The file with its XML section (which ends the file) replaced from the same offset, its
    length and the file's length updated, every page's checksum redone."""
    at, _ = e57_xml(data)
    out, k = bytearray(data[:at]), 0
    while k < len(xml) or len(out) % 1024:
        room = 1020 - len(out) % 1024
        chunk = xml[k : k + room]
        k += len(chunk)
        out += chunk + (b"\0" * (room - len(chunk)) if k >= len(xml) else b"")
        if len(out) % 1024 == 1020:
            out += b"\0\0\0\0"
    struct.pack_into("<Q", out, 16, len(out))  # the physical length
    struct.pack_into("<Q", out, 32, len(xml))
    return fix_e57_pages(out)


# ------------------------------------------------------------------------------ bases
def tiny_las(path: Path, version="1.2", fmt=3, evlr=False, compressed=False):
    import laspy

    header = laspy.LasHeader(point_format=fmt, version=version)
    header.scales, header.offsets = [0.01] * 3, [0.0] * 3
    las = laspy.LasData(header)
    las.x, las.y, las.z = np.arange(10.0), np.arange(10.0) * 2, np.arange(10.0) * 3
    if evlr:
        from laspy.vlrs.vlrlist import VLRList

        las.evlrs = VLRList([laspy.VLR("pointao", 1, "test", b"x" * 16)])
    las.write(str(path), laz_backend=laspy.LazBackend.Lazrs if compressed else None)
    return bytearray(path.read_bytes())


def tiny_e57(path: Path) -> bytes:
    import pye57

    e = pye57.E57(str(path), mode="w")
    e.write_scan_raw({"cartesianX": np.arange(10.0), "cartesianY": np.zeros(10), "cartesianZ": np.ones(10)})
    e.close()
    return path.read_bytes()


def bomb(codec, head: bytes, body: bytes, count: int) -> bytes:
    """``head`` then ``count`` copies of ``body``, compressed in pieces (nothing that big in memory)."""
    c = {
        gzip: lambda: zlib.compressobj(9, zlib.DEFLATED, 31),
        bz2: lambda: bz2.BZ2Compressor(9),
        lzma: lzma.LZMACompressor,
    }[codec]()
    piece = body * max(1, (1 << 24) // len(body))
    parts, left = [c.compress(head)], count
    while left > 0:
        k = min(left, (1 << 24) // len(body))
        parts.append(c.compress(piece[: k * len(body)]))
        left -= k
    return b"".join(parts) + c.flush()


# ------------------------------------------------------------------------------ the corpus
def build(folder: Path = HERE):
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / "_base"
    tmp.mkdir(exist_ok=True)
    out = {}

    laz = tiny_las(tmp / "b.laz", compressed=True)
    to_points = struct.unpack_from("<I", laz, 96)[0]
    table = struct.unpack_from("<q", laz, to_points)[0]
    f = bytearray(laz)
    struct.pack_into("<I", f, table + 4, 0xFFFFFFFF)  # the chunk count after the table's version
    out["laz_chunk_count.laz"] = f
    f = bytearray(laz)
    struct.pack_into("<q", f, to_points, len(laz) + 10_000)
    out["laz_chunk_offset.laz"] = f
    f = bytearray(laz)
    at = struct.unpack_from("<H", laz, 94)[0]  # the one VLR: laszip's
    struct.pack_into("<H", f, at + 54 + 32, 0)  # no items
    out["laz_items.laz"] = f
    f = bytearray(laz)
    struct.pack_into("<I", f, at + 54 + 12, 2**31)  # the chunk size: lazrs allocated 2 GB and aborted
    out["laz_chunk_size.laz"] = f

    las14 = tiny_las(tmp / "b14.las", version="1.4", fmt=6, evlr=True)
    f = bytearray(las14)
    struct.pack_into("<I", f, 243, 0xFFFFFFFF)  # the EVLR count, after the EVLR start (235)
    out["las14_evlr_count.las"] = f
    f = bytearray(las14)
    evlr = struct.unpack_from("<Q", f, 235)[0]
    struct.pack_into("<Q", f, evlr + 20, 2**40)
    out["las14_evlr_length.las"] = f
    las = tiny_las(tmp / "b.las")
    f = bytearray(las)
    struct.pack_into("<I", f, 107, 200_000_000)
    out["las_points.las"] = f
    f = bytearray(las[:227]) + bytearray(54) + las[227:]  # a VLR claiming 65,535 bytes
    struct.pack_into("<II", f, 96, struct.unpack_from("<I", las, 96)[0] + 54, 1)
    struct.pack_into("<H", f, 227 + 20, 65535)
    out["las_vlr_length.las"] = f

    e57 = tiny_e57(tmp / "b.e57")
    _, xml = e57_xml(e57)
    out["e57_record_count.e57"] = e57_with_xml(e57, xml.replace(b'recordCount="10"', b'recordCount="2000000000"'))
    out["e57_record_count_2e7.e57"] = e57_with_xml(e57, xml.replace(b'recordCount="10"', b'recordCount="20000000"'))
    f = bytearray(e57)
    struct.pack_into("<Q", f, 32, 1 << 40)
    out["e57_xml_length.e57"] = fix_e57_pages(f, [0])
    f = bytearray(e57)
    f[100] ^= 0x55  # a point's byte in the binary section (page 0), the page's checksum left as it was
    out["e57_page_checksum.e57"] = f
    out["e57_doctype.e57"] = e57_with_xml(
        e57, xml.replace(b"<e57Root", b'<!DOCTYPE e [<!ENTITY a "aaaa">]><e57Root', 1)
    )

    head = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary_compressed\n"
    out["pcd_usize.pcd"] = head + struct.pack("<II", 10, 3_000_000_000) + bytes(10)
    out["pcd_points.pcd"] = (
        head.replace(b"POINTS 2", b"POINTS 2000000000").replace(b"WIDTH 2", b"WIDTH 2000000000")
        + struct.pack("<II", 4, 24)
        + bytes(4)
    )

    out["bomb.csv.gz"] = bomb(gzip, b"x,y,z\n", b"0,0,0\n", 11_000_000)  # 64 MB
    out["bomb.txt.bz2"] = bomb(bz2, b"0 0 0\n", b"\n", 1 << 28)  # 256 MB
    out["bomb_count_blank.xyz.xz"] = bomb(lzma, b"3\n", b"\n", 1 << 27)  # an XYZ count line, then blank lines
    out["bomb.dump.xz"] = bomb(lzma, b"ITEM: TIMESTEP\n0\n", b"\n", 1 << 27)
    out["bomb.lammpstrj.bz2"] = bomb(bz2, b"ITEM: TIMESTEP\n0\n", b"\n", 1 << 28)

    out["lammps_negative_atoms.lammpstrj"] = (
        b"ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n-1\nITEM: BOX BOUNDS pp pp pp\n"
        b"0 1\n0 1\n0 1\nITEM: ATOMS id type x y z\n"
    )
    np.save(tmp / "a.npy", np.zeros((5, 3)))
    npy = (tmp / "a.npy").read_bytes()
    out["npy_negative_shape.npy"] = npy.replace(b"(5, 3)", b"(-1,3)")
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 3)})
    out["npy_huge_shape.npy"] = buf.getvalue() + bytes(120)
    f = bytearray(npy)
    struct.pack_into("<H", f, 8, 60000)
    out["npy_header_length.npy"] = f
    gsd = bytearray(256)
    struct.pack_into("<QQQQQII", gsd, 0, 0x65DF65DF65DF65DF, 256, 1 << 40, 512, 16, 1, 2 << 16)
    gsd[48:53] = b"test\0"
    gsd[112:118] = b"hoomd\0"
    out["gsd_index.gsd"] = gsd
    out["ply_faces_count.ply"] = (
        b"ply\nformat binary_little_endian 1.0\nelement face 4000000000\n"
        b"property list uchar int vertex_indices\nelement vertex 1\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n"
    ) + bytes(16)
    out.update(first_round_causes())
    for name, data in out.items():
        (folder / name).write_bytes(bytes(data))
    for p in tmp.iterdir():
        p.unlink()
    tmp.rmdir()
    return sorted(out)


def first_round_causes() -> dict[str, bytes]:
    """Small text files with the header faults of the first fuzzing rounds' wrapped messages
    (docs/benchmarks/fuzz.md), whose inputs were not kept."""
    xyz_ply = b"property float x\nproperty float y\nproperty float z\n"
    pcd = b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n0 0 0\n1 1 1\n"
    extxyz = b'2\nProperties=species:S:1:pos:R:3 Lattice="1 0 0 0 1 0 0 0 1"\nH 0 0 0\nH 1 1 1\n'
    return {
        "ply_ascii_property_twice.ply": b"ply\nformat ascii 1.0\nelement vertex 2\n"
        + xyz_ply
        + b"property float x\nend_header\n0 0 0 7\n1 1 1 9\n",
        "ply_list_type.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 1\n"
        + xyz_ply
        + b"element face 1\nproperty list uchar nonsense vertex_indices\nend_header\n"
        + bytes(12)
        + b"\x01"
        + bytes(4),
        "pcd_vector_x.pcd": pcd.replace(b"COUNT 1 1 1", b"COUNT 2 1 1"),
        "pcd_vector_rgb.pcd": b"FIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 2\nWIDTH 2\nHEIGHT 1\n"
        b"POINTS 2\nDATA ascii\n0 0 0 1 1\n1 1 1 1 1\n",
        "pcd_width_nan.pcd": pcd.replace(b"WIDTH 2", b"WIDTH nan").replace(b"POINTS 2\n", b""),
        "xyz_properties_zero.xyz": extxyz.replace(b"pos:R:3", b"pos:R:0"),
        "xyz_properties_huge.xyz": extxyz.replace(b"pos:R:3", b"pos:R:100000000000000000000"),
    }


def build_big(folder: Path) -> dict[str, Path]:
    """The big hostile files (a few MB each, made in well under a second each)."""
    folder.mkdir(parents=True, exist_ok=True)
    e57 = (HERE / "e57_record_count.e57").read_bytes()
    _, xml = e57_xml(e57)
    at = xml.index(b"<data3D")
    deep = xml[:at] + b"<a>" * 200_000 + b"</a>" * 200_000 + xml[at:]
    files = {"e57_deep_xml.e57": bytes(e57_with_xml(e57, deep))}
    n = 8_000_000
    files["ply_faces_first.ply"] = (
        (
            b"ply\nformat binary_little_endian 1.0\nelement face %d\n"
            b"property list uchar int vertex_indices\nelement vertex 3\nproperty float x\n"
            b"property float y\nproperty float z\nend_header\n" % n
        )
        + bytes(n)
        + np.arange(9, dtype="<f4").tobytes()
    )
    refs = 10_000_000 * 12 // 264  # 120 MB of float32 x, y, z from 1.4 MB of LZF: zeros, then references
    lzf = b"\x0b" + bytes(12) + b"\xe0\xff\x00" * refs  # 12 literal bytes; 264 bytes from distance 1, again and again
    points = (12 + refs * 264) // 12
    lzf_head = (
        f"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {points}\nHEIGHT 1\nPOINTS {points}\n"
        "DATA binary_compressed\n"
    ).encode()
    files["pcd_lzf_bomb.pcd"] = lzf_head + struct.pack("<II", len(lzf), points * 12) + lzf
    paths = {}
    for name, data in files.items():
        (folder / name).write_bytes(data)
        paths[name] = folder / name
    return paths


if __name__ == "__main__":
    print("\n".join(build()))
    sys.exit(0)
