"""The viewport path: view_draw cannot run in the bpy module (no windows), so it is a thin
shell around frame_from_view + the same chain; here that path gets viewport-like matrices."""

import numpy as np
import pytest

from pointao.pointao_addon.frame import ChainConfig, clip_from_projection

from conftest import assert_finite


def scene_with_points(bpy, scene, ortho):
    from pointao.pointao_addon.blender_scene import frame_camera, points_object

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
    from pointao.pointao_addon.scene_data import frame_from_scene, frame_from_view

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
    assert (a["Depth"] < 1e9).mean() > 0.1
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
