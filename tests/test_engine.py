"""The engine as Blender drives it: bpy.ops.render.render, passes, settings, panels."""

import numpy as np
import pytest

from pointao.pointao_addon.blender import engine
from pointao.pointao_addon.blender.compositor import render_layers_node

from helpers import BG_DEPTH

SOCKET_CHANNELS = {"VALUE": 1, "VECTOR": 3, "RGBA": 4}


def add_points(bpy, scene, pts, radius=None):
    from pointao.pointao_addon.blender.blender_scene import points_object

    return points_object("pts", pts, radius)


def aim_camera(scene, eye=(0.0, -8.0, 0.0)):
    from mathutils import Matrix

    from pointao.pointao_addon.core.frame import look_at

    scene.camera.matrix_world = Matrix(np.linalg.inv(look_at(eye, (0, 0, 0))).tolist())
    scene.camera.data.clip_start, scene.camera.data.clip_end = 0.1, 100.0


@pytest.fixture
def captured():
    """The report of the last final render in the test (engine.capture)."""
    with engine.capture() as cap:
        yield cap


def test_passes_are_sockets_of_the_render_layers_node(clean_scene, blender):
    node = render_layers_node(clean_scene)
    sockets = {s.name: s for s in node.outputs if s.enabled}
    for name, channels, *_ in engine.PASSES:
        assert name in sockets, f"{name} missing from {list(sockets)}"
        assert SOCKET_CHANNELS[sockets[name].type] == channels
    assert sockets["Image"].type == "RGBA"


def test_final_render_writes_every_pass(clean_scene, blender, captured):
    bpy = blender
    add_points(bpy, clean_scene, [[0, 0, 0], [1.2, 0.5, 0.3]], radius=0.8)
    aim_camera(clean_scene)
    clean_scene.render.resolution_percentage = 50  # 64 x 48 at 50 %
    bpy.ops.render.render()
    p = captured.last.passes
    assert p["Combined"].shape == (24, 32, 4)
    assert p["AO"].shape == (24, 32) and p["Depth"].shape == (24, 32) and p["Normal"].shape == (24, 32, 3)
    assert captured.last.stages == ["gbuffer", "pyramid", "pointao_outer", "pointao", "blur", "shade"]
    assert captured.last.points == 2
    fg = p["Depth"] < BG_DEPTH
    assert 0.05 < fg.mean() < 0.9


def test_scene_settings_drive_the_chain(clean_scene, blender, captured):
    bpy = blender
    add_points(bpy, clean_scene, [[0, 0, 0]], radius=1.0)
    aim_camera(clean_scene)
    s = clean_scene.pointao
    s.method = "SSAO"
    s.blur = False
    bpy.ops.render.render()
    assert captured.last.stages == ["gbuffer", "ssao", "shade"]
    s.method = "POINTAO"
    s.preset = "HIGH"
    assert (s.levels, s.samples) == (4, 24)
    s.samples = 10
    assert s.preset == "CUSTOM"
    bpy.ops.render.render()
    assert captured.last.config.levels == 4 and captured.last.config.samples == 10


def test_transparent_film_and_world_colour(clean_scene, blender, captured):
    bpy = blender
    add_points(bpy, clean_scene, [[0, 0, 0]], radius=0.5)
    aim_camera(clean_scene)
    clean_scene.world = bpy.data.worlds.new("w")
    clean_scene.world.color = (0.1, 0.2, 0.3)
    bpy.ops.render.render()
    bg = captured.last.passes["Combined"][0, 0]
    np.testing.assert_allclose(bg, [0.1, 0.2, 0.3, 1.0], atol=1e-6)
    clean_scene.render.film_transparent = True
    bpy.ops.render.render()
    c = captured.last.passes["Combined"]
    assert np.all(c[0, 0] == 0)
    assert c[24, 32, 3] == 1.0


def test_radius_attribute_object_default_and_skipped_points(clean_scene, blender, captured):
    bpy = blender
    pts = np.array([[0, 0, 0], [2, 0, 0], [np.nan, 0, 0]], float)
    ob = add_points(bpy, clean_scene, pts, radius=np.array([0.5, -1.0, 0.5], np.float32))
    aim_camera(clean_scene)
    bpy.ops.render.render()
    assert captured.last.points == 1 and captured.last.skipped == 2
    # without a radius attribute, the object's pointao_radius (or the scene default) is used
    ob.data.attributes.remove(ob.data.attributes["radius"])
    ob["pointao_radius"] = 0.25
    bpy.ops.render.render()
    assert captured.last.points == 2
    assert captured.last.frame.points[:, 3].tolist() == [0.25, 0.25]


