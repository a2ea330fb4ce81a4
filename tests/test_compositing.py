"""PointAO's AO onto a Cycles render of the same view, through the 'PointAO Combine' group."""

import numpy as np
import pytest

from helpers import BG_DEPTH


def test_ao_composited_over_cycles_lines_up_and_multiplies(blender, clean_scene, tmp_path):
    bpy = blender
    from pointao.pointao_addon.blender import compositor, importer
    from pointao.pointao_addon.blender.blender_scene import frame_camera

    rng = np.random.default_rng(4)
    pts = rng.normal(size=(300, 3)) * (1.5, 1.5, 0.6)
    importer.build_object(bpy.context, "blob", pts, np.full(300, 0.3, np.float32), None, {}, (pts.min(0), pts.max(0)))
    scene = clean_scene
    scene.render.resolution_x, scene.render.resolution_y = 96, 64
    frame_camera(scene, pts.min(0) - 0.3, pts.max(0) + 0.3)
    scene.render.film_transparent = True
    ao_img = compositor.render_ao_image(scene)  # PointAO, same camera and size
    ao = np.empty(96 * 64 * 4, np.float32)
    ao_img.pixels.foreach_get(ao)
    ao = ao.reshape(64, 96, 4)[..., 0]
    from pointao.pointao_addon.blender import engine

    scene.render.engine = "POINTAO"
    with engine.capture() as cap:
        bpy.ops.render.render()
    fg_pointao = cap.last.passes["Depth"] < BG_DEPTH

    scene.render.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.use_denoising, scene.cycles.device = 8, False, "CPU"
    assert bpy.ops.scene.pointao_composite_ao(strength=1.0) == {"FINISHED"}  # what the button does
    group = next(n for n in compositor.compositor_tree(scene).nodes if n.bl_idname == "CompositorNodeGroup")
    assert group.node_tree.name == "PointAO Combine"
    st = scene.render.image_settings
    st.file_format, st.color_depth, st.exr_codec, st.color_mode = "OPEN_EXR", "32", "NONE", "RGBA"
    scene.render.use_file_extension = False
    scene.render.filepath = str(tmp_path / "with_ao.exr")
    bpy.ops.render.render(write_still=True)
    group.inputs["Strength"].default_value = 0.0
    scene.render.filepath = str(tmp_path / "plain.exr")
    bpy.ops.render.render(write_still=True)
    from pointao.pointao_addon.blender.headless import read_image

    with_ao, plain = read_image(tmp_path / "with_ao.exr"), read_image(tmp_path / "plain.exr")

    # edges at the same pixels: Cycles' coverage against PointAO's
    fg_cycles = plain[..., 3] > 0.5
    inter, union = (fg_cycles & fg_pointao).sum(), (fg_cycles | fg_pointao).sum()
    assert union > 300 and inter / union > 0.93
    # the composite is the Cycles image times the AO, pixel for pixel
    np.testing.assert_allclose(with_ao[..., :3], plain[..., :3] * ao[..., None], atol=2e-3)
    assert ao[fg_pointao].min() < 0.95  # there is AO to see


def test_compositing_twice_reuses_its_nodes(blender, clean_scene):
    from pointao.pointao_addon.blender.compositor import composite_ao_over_render, compositor_tree

    bpy = blender
    img = bpy.data.images.new("ao", 4, 4, float_buffer=True)
    first = composite_ao_over_render(clean_scene, img, 0.5)
    count = len(compositor_tree(clean_scene).nodes)
    second = composite_ao_over_render(clean_scene, img, 0.8)
    tree = compositor_tree(clean_scene)
    assert second == first and len(tree.nodes) == count  # no second Group/Image pair
    assert second.inputs["Strength"].default_value == pytest.approx(0.8)
    assert all(link.from_node.name != "" for link in tree.links) and second.outputs["Image"].is_linked
