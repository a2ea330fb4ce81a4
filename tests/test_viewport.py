"""The viewport path: view_draw cannot run in the bpy module (no windows), so it is a thin
shell around frame_from_view + the same chain; here that path gets viewport-like matrices."""

import numpy as np
import pytest
from helpers import BG_DEPTH, assert_finite

from pointao.pointao_addon.core.frame import ChainConfig, clip_from_projection


def scene_with_points(bpy, scene, ortho):
    from pointao.pointao_addon.blender.blender_scene import frame_camera, points_object

    rng = np.random.default_rng(3)
    points_object("p", rng.normal(size=(2000, 3)) * (2, 2, 0.5), 0.08)
    scene.render.resolution_x, scene.render.resolution_y = 123, 77  # not multiples of 8
    cam = frame_camera(scene, (-4.5, -4.5, -1.5), (4.5, 4.5, 1.5))
    if ortho:
        cam.data.type = "ORTHO"
        cam.data.ortho_scale = 9.0
    return cam


@pytest.mark.parametrize("ortho", [False, True], ids=["perspective", "orthographic"])
def test_viewport_matrices_give_the_final_render(blender, clean_scene, gpu, ortho):
    from pointao.pointao_addon.blender.scene_data import frame_from_scene, frame_from_view

    bpy = blender
    cam = scene_with_points(bpy, clean_scene, ortho)
    dg = bpy.context.evaluated_depsgraph_get()
    final = frame_from_scene(dg, 123, 77)
    # what a viewport in camera view hands over: view matrix, window matrix, region size
    window = cam.calc_matrix_camera(dg, x=123, y=77)
    view = cam.matrix_world.inverted()
    viewport = frame_from_view(dg, 123, 77, view, window, not ortho)
    assert viewport.near == pytest.approx(final.near, rel=1e-5)
    assert viewport.far == pytest.approx(final.far, rel=1e-5)
    cfg = clean_scene.pointao.chain_config(clean_scene)
    a, b = gpu(final, cfg), gpu(viewport, cfg)
    assert_finite(b)
    assert (a["Depth"] < BG_DEPTH).mean() > 0.1
    for name in ("Combined", "AO", "Normal"):
        np.testing.assert_allclose(b[name], a[name], atol=1e-4)
    np.testing.assert_allclose(b["Depth"], a["Depth"], rtol=1e-5)


def test_clip_from_blender_window_matrices(blender, clean_scene):
    bpy = blender
    cam = clean_scene.camera
    cam.data.clip_start, cam.data.clip_end = 0.02, 750.0
    for kind in ("PERSP", "ORTHO"):
        cam.data.type = kind
        dg = bpy.context.evaluated_depsgraph_get()
        m = np.array(cam.evaluated_get(dg).calc_matrix_camera(dg, x=101, y=57), float)
        # float32 matrices: the far end of a 1 : 37500 range is good to about 0.1 %
        assert clip_from_projection(m, kind == "ORTHO") == pytest.approx((0.02, 750.0), rel=2e-3)


@pytest.mark.parametrize("size", [(1, 1), (7, 3), (333, 17)])
def test_odd_region_sizes(gpu, size):
    from scenes import frame

    fr = frame([[0, 0, 0, 1.0], [0.5, 1, 0.2, 0.7]], width=size[0], height=size[1])
    p = gpu(fr, ChainConfig(levels=5))
    assert_finite(p)
    assert p["Combined"].shape == (size[1], size[0], 4)


def test_viewport_reads_only_edited_objects_again(blender, clean_scene):
    """The viewport's geometry cache: depsgraph updates (as view_update receives them) bump
    an edited object's version; other objects are not read from Blender again."""
    from pointao.pointao_addon.blender.blender_scene import points_object
    from pointao.pointao_addon.blender.scene_data import bump_versions, collect

    bpy = blender
    a = points_object("a", np.random.default_rng(1).normal(size=(100, 3)), 0.1)
    b = points_object("b", np.random.default_rng(2).normal(size=(50, 3)) + 5, 0.1)
    versions, cache, bumped = {}, {}, []

    def on_update(scene, depsgraph):
        bumped.extend(bump_versions(versions, depsgraph.updates))

    bpy.app.handlers.depsgraph_update_post.append(on_update)
    try:
        bpy.context.view_layer.update()
        dg = bpy.context.evaluated_depsgraph_get()
        g1 = collect(dg, 0.1, cache, versions)
        parts = {k[0]: v[1] for k, v in cache.items()}
        bumped.clear()
        b.data.attributes["position"].data[0].vector = (9.0, 9.0, 9.0)  # edit b's geometry
        b.data.update()
        bpy.context.view_layer.update()
        assert bumped == ["b"]
        g2 = collect(bpy.context.evaluated_depsgraph_get(), 0.1, cache, versions)
        again = {k[0]: v[1] for k, v in cache.items()}
        assert again["a"] is parts["a"]  # not read again
        assert again["b"] is not parts["b"]
        world = np.array(b.matrix_world) @ np.array([9.0, 9.0, 9.0, 1.0])  # the vertex is object-local
        assert g2.arrays()[0][100, :3].tolist() == pytest.approx(world[:3].tolist(), abs=1e-4)
        assert g1.batches[0][0] == g2.batches[0][0] and g1.batches[1][0] != g2.batches[1][0]
        a.location.x += 1.0  # a transform is caught by the matrix in the stamp
        bpy.context.view_layer.update()
        collect(bpy.context.evaluated_depsgraph_get(), 0.1, cache, versions)
        assert {k[0]: v[1] for k, v in cache.items()}["a"] is not parts["a"]
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(on_update)


def test_preview_settings_are_cheaper():
    from pointao.pointao_addon.core.frame import preview_config

    full = ChainConfig.from_preset("ULTRA", strength=1.7)
    p = preview_config(full)
    assert (p.levels, p.samples, p.strength) == (2, 8, 1.7)
    assert (full.levels, full.samples) == (5, 32)
