"""File readers (pure: no bpy): every variant written by the test, and every failure named."""

import functools
from pathlib import Path

import numpy as np
import pytest

from pointao.importers import ReaderError, read

from helpers import DUMP, EXTXYZ, data, need

PTS = np.array([[0.0, 1.0, 2.0], [3.5, -4.25, 5.0], [1e3, 2e-3, -7.0]])


def ply_header(fmt, n, props, crlf=False, extra=""):
    lines = ["ply", f"format {fmt} 1.0", "comment written by a test", f"element vertex {n}"]
    lines += [f"property {t} {name}" for t, name in props] + [extra] * bool(extra) + ["end_header"]
    nl = "\r\n" if crlf else "\n"
    return (nl.join(lines) + nl).encode()


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian", "binary_big_endian"])
@pytest.mark.parametrize("crlf", [False, True], ids=["lf", "crlf"])
def test_ply_formats_types_and_colours(tmp_path, fmt, crlf):
    props = [
        ("float32", "x"),
        ("float", "y"),
        ("double", "z"),
        ("uchar", "red"),
        ("uint8", "green"),
        ("uchar", "blue"),
        ("float", "intensity"),
    ]
    rgb = np.array([[255, 0, 0], [0, 128, 0], [10, 20, 30]])
    inten = np.array([0.5, 1.5, 2.5])
    head = ply_header(fmt, 3, props, crlf, extra="element face 0\nproperty list uchar int vertex_indices")
    if fmt == "ascii":
        rows = "".join(
            f"{p[0]} {p[1]} {p[2]} {c[0]} {c[1]} {c[2]} {i}\n" for p, c, i in zip(PTS, rgb, inten, strict=True)
        )
        body = rows.encode()
    else:
        o = "<" if "little" in fmt else ">"
        dt = np.dtype(
            [("x", o + "f4"), ("y", o + "f4"), ("z", o + "f8"), ("r", "u1"), ("g", "u1"), ("b", "u1"), ("i", o + "f4")]
        )
        arr = np.zeros(3, dt)
        arr["x"], arr["y"], arr["z"] = PTS.T
        arr["r"], arr["g"], arr["b"] = rgb.T
        arr["i"] = inten
        body = arr.tobytes()
    path = tmp_path / "p.ply"
    path.write_bytes(head + body)
    ps = read(path)
    np.testing.assert_allclose(ps.positions, PTS, rtol=1e-6)
    np.testing.assert_allclose(ps.attributes["intensity"], inten)
    assert ps.colors.shape == (3, 4)
    assert ps.colors[0, :3].tolist() == pytest.approx([1, 0, 0])  # sRGB 8-bit -> linear
    assert ps.colors[1, 1] == pytest.approx(((128 / 255 + 0.055) / 1.055) ** 2.4, rel=1e-5)


def test_ply_failures_name_the_problem(tmp_path):
    cases = {
        "notply.ply": b"hello\n",
        "noend.ply": b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n",
        "noxyz.ply": ply_header("ascii", 1, [("float", "a"), ("float", "b")]) + b"1 2\n",
        "short.ply": ply_header("binary_little_endian", 10, [("float", "x"), ("float", "y"), ("float", "z")])
        + b"\0" * 20,
        "words.ply": ply_header("ascii", 1, [("float", "x"), ("float", "y"), ("float", "z")]) + b"1 two 3\n",
        "badtype.ply": b"ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n1\n",
    }
    msgs = {
        "notply.ply": "signature",
        "noend.ply": "end_header",
        "noxyz.ply": "no x, y, z",
        "short.ply": "truncated",
        "words.ply": "not a number",
        "badtype.ply": "unknown property type",
    }
    for name, content in cases.items():
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(ReaderError, match=msgs[name]) as e:
            read(p)
        assert name in str(e.value)


def test_text_tables_with_and_without_headers(tmp_path):
    files = {
        "a.csv": "X,Y,Z,Intensity\n0,1,2,7\n3.5,-4.25,5,8\n1000,0.002,-7,9\n",
        "b.txt": "# comment\n0 1 2\n3.5   -4.25\t5\n1e3 2e-3 -7\n",
        "c.pts": "3\n0 1 2 7 255 0 0\n3.5 -4.25 5 8 0 255 0\n1000 0.002 -7 9 0 0 255\n",
        "d.csv": "x;y;z;radius\r\n0;1;2;0.1\r\n3.5;-4.25;5;0.2\r\n1000;0.002;-7;0.3\r\n",
        "e.xyz": "0 1 2\n3.5 -4.25 5\n1000 0.002 -7\n",  # a LIDaR .xyz table
    }
    for name, body in files.items():
        (tmp_path / name).write_text(body)
        ps = read(tmp_path / name)
        np.testing.assert_allclose(ps.positions, PTS, err_msg=name)
    assert read(tmp_path / "a.csv").attributes["intensity"].tolist() == [7, 8, 9]
    assert read(tmp_path / "c.pts").colors[2, :3].tolist() == [0, 0, 1]
    assert read(tmp_path / "d.csv").radii.tolist() == pytest.approx([0.1, 0.2, 0.3])


