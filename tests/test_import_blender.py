"""Importing into Blender: one object with every attribute, spheres for Cycles/EEVEE through
Mesh to Points, exact origins for huge coordinates, time series, and no trace on failure."""

import numpy as np
import pytest

from helpers import DUMP, EXTXYZ, data


def scene_state(bpy):
    return {
        kind: sorted(i.name for i in getattr(bpy.data, kind))
        for kind in ("objects", "meshes", "node_groups", "pointclouds", "materials")
    }


def run_import(bpy, path, **kw):
    return bpy.ops.import_scene.pointao_points(filepath=str(path), **kw)


def test_import_ply_makes_one_object_with_attributes_and_spheres(blender, clean_scene, tmp_path):
    bpy = blender
    n = 500
    rng = np.random.default_rng(3)
    xyz = rng.normal(size=(n, 3)).astype(np.float32)
    head = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
        "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
        "property float intensity\nend_header\n"
    ).encode()
    dt = np.dtype([("p", "<f4", 3), ("c", "u1", 3), ("i", "<f4")])
    arr = np.zeros(n, dt)
    arr["p"], arr["c"], arr["i"] = xyz, rng.integers(0, 255, (n, 3)), np.arange(n)
    (tmp_path / "cloud.ply").write_bytes(head + arr.tobytes())
    assert run_import(bpy, tmp_path / "cloud.ply") == {"FINISHED"}
    ob = bpy.data.objects["cloud"]
    names = {a.name for a in ob.data.attributes}
    assert {"radius", "color", "intensity"} <= names
    assert ob.modifiers[0].type == "NODES" and ob.modifiers[0].node_group.name == "PointAO Mesh to Points"
    dg = bpy.context.evaluated_depsgraph_get()
    clouds = [i.object for i in dg.object_instances if i.object.type == "POINTCLOUD" and i.object.name == "cloud"]
    assert clouds and len(clouds[0].data.points) == n  # Cycles and EEVEE see spheres
    r = np.empty(n, np.float32)
    clouds[0].data.attributes["radius"].data.foreach_get("value", r)
    assert np.all(r > 0) and np.allclose(r, r[0])  # automatic radius: half the mean spacing


def test_huge_coordinates_keep_sub_millimetre_precision(blender, clean_scene, tmp_path):
    bpy = blender
    base = np.array([612_345.678, 5_123_456.789, 120.0])
    offsets = np.array([[0, 0, 0], [0.0005, 0, 0], [0, 0.0007, 0.0003], [3.0, -2.0, 1.0]])
    np.save(tmp_path / "utm.npy", np.column_stack([base + offsets, np.full(4, 0.1)]))
    run_import(bpy, tmp_path / "utm.npy")
    ob = bpy.data.objects["utm"]
    origin = np.array(ob["pointao_origin"])
    scene = clean_scene  # georeferenced: the object lies near the world origin, the offset is the scene's
    offset = np.array([scene["crs x"], scene["crs y"], scene["pointao crs z"]])
    np.testing.assert_array_equal(np.array(ob.location, np.float64) + offset, origin)  # float32-exact
    assert np.abs(np.array(ob.location)[:2]).max() < 10 and ob.location.z == 120  # elevations kept (BlenderGIS)
    local = np.empty(12, np.float32)
    ob.data.attributes["position"].data.foreach_get("vector", local)
    recovered = local.reshape(4, 3).astype(np.float64) + origin
    assert np.abs(recovered - (base + offsets)).max() < 5e-4 / 10  # well below a millimetre
    rel = recovered - recovered[0]
    np.testing.assert_allclose(rel, offsets, atol=1e-5)


