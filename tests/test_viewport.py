"""The viewport path: view_draw cannot run in the bpy module (no windows), so it is a thin
shell around frame_from_view + the same chain; here that path gets viewport-like matrices."""

import numpy as np
import pytest

from pointao.pointao_addon.core.frame import ChainConfig, clip_from_projection

from helpers import BG_DEPTH, assert_finite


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


def test_viewport_redraws_reuse_the_arrays_of_unchanged_geometry(blender, clean_scene, gpu):
    """A redraw with the same geometry key takes the last frame's arrays (nothing filtered or
    copied again) with the new camera, and renders what a frame made afresh renders; a moved
    object makes a new frame."""
    from pointao.pointao_addon.blender.blender_scene import points_object
    from pointao.pointao_addon.blender.scene_data import frame_from_view
    from pointao.pointao_addon.core.frame import look_at, perspective

    bpy = blender
    a = points_object("a", np.random.default_rng(1).normal(size=(400, 3)), 0.2)
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()
    cache, versions = {}, {}
    window = perspective(0.8, 4 / 3, 0.1, 100.0)
    f1 = frame_from_view(dg, 64, 48, look_at((0, -8, 2), (0, 0, 0)), window, True, cache, versions)
    view2 = look_at((5, -6, 3), (0, 0, 0))
    f2 = frame_from_view(dg, 32, 24, view2, window, True, cache, versions, previous=f1)
    assert f2.points is f1.points and f2.colors is f1.colors and f2.geometry_key == f1.geometry_key
    assert (f2.width, f2.height) == (32, 24) and np.array_equal(f2.view, view2) and (f1.width, f1.height) == (64, 48)
    fresh = frame_from_view(dg, 32, 24, view2, window, True)
    cfg = ChainConfig()
    p2, pf = gpu(f2, cfg), gpu(fresh, cfg)
    assert (pf["Depth"] < 1e9).sum() > 20
    for name in ("Combined", "AO", "Depth"):
        np.testing.assert_array_equal(p2[name], pf[name])
    a.location.x += 1.0
    bpy.context.view_layer.update()
    f3 = frame_from_view(
        bpy.context.evaluated_depsgraph_get(), 32, 24, view2, window, True, cache, versions, previous=f2
    )
    assert f3.points is not f2.points and f3.geometry_key != f2.geometry_key
    np.testing.assert_allclose(f3.points[:, 0], f2.points[:, 0] + 1.0, atol=1e-5)


def test_preview_settings_are_cheaper():
    from pointao.pointao_addon.core.frame import PREVIEW_POINT_BUDGET, preview_config

    full = ChainConfig.from_preset("ULTRA", strength=1.7)
    p = preview_config(full)
    assert (p.levels, p.samples, p.strength) == (2, 8, 1.7)
    assert full.point_budget == 0 and p.point_budget == PREVIEW_POINT_BUDGET > 0  # the budget: only while moving
    assert preview_config(full, 0).point_budget == 0
    assert (full.levels, full.samples) == (5, 32)


def test_refine_timer_wakes_when_the_view_has_been_still_long_enough(blender):
    """The refine timer's next wake-up: the rest of REFINE_DELAY after the last move (not a
    fixed polling step), 0 once the view has been still that long."""
    from pointao.pointao_addon.blender.engine import REFINE_DELAY, refine_wait

    assert 0.0 < REFINE_DELAY <= 0.15  # the refined picture within 0.5 s (docs/benchmarks/viewport.md)
    assert refine_wait(10.0, 10.0) == pytest.approx(REFINE_DELAY)
    assert refine_wait(10.0, 10.0 + 0.3 * REFINE_DELAY) == pytest.approx(0.7 * REFINE_DELAY)
    assert refine_wait(10.0, 10.0 + REFINE_DELAY) == pytest.approx(0.0, abs=1e-12)  # (float rounding)
    assert refine_wait(10.0, 11.0 + REFINE_DELAY) == 0.0  # never negative
    # a move after the timer was set pushes the wake-up to that move plus the delay
    assert refine_wait(10.25, 10.3, delay=0.1) == pytest.approx(0.05)