def test_text_failures(tmp_path):
    cases = {
        "empty.csv": ("", "empty"),
        "ragged.csv": ("x,y,z\n1,2,3\n4,5\n", "row 3 has 2 columns"),
        "two.txt": ("1 2\n3 4\n", "at least 3 columns"),
        "names.csv": ("a,b,c\n1,2,3\n", "no x, y, z"),
        "words.txt": ("1 2 3\n4 five 6\n", "not a number"),
    }
    for name, (body, msg) in cases.items():
        (tmp_path / name).write_text(body)
        with pytest.raises(ReaderError, match=msg):
            read(tmp_path / name)


def _xyz_index_by_lines(text: bytes):
    """The frame index the plain way, line by line: the reference for the streaming one."""
    lines, pos, frames = text.split(b"\n"), 0, []
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.strip():
            count = int(line)
            if i + 1 + count >= len(lines) or (i + 1 + count == len(lines) - 1 and not lines[-1]):
                return frames, "truncated"
            frames.append((pos, count))
            for j in range(i, i + count + 2):
                pos += len(lines[j]) + 1
            i += count + 2
            continue
        pos += len(line) + 1
        i += 1
    return frames, None


@pytest.mark.parametrize("seed", range(12))
def test_xyz_streaming_index_matches_the_line_by_line_one(tmp_path, monkeypatch, seed):
    from pointao.importers import xyz

    rng = np.random.default_rng(seed)
    nl = b"\r\n" if seed % 3 == 0 else b"\n"
    parts = []
    for _ in range(int(rng.integers(1, 6))):
        n = int(rng.integers(0, 7))
        parts.append(nl * int(rng.integers(0, 3)) + f"{n}".encode() + nl + b"frame" + nl)
        parts += [f"Ar {rng.normal():.3f} {rng.normal():.3f} {rng.normal():.3f}".encode() + nl for _ in range(n)]
    text = b"".join(parts)
    if seed % 4 == 1:
        text = text.rstrip(b"\r\n")  # the last line without its newline
    if seed % 5 == 2:
        text = text[: int(len(text) * 0.8)].rsplit(b"\n", 1)[0] + b"\n"  # cut inside a frame
    expected, problem = _xyz_index_by_lines(text)
    (tmp_path / "t.xyz").write_bytes(text)
    for block in (1, 2, 3, 7, 64, 1 << 24):  # frames and lines split across block boundaries
        monkeypatch.setattr(xyz, "INDEX_BLOCK", block)
        if problem:
            with pytest.raises(ReaderError, match="truncated"):
                xyz.index_frames(tmp_path / "t.xyz")
        else:
            frames, total = xyz.index_frames(tmp_path / "t.xyz")
            assert frames == expected and total == len(text), block


def test_extended_xyz_frames_lattice_properties_and_species(tmp_path):
    p = tmp_path / "traj.xyz"
    p.write_bytes(EXTXYZ.replace("\n", "\r\n").encode())
    ps = read(p)
    np.testing.assert_allclose(ps.positions, PTS)
    assert ps.frame_count == 2 and ps.metadata["frames"] == 2
    np.testing.assert_allclose(ps.metadata["lattice"], np.diag([10.0, 11.0, 12.0]))
    assert ps.metadata["time"] == "0.5"
    assert ps.metadata["species_names"] == ["Ar", "X1"]
    assert ps.attributes["species"].tolist() == [0, 0, 1]
    assert ps.radii.tolist() == pytest.approx([1.88, 1.88, 0.5])  # van der Waals for Ar, default for X1
    assert ps.attributes["fixed"].tolist() == [True, False, False]
    second = ps.load_frame(1)
    assert second.count == 2  # the atom count changes between frames
    np.testing.assert_allclose(second.positions[0], [0.5, 1.5, 2.5])


def test_plain_xyz_and_failures(tmp_path):
    (tmp_path / "w.xyz").write_text("2\nwater\nO 0 0 0\nH 0.96 0 0\n")
    ps = read(tmp_path / "w.xyz")
    assert ps.count == 2 and ps.radii.tolist() == pytest.approx([1.52, 1.10])
    (tmp_path / "t.xyz").write_text("3\ncut\nO 0 0 0\n")
    with pytest.raises(ReaderError, match="truncated"):
        read(tmp_path / "t.xyz")
    (tmp_path / "c.xyz").write_text("1\nx\nO 0 zero 0\n")
    with pytest.raises(ReaderError, match="not a number"):
        read(tmp_path / "c.xyz")