def test_float32_ply_at_utm_magnitudes_round_trips_through_the_fast_path(blender, clean_scene, tmp_path):
    bpy = blender
    n = 3000
    rng = np.random.default_rng(11)
    xyz = (np.array([612_345.0, 5_123_456.0, 80.0]) + rng.uniform(-50, 50, (n, 3))).astype(np.float32)
    head = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n"
    ).encode()
    (tmp_path / "utm32.ply").write_bytes(head + xyz.astype("<f4").tobytes())
    run_import(bpy, tmp_path / "utm32.ply")
    ob = bpy.data.objects["utm32"]
    local = np.empty(3 * n, np.float32)
    ob.data.attributes["position"].data.foreach_get("vector", local)
    local = local.reshape(n, 3)
    assert np.abs(local).max() < 100  # relative to the rounded centre, not at UTM magnitude
    recovered = local.astype(np.float64) + np.array(ob["pointao_origin"])
    # the local value is the float32 rounding of the exact difference: within half its ulp
    assert np.all(np.abs(recovered - xyz.astype(np.float64)) <= np.spacing(np.abs(local)) / 2)


def test_options_radius_colour_subsample_crop(blender, clean_scene, tmp_path):
    bpy = blender
    rows = "\n".join(f"{i},{i % 7},{-i},{0.1 * (1 + i % 3)},{i % 4}" for i in range(100))
    (tmp_path / "t.csv").write_text("x,y,z,size,class\n" + rows + "\n")
    run_import(
        bpy,
        tmp_path / "t.csv",
        radius_mode="ATTRIBUTE",
        radius_attribute="size",
        radius_scale=2.0,
        color_mode="ATTRIBUTE",
        color_attribute="class",
        colormap="categorical",
        every_nth=2,
        use_crop=True,
        crop_min=(10, -1, -1e9),
        crop_max=(59, 100, 1e9),
    )
    ob = bpy.data.objects["t"]
    n = len(ob.data.vertices)
    assert n == 25  # x in [10, 59], every second
    r = np.empty(n, np.float32)
    ob.data.attributes["radius"].data.foreach_get("value", r)
    assert set(np.round(r.astype(float), 4).tolist()) <= {0.2, 0.4, 0.6}
    cols = np.empty(n * 4, np.float32)
    ob.data.attributes["color"].data.foreach_get("color", cols)
    assert len({tuple(c) for c in cols.reshape(-1, 4).round(4)}) == 2  # even rows keep classes 0 and 2


def test_per_type_radii_by_name_and_by_number(blender, clean_scene, tmp_path):
    bpy = blender
    (tmp_path / "w.dump").write_text(DUMP)
    run_import(bpy, tmp_path / "w.dump", radius_mode="TYPES", type_radii="O=2.5")  # by element name
    r = np.empty(3, np.float32)
    bpy.data.objects["w"].data.attributes["radius"].data.foreach_get("value", r)
    np.testing.assert_allclose(r, [1.10, 1.10, 2.5], atol=0.01)  # H keeps its van der Waals radius
    run_import(bpy, data("laspy", "simple.las"), radius_mode="TYPES", type_radii="2=0.9")  # by class number
    mesh = bpy.data.objects["simple"].data
    n = len(mesh.vertices)
    r, cls = np.empty(n, np.float32), np.empty(n, np.int32)
    mesh.attributes["radius"].data.foreach_get("value", r)
    mesh.attributes["classification"].data.foreach_get("value", cls)
    assert (cls == 2).any() and (cls != 2).any()
    np.testing.assert_allclose(r[cls == 2], 0.9)
    assert np.all(r[cls != 2] != np.float32(0.9)) and np.ptp(r[cls != 2]) == 0  # the others: automatic
    np.save(tmp_path / "n.npy", np.column_stack([np.arange(4.0), np.zeros(4), np.zeros(4)]))
    before = scene_state(bpy)
    with pytest.raises(RuntimeError, match="no species, element, type"):
        run_import(bpy, tmp_path / "n.npy", radius_mode="TYPES", type_radii="1=0.3")
    with pytest.raises(RuntimeError, match=r"no element 'C'.*there are: H, O"):
        run_import(bpy, tmp_path / "w.dump", radius_mode="TYPES", type_radii="C=1")
    assert scene_state(bpy) == before


