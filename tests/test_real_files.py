"""The readers on real files from other projects' own test data (tools/fetch_test_data.py):
MDAnalysis (LAMMPS, XYZ, GSD), pypcd4 (PCD), Assimp (PLY), the e57 package (E57), ASE
(extended XYZ) and gsd. Each check is a property the file itself pins down: the same cloud in
two encodings reads the same, coordinates agree with the file's other coordinate columns,
atoms lie in their cell, a broken file gets the message that names its problem."""

from __future__ import annotations

import numpy as np
import pytest

from pointao.importers import ReaderError, read

from helpers import DATA, data, missing, need


def all_frames(ps):
    return [ps] + [ps.load_frame(i) for i in range(1, ps.frame_count)]


# ------------------------------------------------------------------ LAMMPS (MDAnalysis)
def test_lammps_triclinic_atoms_lie_in_their_cell():
    ps = read(data("mdanalysis", "albite_triclinic.dump"))
    h, origin = ps.metadata["box_matrix"], ps.metadata["box_origin"]
    assert ps.metadata["triclinic"] and ps.count == 17
    assert h[0, 1] != 0 and h[0, 2] != 0 and h[1, 2] != 0  # all three tilt factors
    frac = np.linalg.solve(h, (ps.positions - origin).T).T
    assert frac.min() >= 0 and frac.max() < 1  # inside the tilted cell, not just its bounding box


def test_lammps_wrapped_coordinates_match_the_files_scaled_and_unwrapped_columns():
    ps = read(data("mdanalysis", "spce_all_coords.lammpstrj.bz2"))
    assert ps.metadata["coordinates"] == "wrapped" and ps.count == 4500 and ps.frame_count == 11
    for fr in (ps, ps.load_frame(10)):
        h, origin = fr.metadata["box_matrix"], fr.metadata["box_origin"]
        a = fr.attributes
        scaled = np.column_stack([a["xs"], a["ys"], a["zs"]])
        np.testing.assert_allclose(origin + scaled @ h.T, fr.positions, atol=3e-4)  # 6 digits in the dump
        unwrapped = np.column_stack([a["xu"], a["yu"], a["zu"]])
        images = np.linalg.solve(h, (unwrapped - fr.positions).T).T
        np.testing.assert_allclose(images, np.round(images), atol=1e-4)  # whole box lengths apart
        assert np.all(np.diff(a["id"]) > 0)  # sorted by atom id


@pytest.mark.parametrize(
    "kind,cols,unwrapped",
    [("xs", ("xs", "ys", "zs"), False), ("xu", ("xu", "yu", "zu"), True), ("xsu", ("xsu", "ysu", "zsu"), True)],
)
def test_lammps_each_coordinate_kind_of_a_real_dump_gives_the_same_atoms(tmp_path, kind, cols, unwrapped):
    """The real dump cut down to one coordinate kind (the test writes the cut file): scaled
    coordinates go through the box, unwrapped ones keep the periodic images."""
    import bz2

    src = data("mdanalysis", "spce_all_coords.lammpstrj.bz2")
    full = read(src)
    lines = bz2.open(src, "rt").read().splitlines()
    names = lines[8].split()[2:]
    keep = [names.index(c) for c in ("id", "type", *cols)]
    out = lines[:8] + ["ITEM: ATOMS id type " + " ".join(cols)]
    out += [" ".join(line.split()[k] for k in keep) for line in lines[9 : 9 + full.count]]
    (tmp_path / "cut.lammpstrj").write_text("\n".join(out) + "\n")
    cut = read(tmp_path / "cut.lammpstrj")
    assert cut.metadata["coordinates"] == {"xs": "scaled", "xu": "unwrapped", "xsu": "scaled unwrapped"}[kind]
    a = full.attributes
    expected = np.column_stack([a["xu"], a["yu"], a["zu"]]) if unwrapped else full.positions
    np.testing.assert_allclose(cut.positions, expected, atol=3e-4)  # 6 digits in the dump