@pytest.mark.parametrize("suffix", [".lammpstrj", ".dump.gz", ".lammpstrj.bz2"])
def test_lammps_dump_frames_ids_images_strings_and_compression(tmp_path, suffix):
    import bz2
    import gzip

    raw = DUMP.replace("\n", "\r\n").encode()
    path = tmp_path / f"run{suffix}"
    path.write_bytes(
        gzip.compress(raw) if suffix.endswith(".gz") else bz2.compress(raw) if suffix.endswith(".bz2") else raw
    )
    ps = read(path)
    assert ps.frame_count == 2 and ps.metadata["timestep"] == 100
    assert ps.attributes["id"].tolist() == [1, 2, 3]  # sorted by id
    # wrapped coordinates + image flags * box lengths (10, 10, 20)
    np.testing.assert_allclose(ps.positions, [[10.5, 0.5, 0.5], [9.5, -14.5, 19.5], [1.0, 2.0, 23.0]])
    assert ps.metadata["element_names"] == ["H", "O"] and ps.attributes["element"].tolist() == [0, 0, 1]
    np.testing.assert_allclose(ps.attributes["q"], [0.4, 0.4, -0.8])
    second = ps.load_frame(1)
    assert second.count == 2 and second.metadata["timestep"] == 200
    np.testing.assert_allclose(second.positions[0], [0.6, 0.6, 0.6])


@pytest.mark.parametrize("block", [5, 14, 15, 16, 1 << 24])
@pytest.mark.parametrize("crlf", [False, True])
def test_lammps_frame_index_is_the_same_whatever_the_block_boundaries(tmp_path, monkeypatch, block, crlf):
    from pointao.importers import lammps

    text = (DUMP * 3).replace("\n", "\r\n") if crlf else DUMP * 3
    (tmp_path / "d.dump").write_bytes(text.encode())
    line_starts = [0] + [i + 1 for i, c in enumerate(text) if c == "\n"]
    expected = [i for i in line_starts if text.startswith("ITEM: TIMESTEP", i)]
    assert len(expected) == 6
    monkeypatch.setattr(lammps, "INDEX_BLOCK", block)  # markers split across block boundaries
    assert lammps.index_frames(tmp_path / "d.dump") == expected


def test_an_unforeseen_error_in_a_later_frame_is_still_one_reader_error(tmp_path, monkeypatch):
    from pointao.importers import lammps

    (tmp_path / "two.dump").write_text(DUMP)
    ps = read(tmp_path / "two.dump")
    real = lammps.read_frame

    def broken(path, offset, index, end=None):
        if index == 1:
            raise ValueError("a reader bug")
        return real(path, offset, index, end)

    monkeypatch.setattr(lammps, "read_frame", broken)
    with pytest.raises(ReaderError, match=r"two.dump: could not be read as LAMMPS \(ValueError: a reader bug\)"):
        ps.load_frame(1)
    with pytest.raises(IndexError):
        ps.load_frame(5)


def test_lammps_triclinic_scaled_coordinates_use_the_true_origin(tmp_path):
    xy, xz, yz = 1.0, -0.5, 0.25
    xlo, xhi, ylo, yhi, zlo, zhi = 0.0, 10.0, 0.0, 8.0, -2.0, 4.0
    bounds = (
        f"{xlo + min(0, xy, xz, xy + xz)} {xhi + max(0, xy, xz, xy + xz)} {xy}\n"
        f"{ylo + min(0, yz)} {yhi + max(0, yz)} {xz}\n{zlo} {zhi} {yz}\n"
    )
    body = (
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS xy xz yz pp pp pp\n"
        + bounds
        + "ITEM: ATOMS id xs ys zs\n1 0 0 0\n2 1 1 1\n"
    )
    (tmp_path / "tri.dump").write_text(body)
    ps = read(tmp_path / "tri.dump")
    np.testing.assert_allclose(ps.positions[0], [xlo, ylo, zlo])
    np.testing.assert_allclose(ps.positions[1], [xlo + 10 + xy + xz, ylo + 8 + yz, zlo + 6])
    assert ps.metadata["triclinic"]


def test_lammps_failures(tmp_path):
    cases = {
        "nots.dump": ("hello\n", "not a LAMMPS dump"),
        "cut.dump": (DUMP.split("1 1 0.5")[0], "3 atoms announced, 1 present"),
        "nocoord.dump": (
            "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
            "ITEM: ATOMS id type q\n1 1 0.5\n",
            "no coordinate columns",
        ),
        "ragged.dump": (DUMP.replace("1 1 0.5 0.5 0.5 1 0 0 H 0.4", "1 1 0.5 0.5"), "columns"),
        "garbled.dump": (
            DUMP.replace("9.5 -4.5 19.5", "9.5 -4.5 1\x01.5"),
            "atom row 3: column 'z' holds '1.x01.5', not a number",
        ),
    }
    for name, (body, msg) in cases.items():
        (tmp_path / name).write_text(body)
        with pytest.raises(ReaderError, match=msg):
            read(tmp_path / name)