def test_time_series_follows_the_scene_frame(blender, clean_scene, tmp_path):
    bpy = blender
    (tmp_path / "run.lammpstrj").write_text(DUMP)
    (tmp_path / "traj.xyz").write_text(EXTXYZ)
    run_import(bpy, tmp_path / "run.lammpstrj")
    run_import(bpy, tmp_path / "traj.xyz")
    scene = clean_scene
    ob = bpy.data.objects["run"]
    assert ob["pointao_frames"] == 2 and len(ob.data.vertices) == 3
    scene.frame_set(scene.frame_start + 1)
    assert len(ob.data.vertices) == 2  # frame 2 has two atoms
    pos = np.empty(6, np.float32)
    ob.data.attributes["position"].data.foreach_get("vector", pos)
    world = pos.reshape(2, 3) + np.array(ob["pointao_origin"])
    np.testing.assert_allclose(world[0], [0.6, 0.6, 0.6], atol=1e-5)
    assert len(bpy.data.objects["traj"].data.vertices) == 2
    scene.frame_set(scene.frame_start)
    assert len(ob.data.vertices) == 3


def test_compressed_real_trajectory_follows_the_scene_frame(blender, clean_scene):
    from pointao.importers import read

    from helpers import data

    bpy = blender
    path = data("mdanalysis", "2r9r-1b.xyz.bz2")  # ten frames, read one at a time from the bz2 stream
    run_import(bpy, path)
    ob = bpy.data.objects["2r9r-1b.xyz"]
    scene = clean_scene
    ref = read(path)
    for i in (7, 2):
        scene.frame_set(scene.frame_start + i)
        assert ob["pointao_frame_loaded"] == i
        pos = np.empty(3 * ref.count, np.float32)
        ob.data.attributes["position"].data.foreach_get("vector", pos)
        world = pos.reshape(-1, 3).astype(np.float64) + np.array(ob["pointao_origin"])
        np.testing.assert_allclose(world, ref.load_frame(i).positions, atol=1e-5)


def test_las_import_carries_classification(blender, clean_scene):
    bpy = blender
    run_import(bpy, data("laspy", "simple.laz"))
    ob = bpy.data.objects["simple"]
    assert "classification" in ob.data.attributes and "intensity" in ob.data.attributes
    assert len(ob.data.vertices) == 1065


def test_las_every_nth_and_crop_are_applied_while_reading(blender, clean_scene):
    from pointao.importers import read

    bpy = blender
    lo, hi = (637_000, 849_000, 400), (638_500, 851_000, 600)
    full = read(data("laspy", "simple.las"))
    inside = np.flatnonzero(np.all((full.positions >= lo) & (full.positions <= hi), axis=1))
    run_import(bpy, data("laspy", "simple.las"), every_nth=2, use_crop=True, crop_min=lo, crop_max=hi)
    ob = bpy.data.objects["simple"]
    n = len(ob.data.vertices)
    assert n == len(inside[::2])  # the stride and the crop once, not twice
    pos = np.empty(3 * n, np.float32)
    ob.data.attributes["position"].data.foreach_get("vector", pos)
    world = pos.reshape(n, 3).astype(np.float64) + np.array(ob["pointao_origin"])
    np.testing.assert_allclose(world, full.positions[inside[::2]], atol=1e-3)


BAD = {
    "empty.csv": b"",
    "truncated.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\n"
    b"property float z\nend_header\n" + b"\0" * 40,
    "wrong.las": b"PK\x03\x04 this is a zip",
    "nocoords.csv": b"a,b,c\n1,2,3\n",
    "mismatch.csv": b"x,y,z\n1,2,3\n4,5\n",
    "allnan.csv": b"x,y,z\nnan,1,2\ninf,2,3\n",
}