def test_lammps_image_flags_unwrap_and_extra_columns_are_kept():
    path = data("mdanalysis", "image_vf.lammpstrj")
    frames = all_frames(read(path))
    assert len(frames) == 3
    # the file's own columns, parsed here by hand: unwrapped = x + image x box (box 0..10)
    lines = path.read_text().splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS")]
    moved = 0
    for fr, i in zip(frames, starts, strict=True):
        names = lines[i].split()[2:]
        rows = np.array([line.split() for line in lines[i + 1 : i + 1 + fr.count]], float)
        rows = rows[np.argsort(rows[:, names.index("id")])]
        x = rows[:, [names.index(c) for c in ("x", "y", "z")]]
        image = rows[:, [names.index(c) for c in ("ix", "iy", "iz")]]
        np.testing.assert_allclose(fr.positions, x + 10.0 * image)
        moved += int(np.count_nonzero(image))
        assert {"mol", "type", "q", "vx", "vy", "vz", "fx", "fy", "fz"} <= set(fr.attributes)
    assert moved > 10  # the later frames do cross the periodic boundaries
    extra = read(data("mdanalysis", "additional_columns.lammpstrj"))
    assert {"q", "p"} <= set(extra.attributes) and extra.count == 10


def test_lammps_crlf_and_bz2_copies_of_one_trajectory_read_the_same():
    a = read(data("mdanalysis", "WIN_wat.lammpstrj"))  # CRLF line ends
    b = read(data("mdanalysis", "wat.lammpstrj.bz2"))
    assert a.frame_count == b.frame_count == 3
    for fa, fb in zip(all_frames(a), all_frames(b), strict=True):
        np.testing.assert_array_equal(fa.positions, fb.positions)
        assert fa.metadata["timestep"] == fb.metadata["timestep"]


def test_lammps_without_coordinates_says_so():
    with pytest.raises(ReaderError, match="no coordinate columns") as e:
        read(data("mdanalysis", "spce_no_coords.lammpstrj.bz2"))
    assert "spce_no_coords.lammpstrj.bz2" in str(e.value)


def test_lammps_frames_follow_ids_across_timesteps():
    ps = read(data("mdanalysis", "chain_dump_1.lammpstrj"))
    frames = all_frames(ps)
    assert len(frames) == 6 and all(f.count == 22 for f in frames)
    for f in frames:
        np.testing.assert_array_equal(f.attributes["id"], frames[0].attributes["id"])
    steps = [f.metadata["timestep"] for f in frames]
    assert steps == sorted(steps) and len(set(steps)) == 6


# ------------------------------------------------------------------ XYZ, extended XYZ
def test_xyz_trajectory_plain_and_bz2_read_the_same():
    a, b = read(data("mdanalysis", "2r9r-1b.xyz")), read(data("mdanalysis", "2r9r-1b.xyz.bz2"))
    assert a.frame_count == b.frame_count == 10 and a.count == 1284
    for fa, fb in zip(all_frames(a), all_frames(b), strict=True):
        np.testing.assert_array_equal(fa.positions, fb.positions)
    last = a.load_frame(9)
    assert not np.array_equal(last.positions, a.positions)  # the frames differ
    assert a.radii is not None and np.all(a.radii > 0)


def test_xyz_small_files():
    five = read(data("mdanalysis", "five.xyz"))
    assert five.count == 5 and five.metadata["species_names"] == ["A", "B", "C", "D"]
    species = dict(zip(five.metadata["species_names"], range(4), strict=True))
    radius = {k: five.radii[five.attributes["species"] == v][0] for k, v in species.items()}
    assert radius["A"] == 0.5  # not an element: the default radius
    assert radius["C"] == pytest.approx(1.70, abs=0.01)  # carbon's van der Waals radius (Bondi)
    mini = read(data("mdanalysis", "mini.xyz"))
    assert mini.count == 3


def test_extended_xyz_with_comma_lattice_and_string_columns():
    ps = read(data("ase", "opls_structure_ext.xyz"))
    lat = ps.metadata["lattice"]
    assert lat.shape == (3, 3)
    np.testing.assert_allclose(lat[0], [1.9838361957031476, -0.37522461830636145, 5.650097382739071])
    assert ps.metadata["species_names"] == ["C", "H", "O"]
    assert ps.metadata["type_names"] == ["CT", "HC", "O"]  # a string column becomes categories
    np.testing.assert_array_equal(ps.attributes["molid"], [1, 1, 1])
    o = ps.metadata["species_names"].index("O")
    np.testing.assert_allclose(ps.positions[ps.attributes["species"] == o][0], [0.80383462, 0.61006197, 1.47212225])
    assert ps.radii[ps.attributes["species"] == ps.metadata["species_names"].index("H")][0] < ps.radii[0]