def test_mesh_faces_are_surfaces_and_take_part_in_ao(clean_scene, blender, captured):
    bpy = blender
    from pointao.pointao_addon.blender.blender_scene import surface_object

    # a floor under a sphere: the floor is darker right under the sphere than far from it
    floor = [(-4, -4, -1), (4, -4, -1), (4, 4, -1), (-4, -4, -1), (4, 4, -1), (-4, 4, -1)]
    surface_object("floor", floor)
    add_points(bpy, clean_scene, [[0, 0, -0.1]], radius=0.9)
    aim_camera(clean_scene, eye=(0.0, -7.0, 4.0))
    clean_scene.render.resolution_x, clean_scene.render.resolution_y = 96, 72
    bpy.ops.render.render()
    assert captured.last.frame.tri_positions.shape == (6, 3)
    ao, depth = captured.last.passes["AO"], captured.last.passes["Depth"]
    assert (depth < BG_DEPTH).mean() > 0.5
    n = captured.last.passes["Normal"]
    floor_px = (depth < BG_DEPTH) & (n[..., 2] > 0.99)
    assert floor_px.sum() > 500
    # the floor right beside the sphere's contact point is occluded, its far parts are not
    fr = captured.last.frame
    clip = fr.proj @ fr.view @ np.array([0.0, -0.9, -1.0, 1.0])  # floor point in front of the contact
    row, col = (int((clip[i] / clip[3] * 0.5 + 0.5) * size) for i, size in ((1, 72), (0, 96)))
    near = floor_px[row - 4 : row + 5, col - 6 : col + 7]
    assert near.sum() > 10
    assert np.percentile(ao[row - 4 : row + 5, col - 6 : col + 7][near], 10) < 0.85
    assert np.percentile(ao[floor_px], 50) > 0.97


def test_engine_panels_follow_the_engine(blender):
    bpy = blender
    assert "POINTAO" in bpy.types.RENDER_PT_color_management.COMPAT_ENGINES
    assert hasattr(bpy.types, "RENDER_PT_pointao")


@pytest.mark.parametrize("name", ["AO", "Depth", "Normal"])
def test_passes_reach_the_compositor(clean_scene, blender, captured, tmp_path, name):
    """A pass wired from the Render Layers node into the Composite output comes out in the
    written image exactly as the engine computed it."""
    bpy = blender
    from pointao.pointao_addon.blender.compositor import compositor_tree, render_layers_node

    add_points(bpy, clean_scene, np.random.default_rng(1).normal(size=(300, 3)), radius=0.3)
    aim_camera(clean_scene)
    tree = compositor_tree(clean_scene)
    rl = render_layers_node(clean_scene)
    out = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if out is None:  # 5.0: the group output is the compositor's result
        out = tree.nodes.new("NodeGroupOutput")
        tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    tree.links.new(rl.outputs[name], out.inputs[0])
    settings = clean_scene.render.image_settings
    settings.file_format = "OPEN_EXR"
    settings.color_depth = "32"
    settings.exr_codec = "NONE"
    clean_scene.render.filepath = str(tmp_path / f"{name}.exr")
    clean_scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    from pointao.pointao_addon.blender.headless import read_image

    px = read_image(tmp_path / f"{name}.exr")
    ref = captured.last.passes[name]
    got = px[..., :3] if name == "Normal" else px[..., 0]
    fg = captured.last.passes["Depth"] < BG_DEPTH
    assert 0.05 < fg.mean() < 0.95
    np.testing.assert_allclose(got[fg], ref[fg], rtol=1e-5, atol=1e-6)


def test_passes_nobody_reads_are_neither_registered_nor_read_back(clean_scene, blender, captured):
    bpy = blender
    add_points(bpy, clean_scene, [[0, 0, 0]], radius=1.0)
    aim_camera(clean_scene)
    vl = clean_scene.view_layers[0]
    vl.use_pass_z = vl.use_pass_normal = False
    node = render_layers_node(clean_scene)
    enabled = {s.name for s in node.outputs if s.enabled}
    assert "AO" in enabled and "Depth" not in enabled and "Normal" not in enabled
    bpy.ops.render.render()
    assert captured.last.read == ["AO", "Combined"]
    assert set(captured.last.passes) == {"AO", "Combined"}