@pytest.mark.parametrize("name", BAD)
def test_bad_input_reports_the_file_and_leaves_the_scene_as_it_was(blender, clean_scene, tmp_path, name):
    bpy = blender
    (tmp_path / name).write_bytes(BAD[name])
    before = scene_state(bpy)
    with pytest.raises(RuntimeError, match=name):
        run_import(bpy, tmp_path / name)
    assert scene_state(bpy) == before


REAL_BAD = {  # other projects' broken test files (tools/fetch_test_data.py): source, file, the problem
    "pond.0.ply": ("assimp", "truncated"),
    "empty.ply": ("assimp", "empty"),
    "spce_no_coords.lammpstrj.bz2": ("mdanalysis", "no coordinate columns"),
    "ascii_invalid_header.pcd": ("pypcd4", "DATA"),
    "ascii_with_empty_points.pcd": ("pypcd4", "no points left"),
    "test_gsd_v1.gsd": ("gsd", "not hoomd"),
    "invalid.e57": ("e57", "E57"),
}


@pytest.mark.parametrize("name", REAL_BAD)
def test_real_broken_files_leave_the_scene_as_it_was(blender, clean_scene, name):
    from helpers import data

    bpy = blender
    source, problem = REAL_BAD[name]
    path = data(source, name)
    before = scene_state(bpy)
    with pytest.raises(RuntimeError, match=f"{name.replace('.', '[.]')}.*{problem}"):
        run_import(bpy, path)
    assert scene_state(bpy) == before


@pytest.mark.parametrize(
    "source,name,count",
    [
        ("mdanalysis", "example_longer.gsd", 5832),
        ("mdanalysis", "albite_triclinic.dump", 17),
        ("pypcd4", "binary_compressed.pcd", 213),
        ("assimp", "issue623.ply", 24),
        ("ase", "opls_structure_ext.xyz", 3),
    ],
)
def test_real_files_import_as_one_object(blender, clean_scene, source, name, count):
    from helpers import data

    bpy = blender
    assert run_import(bpy, data(source, name)) == {"FINISHED"}
    made = [o for o in bpy.data.objects if o.type == "MESH"]
    assert len(made) == 1 and len(made[0].data.vertices) == count
    r = np.empty(count, np.float32)
    made[0].data.attributes["radius"].data.foreach_get("value", r)
    assert np.all(np.isfinite(r)) and np.all(r > 0)
    if name.endswith((".gsd", ".xyz")):  # particle types/species get categorical colours (the dump has one type)
        c = np.empty(4 * count, np.float32)
        made[0].data.attributes["color"].data.foreach_get("color", c)
        assert len(np.unique(c.reshape(-1, 4), axis=0)) >= 2


def test_non_finite_points_are_dropped_and_counted(blender, clean_scene, tmp_path, capsys):
    bpy = blender
    (tmp_path / "some.csv").write_text("x,y,z\n1,2,3\nnan,1,1\n4,5,6\n7,inf,9\n")
    assert run_import(bpy, tmp_path / "some.csv") == {"FINISHED"}
    assert len(bpy.data.objects["some"].data.vertices) == 2
    assert "dropped 2 non-finite points" in capsys.readouterr().out


def test_file_handler_and_menu_are_registered(blender):
    bpy = blender
    fh = bpy.types.POINTAO_FH_import
    assert fh.bl_import_operator == "import_scene.pointao_points"
    for ext in (".ply", ".las", ".laz", ".xyz", ".csv", ".lammpstrj"):
        assert ext in fh.bl_file_extensions


def test_stopping_a_chunked_import_leaves_the_scene_as_it_was(blender, clean_scene, monkeypatch):
    """The modal path (ESC) stops between chunks: close the step generator half-way."""
    bpy = blender
    from pointao.importers import las
    from pointao.pointao_addon.blender.importer import import_steps

    monkeypatch.setattr(las, "CHUNK", 100)  # simple.laz has 1065 points: 11 chunks
    before = scene_state(bpy)
    steps = import_steps(bpy.context, data("laspy", "simple.laz"))
    fractions = [next(steps) for _ in range(5)]
    assert fractions == sorted(fractions) and 0 < fractions[-1] < 0.8
    steps.close()
    assert scene_state(bpy) == before
    # run to the end: the object appears only with the last step
    steps = import_steps(bpy.context, data("laspy", "simple.laz"))
    seen = []
    while True:
        try:
            seen.append(next(steps))
            assert scene_state(bpy) == before
        except StopIteration as done:
            ob, msg = done.value
            break
    assert len(seen) >= 11 and ob.name == "simple" and "1,065 points" in msg