# ------------------------------------------------------------------ HOOMD GSD
@pytest.mark.parametrize("name", ["example.gsd", "example_bonds.gsd", "example_longer.gsd"])
def test_gsd_version_1_files_match_the_gsd_package(name):
    gsd_hoomd = need("gsd.hoomd")
    path = data("mdanalysis", name)
    ps = read(path)
    with gsd_hoomd.open(str(path), "r") as traj:
        assert ps.frame_count == len(traj)
        for i in sorted({0, len(traj) - 1}):
            ref, ours = traj[i], (ps if i == 0 else ps.load_frame(i))
            np.testing.assert_array_equal(ours.positions, ref.particles.position.astype(np.float64))
            np.testing.assert_array_equal(ours.attributes["typeid"], ref.particles.typeid)
            assert ours.metadata["type_names"] == list(ref.particles.types)


def test_gsd_with_another_schema_is_refused():
    with pytest.raises(ReaderError, match="not hoomd"):
        read(data("gsd", "test_gsd_v1.gsd"))


# ------------------------------------------------------------------ PCD (pypcd4)
def test_pcd_ascii_binary_and_compressed_encodings_read_the_same():
    ref = read(data("pypcd4", "ascii.pcd"))
    assert ref.count == 213 and ref.colors is not None
    for name in ("binary.pcd", "binary_compressed.pcd"):
        ps = read(data("pypcd4", name))
        np.testing.assert_allclose(ps.positions, ref.positions, atol=1e-6)  # ascii has 5 digits
        np.testing.assert_array_equal(ps.colors, ref.colors)  # packed rgb: exact
    padded = read(data("pypcd4", "ascii_with_underscore.pcd"))  # '_' is padding, not data
    np.testing.assert_allclose(padded.positions, ref.positions, atol=1e-6)
    assert "_" not in padded.attributes


def test_pcd_count_above_one_and_organized_clouds():
    multi = read(data("pypcd4", "ascii_multi_count.pcd"))
    assert multi.attributes["intensity"].shape == (8, 4)
    np.testing.assert_allclose(multi.attributes["intensity"][1], 0.2)
    org = read(data("pypcd4", "ascii_organized.pcd"))
    packed = read(data("pypcd4", "binary_compressed_organized.pcd"))
    assert (org.metadata["width"], org.metadata["height"]) == (4, 2)
    np.testing.assert_allclose(packed.positions, org.positions, atol=1e-6)


def test_pcd_without_points_and_broken_headers():
    assert read(data("pypcd4", "ascii_with_empty_points.pcd")).count == 0
    with pytest.raises(ReaderError, match="empty"):
        read(data("pypcd4", "ascii_empty.pcd"))
    with pytest.raises(ReaderError, match="ascii_invalid_header.pcd: .*DATA"):
        read(data("pypcd4", "ascii_invalid_header.pcd"))


# ------------------------------------------------------------------ PLY (Assimp)
def test_ply_ascii_and_binary_cubes_hold_the_same_corners():
    a, b = read(data("assimp", "cube.ply")), read(data("assimp", "cube_binary.ply"))  # float32 aliases
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    for ps in (a, b):
        assert ps.count == 8
        np.testing.assert_array_equal(np.unique(ps.positions, axis=0), corners)


def test_ply_colours_normals_and_lists_in_the_vertex_element():
    fc = read(data("assimp", "float-color.ply"))  # float colours with alpha
    np.testing.assert_array_equal(fc.colors, np.tile([0, 0, 1, 1], (3, 1)))
    pts = read(data("assimp", "points.ply"))  # uchar colours, normals after them
    assert {"nx", "ny", "nz"} <= set(pts.attributes)
    assert set(np.unique(pts.colors[:, :3])) <= {0.0, 1.0}
    lists = read(data("assimp", "issue623.ply"))  # a list declared in the vertex element
    assert lists.count == 24 and {"nx", "ny", "nz"} <= set(lists.attributes)
    np.testing.assert_allclose(
        np.linalg.norm(np.column_stack([lists.attributes[k] for k in ("nx", "ny", "nz")]), axis=1), 1, atol=1e-5
    )
    wuson = read(data("assimp", "Wuson.ply"))  # a header line that is not a keyword
    assert wuson.count == 11184 and {"s", "t"} <= set(wuson.attributes)


def test_ply_truncated_and_empty_files_are_named():
    with pytest.raises(ReaderError, match=r"pond.0.ply: file is truncated: 70051 vertices announced, 70048 present"):
        read(data("assimp", "pond.0.ply"))
    with pytest.raises(ReaderError, match="empty.ply: file is empty"):
        read(data("assimp", "empty.ply"))