def test_output_goes_through_blenders_image_settings(clean_scene, blender, tmp_path):
    """16-bit PNG and the view transform come from Blender's own output settings."""
    import struct

    from pointao.pointao_addon.core.images import read_png

    bpy = blender
    add_points(bpy, clean_scene, [[0, 0, 0], [1, 0, 0.5]], radius=0.8)
    aim_camera(clean_scene)
    st = clean_scene.render.image_settings
    st.file_format, st.color_mode, st.color_depth = "PNG", "RGB", "16"
    clean_scene.render.filepath = str(tmp_path / "deep.png")
    clean_scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    head = (tmp_path / "deep.png").read_bytes()[:33]
    assert struct.unpack(">B", head[24:25])[0] == 16  # IHDR bit depth
    looks = {}
    st.color_depth = "8"
    for view in ("Standard", "AgX"):
        clean_scene.view_settings.view_transform = view
        clean_scene.render.filepath = str(tmp_path / f"{view}.png")
        bpy.ops.render.render(write_still=True)
        looks[view] = read_png(tmp_path / f"{view}.png").astype(int)
    assert np.abs(looks["Standard"] - looks["AgX"]).max() > 10  # colour management applied


def test_engine_tiles_images_above_the_texture_limit(clean_scene, blender, captured):
    bpy = blender
    add_points(bpy, clean_scene, np.random.default_rng(0).normal(size=(200, 3)), radius=0.3)
    aim_camera(clean_scene, eye=(0.0, -12.0, 0.0))
    clean_scene.render.resolution_x, clean_scene.render.resolution_y = 300, 200
    captured.tile_limit = 256
    bpy.ops.render.render()
    assert captured.last.tiles > 1
    assert [n for n, _ in captured.last.frames[0]["stages"]][:2] == ["upload", "gbuffer"]  # summed over the tiles
    p = captured.last.passes
    assert p["Combined"].shape == (200, 300, 4) and np.isfinite(p["AO"]).all()
    assert 0.02 < (p["Depth"] < BG_DEPTH).mean() < 0.9


def test_scale_bar_and_legend_are_drawn_into_combined_only_when_asked(clean_scene, blender, captured, tmp_path):
    bpy = blender
    rows = "\n".join(f"{x},{y},0,{x + y}" for x in range(-10, 11) for y in range(-10, 11))
    (tmp_path / "v.csv").write_text("x,y,z,value\n" + rows + "\n")
    bpy.ops.import_scene.pointao_points(
        filepath=str(tmp_path / "v.csv"), color_mode="ATTRIBUTE", color_attribute="value", colormap="viridis"
    )
    ob = bpy.data.objects["v"]
    assert ob["pointao_colormap"] == "viridis" and list(ob["pointao_color_range"]) == [-20.0, 20.0]
    from pointao.pointao_addon.blender.blender_scene import frame_camera

    clean_scene.render.resolution_x, clean_scene.render.resolution_y = 240, 135
    frame_camera(clean_scene, (-11, -11, -1), (11, 11, 1), 0.0, 60.0)
    bpy.ops.render.render()
    plain = captured.last.passes["Combined"].copy()
    assert "furniture" not in captured.last.stages
    s = clean_scene.pointao
    s.show_scale_bar = s.show_legend = True
    bpy.ops.render.render()
    fancy = captured.last.passes["Combined"]
    assert captured.last.stages[-1] == "furniture"
    changed = np.abs(fancy - plain).max(axis=2) > 0.05
    h, w = changed.shape
    assert changed[: h // 3, : w // 3].any()  # the scale bar, bottom left (row 0 = bottom)
    assert changed[:, -w // 8 :].sum() > 100  # the legend ramp on the right
    from pointao.pointao_addon.core import colormaps

    top = colormaps.apply([1.0], "viridis", 0, 1)[0, :3]  # the ramp's top colour appears
    bottom = colormaps.apply([0.0], "viridis", 0, 1)[0, :3]  # linear colours, as the map gives them
    ramp = fancy[:, -w // 8 :, :3]
    assert (np.abs(ramp - top).max(axis=2) < 0.1).any() and (np.abs(ramp - bottom).max(axis=2) < 0.03).any()