def test_animation_render_follows_the_time_series(blender, clean_scene, tmp_path):
    """What `blender -b file.blend -a` runs: every frame loads its own data from disk."""
    bpy = blender
    from pointao.pointao_addon.blender.blender_scene import frame_camera
    from pointao.pointao_addon.core.images import read_png

    (tmp_path / "run.lammpstrj").write_text(DUMP)
    run_import(bpy, tmp_path / "run.lammpstrj")
    scene = clean_scene
    frame_camera(scene, (-2, -18, -2), (14, 8, 26))
    scene.frame_start, scene.frame_end = 1, 2
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = str(tmp_path / "anim_####")
    bpy.ops.render.render(animation=True)
    a, b = read_png(tmp_path / "anim_0001.png"), read_png(tmp_path / "anim_0002.png")
    assert np.abs(a.astype(int) - b.astype(int)).max() > 50


def test_a_node_group_and_material_from_an_older_version_are_rebuilt_in_place(blender, clean_scene, tmp_path):
    """A .blend saved before Mesh Spheres and the object-colour fallback: its 'PointAO Mesh to
    Points' group and 'PointAO Point Colour' material are rebuilt under the same names, so
    objects imported then use the new ones."""
    from pointao.pointao_addon.blender.importer import GN_GROUP, HAS_COLOR, MATERIAL, MESH_SPHERES

    bpy = blender
    if GN_GROUP in bpy.data.node_groups:
        bpy.data.node_groups.remove(bpy.data.node_groups[GN_GROUP])
    if MATERIAL in bpy.data.materials:
        bpy.data.materials.remove(bpy.data.materials[MATERIAL])
    old = bpy.data.node_groups.new(GN_GROUP, "GeometryNodeTree")  # as an older version left it: no switch
    old.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    old_mat = bpy.data.materials.new(MATERIAL)
    np.save(tmp_path / "p.npy", np.random.default_rng(1).normal(size=(20, 3)))
    bpy.ops.import_scene.pointao_points(filepath=str(tmp_path / "p.npy"), mesh_spheres=True)
    ob = bpy.data.objects["p"]
    assert ob.modifiers[0].node_group == old and MESH_SPHERES in old.interface.items_tree
    assert ob.data.materials[0] == old_mat and HAS_COLOR in old_mat.node_tree.nodes
    assert len(ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.polygons) == 20 * 20


def test_axis_matrix_is_blenders_axis_conversion(blender):
    """core.points.axis_matrix (NumPy, so the point preparation needs no Blender) equals the
    matrix Blender's importers use for every valid (forward, up) pair, and rejects the rest."""
    from bpy_extras.io_utils import axis_conversion

    from pointao.importers import ReaderError
    from pointao.pointao_addon.core.points import AXES, Options, axis_matrix

    def short(a):
        return "-" + a[-1] if a.startswith("NEGATIVE_") else a

    pairs = 0
    for fwd in AXES:
        for up in AXES:
            opt = Options(forward_axis=fwd, up_axis=up)
            if fwd[-1] == up[-1]:
                with pytest.raises(ReaderError, match="must differ"):
                    axis_matrix(opt, "f.ply")
                continue
            ours = axis_matrix(opt, "f.ply")
            theirs = np.array(axis_conversion(from_forward=short(fwd), from_up=short(up)), np.float64)
            assert np.array_equal(np.eye(3) if ours is None else ours, theirs), (fwd, up)
            pairs += 1
    assert pairs == 24