# ------------------------------------------------------------------ E57 (e57 package)
def test_e57_scans_read_with_their_fields():
    pye57 = need("pye57")
    bunny = read(data("e57", "bunnyFloat.e57"))
    assert bunny.count == 30571 and np.isfinite(bunny.positions).all()
    assert np.ptp(bunny.positions, axis=0).max() < 0.3  # the Stanford bunny, in metres
    path = data("e57", "pipeSpherical.e57")
    ps = read(path)
    e57 = pye57.E57(str(path))
    raw, header = e57.read_scan_raw(0), e57.get_header(0)
    np.testing.assert_array_equal(header.rotation, [1, 0, 0, 0])  # an identity pose: raw == posed
    expected = np.column_stack([raw["cartesianX"], raw["cartesianY"], raw["cartesianZ"]])
    np.testing.assert_allclose(ps.positions, expected, atol=1e-9)
    assert ps.colors is not None and 0 <= ps.colors[:, :3].min() and ps.colors[:, :3].max() <= 1
    np.testing.assert_allclose(ps.attributes["intensity"], raw["intensity"])


@pytest.mark.parametrize("name", ["bunnyFloat.e57", "pipeSpherical.e57"])
def test_e57_bundled_reader_agrees_with_libe57format(name, monkeypatch):
    """The e57 package (the Rust e57 crate, bundled) against pye57 (libE57Format, the reference):
    two independent implementations, the same points, colours and intensity."""
    need("pye57")
    need("e57")
    path = data("e57", name)
    reference = read(path)
    monkeypatch.setitem(__import__("sys").modules, "pye57", None)  # as in Blender, where only e57 is bundled
    monkeypatch.setenv("POINTAO_E57_READER", "e57")  # the same in the child process the read runs in
    bundled = read(path)
    assert (reference.metadata["reader"], bundled.metadata["reader"]) == ("pye57", "e57")
    np.testing.assert_array_equal(bundled.positions, reference.positions)
    assert (bundled.colors is None) == (reference.colors is None)
    if bundled.colors is not None:
        np.testing.assert_allclose(bundled.colors, reference.colors, atol=1e-6)
        np.testing.assert_allclose(bundled.attributes["intensity"], reference.attributes["intensity"], rtol=1e-6)


def test_e57_bundled_reader_on_files_without_scans_and_damaged_ones(tmp_path, monkeypatch):
    pye57 = need("pye57")
    need("e57")
    empty = pye57.E57(str(tmp_path / "noscans.e57"), mode="w")  # a valid file that holds no scan
    empty.close()
    good = data("e57", "bunnyFloat.e57").read_bytes()
    (tmp_path / "cut.e57").write_bytes(good[: len(good) // 3])
    monkeypatch.setitem(__import__("sys").modules, "pye57", None)
    monkeypatch.setenv("POINTAO_E57_READER", "e57")
    with pytest.raises(ReaderError, match="noscans.e57: E57 file holds no scans"):
        read(tmp_path / "noscans.e57")  # not the Rust panic read_points would raise
    with pytest.raises(ReaderError, match="cut.e57: the file ends before the data its header announces"):
        read(tmp_path / "cut.e57")


@pytest.mark.parametrize("name", ["empty.e57", "invalid.e57", "justxml.e57"])
def test_e57_broken_files_are_named(name):
    with pytest.raises(ReaderError, match=name.replace(".", r"\.")):
        read(data("e57", name))


# ------------------------------------------------------------------ damaged copies
def test_damaged_real_files_give_a_reader_error_or_points(tmp_path):
    """Real files cut short and with bytes overwritten (fixed seed): every reader either
    returns points or raises the one ReaderError naming the file, for every frame."""
    import random

    sources = sorted(
        p for p in DATA.glob("*/*") if p.is_file() and 0 < p.stat().st_size < 1_000_000 and p.parent.name != "hostile"
    )
    if len(sources) < 20:  # fails in CI, skips elsewhere, as every missing test file (helpers.data)
        missing("run tools/fetch_test_data.py (make test does)")
    rng = random.Random(20261214)
    outcomes = {"points": 0, "error": 0}
    for trial in range(120):
        src = sources[trial % len(sources)]
        data = bytearray(src.read_bytes())
        if trial % 3 != 1:
            data = data[: rng.randrange(1, len(data))]
        if trial % 3 != 0:
            for _ in range(rng.randrange(1, 12)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        path = tmp_path / f"{trial}_{src.name}"
        path.write_bytes(bytes(data))
        try:
            ps = read(path)
            for i in range(1, ps.frame_count):
                ps.load_frame(i)
            outcomes["points"] += 1
        except ReaderError as exc:
            assert path.name in str(exc)
            outcomes["error"] += 1
    assert outcomes["points"] > 10 and outcomes["error"] > 10  # both kinds of damage happen