@pytest.mark.parametrize(
    "name", ["simple.las", "simple.laz", "simple1_4.las", "extrabytes.las", "1_4_w_evlr.laz", "plane.laz"]
)
def test_las_and_laz_from_laspys_own_test_data(name):
    import laspy

    path = data("laspy", name)
    ps = read(path)
    ref = laspy.read(str(path))  # laspy's own full read, as the reference
    assert ps.count == len(ref.points)
    np.testing.assert_array_equal(ps.positions[:, 0], np.asarray(ref.x))
    np.testing.assert_array_equal(ps.positions[:, 2], np.asarray(ref.z))
    if "classification" in ref.point_format.dimension_names:
        np.testing.assert_array_equal(ps.attributes["classification"], np.asarray(ref.classification))
    assert ps.metadata["format"].startswith(name.split(".")[-1])
    if name == "extrabytes.las":
        extra = set(ref.point_format.extra_dimension_names)
        assert extra and extra <= set(ps.attributes)


def test_lammps_element_column_gives_van_der_waals_radii(tmp_path):
    (tmp_path / "e.dump").write_text(DUMP)
    ps = read(tmp_path / "e.dump")
    element = [ps.metadata["element_names"][c] for c in ps.attributes["element"]]
    assert element == ["H", "H", "O"]  # sorted by id
    np.testing.assert_allclose(ps.radii, [1.10, 1.10, 1.52], atol=0.01)  # Bondi; H by Rowland & Taylor


def test_las_colours_16_bit_and_8_bit_in_16_bit_fields(tmp_path):
    import laspy

    from pointao.importers.pointset import srgb_to_linear

    # laspy's own simple.las stores 8-bit values (at most 249) in the 16-bit fields, as many
    # writers do: read as 8-bit, not as near-black 16-bit
    ref = laspy.read(str(data("laspy", "simple.las")))
    ps = read(data("laspy", "simple.las"))
    assert int(np.max(ref.red)) <= 255
    np.testing.assert_allclose(ps.colors[:, 0], srgb_to_linear(np.asarray(ref.red) / 255.0), rtol=1e-6)
    assert ps.colors[:, :3].mean() > 0.1 and np.all(ps.colors[:, 3] == 1)
    header = laspy.LasHeader(point_format=3, version="1.2")
    las = laspy.LasData(header)
    las.x, las.y, las.z = np.zeros(3), np.arange(3.0), np.ones(3)
    las.red, las.green, las.blue = [65535, 32768, 0], [0, 65535, 256], [300, 0, 65535]
    las.write(str(tmp_path / "c16.las"))
    c = read(tmp_path / "c16.las").colors
    np.testing.assert_allclose(
        c[:, :3], srgb_to_linear(np.array([[65535, 0, 300], [32768, 65535, 0], [0, 256, 65535]]) / 65535.0), rtol=1e-6
    )


