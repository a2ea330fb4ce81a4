"""Import options live on the object (ob.pointao_import): every frame of a time series is made
with them, colours by attribute follow the data over a range fixed across frames, and edits
after the import are applied from the file."""

import numpy as np
import pytest

from helpers import data


def run_import(bpy, path, **kw):
    return bpy.ops.import_scene.pointao_points(filepath=str(path), **kw)


def values(mesh, name, n, width=1):
    a = mesh.attributes[name]
    out = np.empty(n * width, np.float32)
    key = {"FLOAT_COLOR": "color", "BYTE_COLOR": "color", "FLOAT_VECTOR": "vector"}.get(a.data_type, "value")
    a.data.foreach_get(key, out)
    return out.reshape(n, width) if width > 1 else out


def same_colours(got, want):
    """Colours as the point attribute holds them (8-bit sRGB, read back as linear): within half
    an 8-bit step of sRGB of the wanted ones, alpha exactly."""
    from pointao.pointao_addon.core.images import linear_to_srgb

    np.testing.assert_allclose(linear_to_srgb(got[:, :3]), linear_to_srgb(want[:, :3]), atol=0.5 / 255 + 1e-6)
    np.testing.assert_array_equal(got[:, 3], want[:, 3])


def test_gsd_time_series_keeps_every_option_on_every_frame(blender, clean_scene):
    from pointao.importers import read

    bpy = blender
    path = data("mdanalysis", "example_longer.gsd")
    ref = read(path)
    assert ref.frame_count > 2
    run_import(bpy, path, every_nth=2, radius_scale=2.0)
    ob = bpy.data.objects["example_longer"]
    scene = clean_scene
    seen = []
    for i in (0, 1, 2, 0):
        scene.frame_set(scene.frame_start + i)
        n = len(ob.data.vertices)
        r = values(ob.data, "radius", n)
        c = values(ob.data, "color", n, 4)
        frame = ref if i == 0 else ref.load_frame(i)
        assert n == len(frame.positions[::2])  # every 2nd point on every frame
        np.testing.assert_allclose(r, 2.0 * frame.radii[::2])  # the radius scale too
        assert len(np.unique(c, axis=0)) >= 2  # colours by type stay
        pos = values(ob.data, "position", n, 3).astype(np.float64) + np.array(ob["pointao_origin"])
        np.testing.assert_allclose(pos, frame.positions[::2], atol=1e-4)
        seen.append(n)
    assert ob.pointao_import.every_nth == 2 and ob.pointao_import.radius_scale == 2.0
    assert seen[0] == seen[-1]


def test_crop_max_count_and_constant_radius_survive_frame_changes(blender, clean_scene):
    bpy = blender
    path = data("mdanalysis", "example_longer.gsd")
    run_import(bpy, path, radius_mode="CONSTANT", radius=0.3, max_count=100)
    ob = bpy.data.objects["example_longer"]
    clean_scene.frame_set(clean_scene.frame_start + 2)
    assert len(ob.data.vertices) == 100
    np.testing.assert_allclose(values(ob.data, "radius", 100), 0.3)
    run_import(
        bpy,
        data("mdanalysis", "image_vf.lammpstrj"),
        use_crop=True,
        crop_min=(-1e9, -1e9, 0.0),
        crop_max=(1e9, 1e9, 1e9),
    )
    ob = bpy.data.objects["image_vf"]
    from pointao.importers import read

    ref = read(data("mdanalysis", "image_vf.lammpstrj"))
    for i in range(min(ref.frame_count, 3)):
        clean_scene.frame_set(clean_scene.frame_start + i)
        frame = ref if i == 0 else ref.load_frame(i)
        n = len(ob.data.vertices)
        assert n == int(np.count_nonzero(frame.positions[:, 2] >= 0))
        pos = values(ob.data, "position", n, 3).astype(np.float64) + np.array(ob["pointao_origin"])
        assert np.all(pos[:, 2] >= -1e-4)


def test_colour_by_attribute_follows_the_data_over_frame_0s_range(blender, clean_scene):
    from pointao.importers import read
    from pointao.pointao_addon.core import colormaps

    bpy = blender
    path = data("mdanalysis", "image_vf.lammpstrj")
    ref = read(path)
    name = next(k for k in ("vx", "fx", "vy") if k in ref.attributes)
    run_import(bpy, path, color_mode="ATTRIBUTE", color_attribute=name)
    ob = bpy.data.objects["image_vf"]
    lo, hi = float(ref.attributes[name].min()), float(ref.attributes[name].max())
    assert ob.pointao_import.color_min == pytest.approx(lo) and ob.pointao_import.color_max == pytest.approx(hi)
    c0 = values(ob.data, "color", ref.count, 4)
    clean_scene.frame_set(clean_scene.frame_start + 1)
    f1 = ref.load_frame(1)
    c1 = values(ob.data, "color", f1.count, 4)
    assert np.abs(f1.attributes[name] - ref.attributes[name]).max() > 0  # the data change ...
    assert np.abs(c1 - c0).max() > 0.01  # ... and so do the colours
    same_colours(c1, colormaps.apply(f1.attributes[name], "viridis", lo, hi))  # frame 0's range
    # the user's range
    st = ob.pointao_import
    st.color_range_user, st.color_min, st.color_max = True, -1.0, 1.0
    assert list(ob["pointao_color_range"]) == pytest.approx([lo, hi])  # the legend shows frame 0's range
    clean_scene.frame_set(clean_scene.frame_start + 2)
    f2 = ref.load_frame(2)
    same_colours(values(ob.data, "color", f2.count, 4), colormaps.apply(f2.attributes[name], "viridis", -1.0, 1.0))