@pytest.mark.parametrize(
    "every_nth,crop",
    [
        (3, None),
        (1, ((637_000, 849_000, 400), (638_500, 851_000, 600))),
        (7, ((637_000, 849_000, 400), (638_500, 851_000, 600))),
    ],
)
def test_las_thinning_while_reading_matches_thinning_afterwards(monkeypatch, every_nth, crop):
    """Every Nth point inside the crop, taken chunk by chunk (small chunks here, so the stride
    has to carry over chunk boundaries), is exactly the selection made on the whole file."""
    from pointao.importers import las, read_steps

    monkeypatch.setattr(las, "CHUNK", 97)
    full = read(data("laspy", "simple.las"))
    inside = np.ones(full.count, bool)
    if crop is not None:
        inside = np.all((full.positions >= crop[0]) & (full.positions <= crop[1]), axis=1)
    expected = np.flatnonzero(inside)[::every_nth]
    assert 0 < len(expected) < full.count
    steps = read_steps(data("laspy", "simple.las"), every_nth, crop)
    fractions = []
    while True:
        try:
            fractions.append(next(steps))
        except StopIteration as done:
            thin = done.value
            break
    assert len(fractions) == -(-full.count // 97) and fractions[-1] == 1.0  # one step per chunk
    assert thin.metadata["thinned"]["points_in_file"] == full.count
    np.testing.assert_array_equal(thin.positions, full.positions[expected])
    np.testing.assert_array_equal(thin.colors, full.colors[expected])
    for k, v in full.attributes.items():
        np.testing.assert_array_equal(thin.attributes[k], v[expected])


def test_las_failures(tmp_path):
    (tmp_path / "x.las").write_bytes(b"NOPE" + b"\0" * 300)
    with pytest.raises(ReaderError, match="LASF"):
        read(tmp_path / "x.las")
    good = (data("laspy", "simple.las")).read_bytes()
    (tmp_path / "cut.las").write_bytes(good[: len(good) // 2])
    with pytest.raises(ReaderError, match="cut.las"):
        read(tmp_path / "cut.las")
    (tmp_path / "head.las").write_bytes(good[:200])
    with pytest.raises(ReaderError, match="truncated inside the LAS header"):
        read(tmp_path / "head.las")
    import struct

    damaged = bytearray(good)
    struct.pack_into("<I", damaged, 100, 14_309_380)  # one flipped byte's worth of VLR count
    (tmp_path / "vlrs.las").write_bytes(bytes(damaged))
    with pytest.raises(ReaderError, match="vlrs.las: LAS header announces 14309380 variable-length records"):
        read(tmp_path / "vlrs.las")  # refused at once (laspy alone spends minutes building them)


def lzf_compress_literal(raw: bytes) -> bytes:
    """The simplest valid LZF stream: literal runs of at most 32 bytes, plus one back
    reference so the test covers both codes."""
    out = bytearray()
    for i in range(0, len(raw), 32):
        chunk = raw[i : i + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


def test_lzf_back_references_overlap():
    # literal "ab", then a back reference of length 6 at distance 2: "abababab"
    src = bytes([1]) + b"ab" + bytes([(4 << 5) | 0, 1])
    from pointao.importers.pcd import lzf_decompress

    assert lzf_decompress(src, 8) == b"abababab"


def lzf_cases():
    """Data of every kind LZF meets: float columns of a smooth scan (short matches between
    literals), runs, random bytes, a repeated short pattern, a copy from 8,192 bytes back,
    and a mix."""
    rng = np.random.default_rng(14)
    u = np.arange(3000, dtype=np.float64)
    scan = b"".join(c.astype("<f4").tobytes() for c in (u * 0.01, np.sin(u / 50), np.round(1.5 + u / 1e4, 3)))
    runs = bytes(5000) + b"\x07" * 3000
    noise = rng.integers(0, 256, 4000, dtype=np.uint8).tobytes()
    pattern = (b"xyz" * 2000)[:5999]
    far = rng.integers(0, 256, 8192, dtype=np.uint8).tobytes()
    far += far[:300]  # a copy from the longest distance LZF has
    return {
        "scan": scan,
        "runs": runs,
        "noise": noise,
        "pattern": pattern,
        "far": far,
        "mix": scan[:3000] + runs[:2000] + noise[:1000] + pattern[:3000] + scan[3000:6000],
    }


LZF_PATHS = {
    "defaults": {},
    "every literal run stored": {"HUFFMAN_LITERALS": 0, "STORED_TOKENS": 3},  # and many blocks of few tokens
    # many walkers, little warm-up (many blocks to resolve), the bit stream carried every ~40 tokens
    "small segments": {"SEGMENT": 509, "BLOCK": 61, "WARM_UP": 9, "CHUNK": 41},
    "walked in Python": {"BLOCK": 40, "WARM_UP": 0, "PYTHON_STEPS": 10**9},  # walkers from anywhere
    "tiny chunks": {"CHUNK": 5},  # many of references only (the aligned block), carries every 5 tokens
    "pointer doubling": {"_walked_starts": lambda *args: None},  # the fallback for chains that do not merge
}


@pytest.mark.parametrize("path", LZF_PATHS)
def test_lzf_decodes_what_an_lzf_compressor_writes(monkeypatch, path):
    """Streams from a liblzf-format compressor (tests/lzf.py) decode to the original bytes
    by each of the decoder's ways: literal tokens as DEFLATE codes or stored blocks (of at
    most 3 tokens, so long runs are cut into several), small segments, blocks and chunks,
    blocks whose walker does not meet the true chain, and pointer doubling."""
    from pointao.importers import pcd

    from lzf import lzf_compress

    for name, value in LZF_PATHS[path].items():
        monkeypatch.setattr(pcd, name, value)
    for name, raw in lzf_cases().items():
        for min_match in (3, 6):
            comp = lzf_compress(raw, min_match)
            assert len(comp) < len(raw) or name == "noise", name
            assert pcd.lzf_decompress(comp, len(raw)) == raw, (name, min_match)


@functools.cache
def random_lzf_cases():
    """(stream, size, what a plain token-by-token decoder gives or None where it refuses):
    random token streams of every kind of token, compressor output, one token again and again
    (chains a few bytes apart that never meet), random bytes; each also with a byte changed,
    cut short, and with sizes one off."""
    from lzf import lzf_compress, lzf_reference, random_tokens

    rng = np.random.default_rng(21)
    repeated = [b"\x00a", b"\x20\x00", b"\xe0\xff\x00", b"\x01ab", b"\x1f" + bytes(32), b"\x40\x00"]
    cases = []
    for case in range(120):
        kind = case % 4
        size = None
        if kind == 0:
            src, size = random_tokens(rng, int(rng.integers(1, 400)), rng.random(), rng.random())
        elif kind == 1:
            raw = rng.integers(0, int(rng.integers(2, 257)), int(rng.integers(1, 2000)), dtype="u1").tobytes()
            src = lzf_compress(raw * int(rng.integers(1, 4)))
        elif kind == 2:
            src = b"\x1f" + rng.integers(0, 256, 32, dtype="u1").tobytes()
            src += repeated[case % 6] * int(rng.integers(1, 1200))
        else:
            src = rng.integers(0, 256, int(rng.integers(0, 1500)), dtype="u1").tobytes()
            size = int(rng.integers(0, 4 * len(src) + 2))
        if size is None:
            size = len(lzf_reference(src))
        tries = [(src, size), (src, size + 1), (src, max(size - 1, 0))]
        if src:
            bad = bytearray(src)
            bad[rng.integers(len(bad))] = rng.integers(256)
            tries += [(bytes(bad), size), (src[: rng.integers(len(src))], size)]
        for stream, n in tries:
            try:
                want = lzf_reference(stream, n)
            except ValueError:
                want = None
            cases.append((stream, n, want))
    return cases


@pytest.mark.parametrize("path", LZF_PATHS)
def test_lzf_matches_a_plain_decoder_on_random_streams(monkeypatch, path):
    """The array decoder gives what a plain token-by-token decoder gives, or both refuse, on
    random streams valid and damaged, by each of the decoder's ways."""
    from pointao.importers import pcd

    for name, value in LZF_PATHS[path].items():
        monkeypatch.setattr(pcd, name, value)
    for stream, size, want in random_lzf_cases():
        try:
            got = pcd.lzf_decompress(stream, size)
        except ValueError:
            got = None
        assert got == want, (stream[:40], size, len(stream))


def test_lzf_damaged_streams_are_value_errors():
    from pointao.importers.pcd import lzf_decompress

    from lzf import lzf_compress

    raw = lzf_cases()["mix"]
    comp = lzf_compress(raw)
    cases = {
        "cut in a token": (comp[:-1], len(raw)),
        "one byte short": (comp, len(raw) + 1),
        "one byte over": (comp, len(raw) - 1),
        "reference before the start": (b"\x20\x05", 3),
        "literal past the end": (b"\x05ab", 6),
        "cut reference": (b"\x00a\xe0\x01", 10),
    }
    for name, (src, size) in cases.items():
        with pytest.raises(ValueError, match="LZF"):
            lzf_decompress(src, size)
            pytest.fail(name)
    rng = np.random.default_rng(3)
    for _ in range(300):  # random damage: the original bytes or a ValueError, never anything else
        bad = bytearray(comp)
        bad[rng.integers(len(bad))] = rng.integers(256)
        try:
            got = lzf_decompress(bytes(bad), len(raw))
        except ValueError:
            continue
        assert len(got) == len(raw)


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
def test_pcd_modes_packed_rgb_count_and_organized(tmp_path, mode):
    n = 4  # an organized 2 x 2 cloud with one NaN hole
    xyz = np.array([[0, 1, 2], [3.5, -4.25, 5], [np.nan, np.nan, np.nan], [1000, 0.002, -7]], np.float32)
    rgb = np.array([0xFF0000, 0x00FF00, 0, 0x0000FF], np.uint32)
    normal = np.arange(12, dtype=np.float32).reshape(4, 3)
    head = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb normal\nSIZE 4 4 4 4 4\nTYPE F F F F F\n"
        f"COUNT 1 1 1 1 3\nWIDTH 2\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {mode}\n"
    ).encode()
    rgbf = rgb.view(np.float32)
    if mode == "ascii":
        body = "".join(
            f"{p[0]} {p[1]} {p[2]} {np.format_float_scientific(c, unique=True)} {v[0]} {v[1]} {v[2]}\n"
            for p, c, v in zip(xyz, rgbf, normal, strict=True)
        ).encode()
    elif mode == "binary":
        body = np.column_stack([xyz, rgbf[:, None], normal]).astype("<f4").tobytes()
    else:
        raw = (
            b"".join(a.astype("<f4").tobytes() for a in (xyz[:, 0], xyz[:, 1], xyz[:, 2], rgbf))
            + normal.astype("<f4").tobytes()
        )
        comp = lzf_compress_literal(raw)
        body = np.array([len(comp), len(raw)], "<u4").tobytes() + comp
    (tmp_path / "c.pcd").write_bytes(head + body)
    ps = read(tmp_path / "c.pcd")
    assert ps.count == 4 and (ps.metadata["width"], ps.metadata["height"]) == (2, 2)
    np.testing.assert_allclose(ps.positions[[0, 1, 3]], xyz[[0, 1, 3]], rtol=1e-6)
    assert np.isnan(ps.positions[2]).all()  # the hole stays a hole (the importer drops it)
    np.testing.assert_allclose(ps.colors[[0, 1, 3], :3], np.eye(3), atol=1e-6)
    np.testing.assert_allclose(ps.attributes["normal"], normal)


def test_pcd_packed_rgba_as_unsigned_fields(tmp_path):
    from pointao.importers.pointset import srgb_to_linear

    n = 3000
    rng = np.random.default_rng(5)
    rgba = rng.integers(0, 256, (n, 4)).astype(np.uint32)
    packed = (rgba[:, 3] << 24) | (rgba[:, 0] << 16) | (rgba[:, 1] << 8) | rgba[:, 2]
    rec = np.empty(n, [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgba", "<u4")])
    rec["x"], rec["y"], rec["z"], rec["rgba"] = *rng.normal(size=(3, n)).astype(np.float32), packed
    head = (
        "VERSION 0.7\nFIELDS x y z rgba\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"
        f"WIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA binary\n"
    ).encode()
    (tmp_path / "a.pcd").write_bytes(head + rec.tobytes())
    ps = read(tmp_path / "a.pcd")
    assert ps.stored_positions.dtype == np.float32  # float32 fields stay float32
    np.testing.assert_array_equal(ps.stored_positions[:, 1], rec["y"])
    np.testing.assert_allclose(ps.colors[:, :3], srgb_to_linear(rgba[:, :3] / 255.0), rtol=1e-6)
    np.testing.assert_allclose(ps.colors[:, 3], rgba[:, 3] / 255.0, rtol=1e-6)


def test_pcd_failures(tmp_path):
    cases = {
        "nodata.pcd": (b"FIELDS x y z\nSIZE 4 4 4\n", "DATA"),
        "cut.pcd": (b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 10\nDATA binary\n" + b"\0" * 12, "truncated"),
        "lzf.pcd": (
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA binary_compressed\n"
            + np.array([3, 12], "<u4").tobytes()
            + b"\x40\x05\x01",
            "damaged",
        ),
        "noxyz.pcd": (b"FIELDS a b c\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA ascii\n1 2 3\n", "no x, y, z"),
    }
    for name, (body, msg) in cases.items():
        (tmp_path / name).write_bytes(body)
        with pytest.raises(ReaderError, match=msg):
            read(tmp_path / name)


def test_gsd_written_by_the_gsd_package(tmp_path):
    """Files written by HOOMD's own gsd package: frames, types, defaults from frame 0."""
    gsd_hoomd = need("gsd.hoomd")
    path = tmp_path / "run.gsd"
    with gsd_hoomd.open(str(path), "w") as traj:
        f = gsd_hoomd.Frame()
        f.particles.N = 3
        f.particles.position = PTS.astype(np.float32)
        f.particles.types = ["Ar", "bead"]
        f.particles.typeid = [0, 1, 1]
        f.configuration.box = [10, 11, 12, 0, 0, 0]
        traj.append(f)
        g = gsd_hoomd.Frame()
        g.particles.N = 2
        g.particles.position = np.array([[1, 1, 1], [2, 2, 2]], np.float32)
        g.particles.diameter = [0.4, 0.6]
        g.configuration.step = 50
        traj.append(g)
    ps = read(path)
    np.testing.assert_allclose(ps.positions, PTS, rtol=1e-6)
    assert ps.frame_count == 2 and ps.metadata["type_names"] == ["Ar", "bead"]
    assert ps.radii.tolist() == pytest.approx([1.88, 0.5, 0.5])  # van der Waals for Ar, 0.5 default
    assert ps.metadata["box"][:3] == [10, 11, 12]
    second = ps.load_frame(1)
    assert second.count == 2 and second.metadata["step"] == 50
    assert second.radii.tolist() == pytest.approx([0.2, 0.3])


def test_gsd_failures(tmp_path):
    (tmp_path / "x.gsd").write_bytes(b"\0" * 300)
    with pytest.raises(ReaderError, match="magic"):
        read(tmp_path / "x.gsd")
    (tmp_path / "y.gsd").write_bytes(b"\1" * 10)
    with pytest.raises(ReaderError, match="too short"):
        read(tmp_path / "y.gsd")


def test_e57_scans_with_poses_and_invalid_points(tmp_path):
    pye57 = need("pye57")
    path = tmp_path / "two.e57"
    e = pye57.E57(str(path), mode="w")
    n = 5
    data = {
        "cartesianX": np.arange(n, dtype=float),
        "cartesianY": np.zeros(n),
        "cartesianZ": np.ones(n),
        "cartesianInvalidState": np.array([0, 0, 2, 0, 0], np.int8),
    }
    e.write_scan_raw(
        data, name="a", rotation=np.array([0.7071068, 0, 0, 0.7071068]), translation=np.array([10.0, 0, 0])
    )
    e.write_scan_raw(
        {k: v.copy() for k, v in data.items()}, name="b", rotation=np.array([1.0, 0, 0, 0]), translation=np.zeros(3)
    )
    e.close()
    ps = read(path)
    assert ps.count == 8 and ps.metadata["scans"] == 2  # one invalid point dropped per scan
    np.testing.assert_allclose(ps.positions[:4], [[10, 0, 1], [10, 1, 1], [10, 3, 1], [10, 4, 1]], atol=1e-5)
    np.testing.assert_allclose(ps.positions[4:, 0], [0, 1, 3, 4])
    assert ps.attributes["scan"].tolist() == [0] * 4 + [1] * 4
    (tmp_path / "bad.e57").write_bytes(b"ASTM-E57" + b"\0" * 100)
    with pytest.raises(ReaderError, match="bad.e57"):
        read(tmp_path / "bad.e57")


@pytest.mark.parametrize(
    "text_mode,byte_order", [(True, "="), (False, "<"), (False, ">")], ids=["ascii", "binary-le", "binary-be"]
)
def test_ply_written_by_the_plyfile_package(tmp_path, text_mode, byte_order):
    plyfile = need("plyfile")
    vertex = np.array(
        [(0.0, 1.0, 2.0, 10, 20, 30, 0.5), (3.5, -4.25, 5.0, 40, 50, 60, 1.5), (1000.0, 0.002, -7.0, 70, 80, 90, 2.5)],
        dtype=[
            ("x", "f8"),
            ("y", "f8"),
            ("z", "f8"),
            ("red", "u1"),
            ("green", "u1"),
            ("blue", "u1"),
            ("quality", "f4"),
        ],
    )
    face = np.array([([0, 1, 2],)], dtype=[("vertex_indices", "i4", (3,))])
    el = plyfile.PlyElement.describe(vertex, "vertex")
    fe = plyfile.PlyElement.describe(face, "face")
    path = tmp_path / "third_party.ply"
    plyfile.PlyData([el, fe], text=text_mode, byte_order=byte_order, comments=["from plyfile"]).write(str(path))
    ps = read(path)
    np.testing.assert_allclose(ps.positions, PTS)
    np.testing.assert_allclose(ps.attributes["quality"], [0.5, 1.5, 2.5])
    assert ps.colors.shape == (3, 4)


@pytest.mark.parametrize("byte_order", ["<", ">"])
def test_ply_float32_fast_path_keeps_the_stored_values(tmp_path, byte_order):
    plyfile = need("plyfile")
    n = 5003  # not a multiple of the 1,024-point rows the bounds and offsets work in
    rng = np.random.default_rng(7)
    v = np.empty(
        n,
        [
            ("x", "f4"),
            ("y", "f4"),
            ("z", "f4"),
            ("red", "u1"),
            ("green", "u1"),
            ("blue", "u1"),
            ("alpha", "u1"),
            ("temperature", "f4"),
        ],
    )
    xyz = (rng.normal(size=(n, 3)) * [1000, 1, 1e-3] + [6e5, 0, 0]).astype(np.float32)
    v["x"], v["y"], v["z"] = xyz.T
    rgba = rng.integers(0, 256, (n, 4)).astype(np.uint8)
    v["red"], v["green"], v["blue"], v["alpha"] = rgba.T
    v["temperature"] = np.arange(n)
    plyfile.PlyData([plyfile.PlyElement.describe(v, "vertex")], byte_order=byte_order).write(str(tmp_path / "f.ply"))
    ps = read(tmp_path / "f.ply")
    assert ps.stored_positions.dtype == np.float32 and ps.stored_positions.flags.c_contiguous
    np.testing.assert_array_equal(ps.stored_positions, xyz)
    np.testing.assert_array_equal(ps.positions, xyz.astype(np.float64))  # widened on demand, same values
    from pointao.importers.pointset import column_bounds, srgb_to_linear

    lo, hi = column_bounds(ps.stored_positions)
    np.testing.assert_array_equal(lo, xyz.min(0))
    np.testing.assert_array_equal(hi, xyz.max(0))
    np.testing.assert_allclose(ps.colors[:, :3], srgb_to_linear(rgba[:, :3] / 255.0), rtol=1e-6)
    np.testing.assert_allclose(ps.colors[:, 3], rgba[:, 3] / 255.0, rtol=1e-6)  # alpha is linear
    np.testing.assert_array_equal(ps.attributes["temperature"], np.arange(n, dtype=np.float32))


def test_messages_in_the_users_words(tmp_path):
    """A cut LAS/LAZ and a folder named like a file: no library exception text."""
    from pointao.importers import read_steps

    src = Path(__file__).parent / "data" / "laspy"
    (tmp_path / "dir.las").mkdir()
    (tmp_path / "cut.las").write_bytes((src / "simple.las").read_bytes()[:20000])
    (tmp_path / "cut.laz").write_bytes((src / "simple.laz").read_bytes()[:9000])
    for name, words in (("dir.las", "is a folder"), ("cut.las", "ends before"), ("cut.laz", "ends before")):
        for how in (read, lambda p: list(read_steps(p))):
            with pytest.raises(ReaderError) as err:
                how(tmp_path / name)
            msg = str(err.value)
            assert msg.startswith(name) and words in msg, msg
            assert "Error" not in msg and "buffer" not in msg, msg