def test_settings_edited_after_the_import_are_applied_from_the_file(blender, clean_scene):
    bpy = blender
    path = data("laspy", "simple.las")
    run_import(bpy, path)
    ob = bpy.data.objects["simple"]
    assert len(ob.data.vertices) == 1065
    st = ob.pointao_import
    st.every_nth, st.color_mode = 5, "ELEVATION"
    with bpy.context.temp_override(object=ob, active_object=ob):
        assert bpy.ops.object.pointao_apply_import() == {"FINISHED"}
    assert len(ob.data.vertices) == len(range(0, 1065, 5))
    assert ob["pointao_color_attribute"] == "z"
    st.color_attribute, st.color_mode = "no_such", "ATTRIBUTE"
    with bpy.context.temp_override(object=ob, active_object=ob):
        with pytest.raises(RuntimeError, match="simple.las.*no attribute 'no_such'"):
            bpy.ops.object.pointao_apply_import()
    assert len(ob.data.vertices) == len(range(0, 1065, 5))  # unchanged


@pytest.mark.parametrize(
    "source,name,cut", [("mdanalysis", "image_vf.lammpstrj", 2000), ("mdanalysis", "2r9r-1b.xyz", -500)]
)
def test_a_truncated_last_frame_is_left_out_and_reported(blender, clean_scene, tmp_path, capsys, source, name, cut):
    from pointao.importers import read

    bpy = blender
    whole = data(source, name).read_bytes()
    full = read(data(source, name)).frame_count
    part = tmp_path / name
    part.write_bytes(whole[:cut])
    ps = read(part)
    assert 1 <= ps.frame_count < full and "incomplete" in ps.metadata["frames_note"]
    ps.load_frame(ps.frame_count - 1)  # every frame counted can be read
    assert run_import(bpy, part) == {"FINISHED"}
    out = capsys.readouterr().out
    assert f"{ps.frame_count} frames" in out and "was left out" in out  # the import's report says so
    ob = bpy.data.objects[part.stem]
    assert ob["pointao_frames"] == ps.frame_count and "left out" in ob["pointao_frames_note"]  # and the panel


def world_points(ob):
    n = len(ob.data.vertices)
    local = values(ob.data, "position", n, 3).astype(np.float64)
    return local + np.array(ob.location)


def test_axis_options_stand_a_y_up_scan_up(blender, clean_scene):
    """bunnyFloat.e57 is the Stanford bunny, Y up: with Blender's PLY importer's axis options
    (forward -Z, up Y) the file's y becomes Blender's z, on the object, its elevation colours
    and its stored options; equal axes are refused with the scene left as it was."""
    from pointao.importers import read

    bpy = blender
    path = data("e57", "bunnyFloat.e57")
    file_pts = read(path).positions
    run_import(bpy, path, forward_axis="NEGATIVE_Z", up_axis="Y", color_mode="ELEVATION")
    ob = bpy.data.objects["bunnyFloat"]
    got = world_points(ob)
    want = np.column_stack([file_pts[:, 0], -file_pts[:, 2], file_pts[:, 1]])  # x, -z, y
    np.testing.assert_allclose(got, want, atol=1e-5)
    np.testing.assert_allclose(ob.dimensions[2], np.ptp(file_pts[:, 1]), rtol=1e-4, atol=0.02)  # + the radius
    assert ob["pointao_color_range"] == pytest.approx([file_pts[:, 1].min(), file_pts[:, 1].max()], abs=1e-5)
    assert (ob.pointao_import.forward_axis, ob.pointao_import.up_axis) == ("NEGATIVE_Z", "Y")
    bpy.ops.object.pointao_apply_import()  # the stored axes are used again
    np.testing.assert_allclose(world_points(ob), want, atol=1e-5)
    before = set(bpy.data.objects)
    with pytest.raises(RuntimeError, match="bunnyFloat.e57.*forward and up axes must differ"):
        run_import(bpy, path, forward_axis="Y", up_axis="NEGATIVE_Y")
    assert set(bpy.data.objects) == before


def test_import_option_defaults_are_one_table(blender):
    """The import operator, an object's import settings and a script's Options() start from
    the same defaults (core.points.IMPORT_DEFAULTS)."""
    import bpy

    from pointao.pointao_addon.core.points import IMPORT_DEFAULTS, Options

    groups = [
        bpy.types.Object.bl_rna.properties["pointao_import"].fixed_type.properties,
        bpy.ops.import_scene.pointao_points.get_rna_type().properties,
    ]
    opt = Options()
    for name, default in IMPORT_DEFAULTS.items():
        for props in groups:
            p = props[name]
            value = tuple(p.default_array) if getattr(p, "is_array", False) else p.default
            assert value == pytest.approx(default) if isinstance(default, tuple) else value == default, name
        assert getattr(opt, name) == default, name
    with pytest.raises(TypeError, match="unknown import options: colour"):
        Options(colour="red")
