"""Hard cases stay numerically stable: the GPU chain (and its NumPy twin where it applies)
on scales, clip ranges, focal lengths, huge coordinates, degenerate data and extreme
parameters. See docs/numerics.md for the guard behind each case."""

import numpy as np
import pytest

from pointao.pointao_addon.core import demos
from pointao.pointao_addon.core import reference as ref
from pointao.pointao_addon.core.frame import (
    ChainConfig,
    FrameInput,
    look_at,
    orthographic,
    perspective,
    three_quarter_view,
)

from helpers import BG_DEPTH, assert_finite

CFG = ChainConfig(method="POINTAO", levels=3, samples=12)


def cluster(n=3000, seed=4):
    """A dense blob with a dent: plenty of occlusion at every level."""
    d = demos.argon(n, seed=seed)
    return np.column_stack([d.positions, d.radii])


def framed(points, width=96, height=72, ortho=False, fov=0.6, clip=None, shift=(0.0, 0.0, 0.0), scale=1.0):
    pts = np.asarray(points, np.float64).copy()
    pts[:, :3] = pts[:, :3] * scale + np.asarray(shift, np.float64)
    pts[:, 3] *= scale
    lo, hi = pts[:, :3].min(0) - pts[:, 3].max(), pts[:, :3].max(0) + pts[:, 3].max()
    eye, view, near, far = three_quarter_view(lo, hi, fov, width / height)
    if clip is not None:
        near, far = clip[0] * scale, clip[1] * scale
    if ortho:
        size = float(np.linalg.norm(hi - lo))
        proj = orthographic(size, width / height, near, far)
    else:
        proj = perspective(fov, width / height, near, far)
    return FrameInput(width, height, view, proj, near, far, ortho, pts)


def fg_agree(a, b, fg, tol=0.02, share=0.99):
    close = np.abs(a - b)[fg] <= tol
    return close.mean() >= share, float(close.mean())


def check_ranges(p, fr):
    assert_finite(p)
    assert np.all((p["AO"] >= 0) & (p["AO"] <= 1))
    fg = p["Depth"] < BG_DEPTH
    if fg.any():
        assert np.all(p["Depth"][fg] >= fr.near * (1 - 1e-5)) and np.all(p["Depth"][fg] <= fr.far * (1 + 1e-5))
        np.testing.assert_allclose(np.linalg.norm(p["Normal"][fg], axis=-1), 1, atol=2e-3)
    assert np.all((p["Combined"] >= 0) & (p["Combined"] <= 2))
    return fg


# ------------------------------------------------------------------ invariances
@pytest.mark.parametrize("scale", [1e-3, 1e4])
@pytest.mark.parametrize("ortho", [False, True], ids=["persp", "ortho"])
def test_scaling_scene_and_camera_together_gives_the_same_ao(gpu, scale, ortho):
    pts = cluster()
    a = gpu(framed(pts, ortho=ortho), CFG)
    b = gpu(framed(pts, ortho=ortho, scale=scale), CFG)
    fg = (a["Depth"] < BG_DEPTH) & (b["Depth"] < BG_DEPTH)
    assert fg.mean() > 0.2
    ok, share = fg_agree(a["AO"], b["AO"], fg)
    assert ok, share
    assert a["AO"][fg].min() < 0.8  # there is occlusion to compare


@pytest.mark.parametrize("shift", [(6.0e5, 5.0e6, 10.0), (6.4e6, 1.2e5, -3.0e5)], ids=["UTM", "ECEF"])
def test_huge_coordinates_render_like_the_origin(gpu, shift):
    pts = cluster()
    a = gpu(framed(pts), CFG)
    b = gpu(framed(pts, shift=np.array(shift)), CFG)
    fg = (a["Depth"] < BG_DEPTH) & (b["Depth"] < BG_DEPTH)
    assert (fg == (a["Depth"] < BG_DEPTH)).mean() > 0.999
    np.testing.assert_allclose(b["Depth"][fg], a["Depth"][fg], rtol=1e-5)
    ok, share = fg_agree(a["AO"], b["AO"], fg)
    assert ok, share


def test_clip_range_does_not_change_the_picture(gpu):
    pts = cluster()
    base = framed(pts)
    zc = -(base.view @ np.append(base.bounds()[0], 1))[2]
    runs = [gpu(framed(pts, clip=c), CFG) for c in [(1e-3, 1e2 * zc / 50), (1e-1, 1e7)]]
    fg = (runs[0]["Depth"] < BG_DEPTH) & (runs[1]["Depth"] < BG_DEPTH)
    assert fg.mean() > 0.2
    np.testing.assert_allclose(runs[1]["Depth"][fg], runs[0]["Depth"][fg], rtol=1e-4)
    ok, share = fg_agree(runs[0]["AO"], runs[1]["AO"], fg)
    assert ok, share


@pytest.mark.parametrize("focal_mm", [8, 35, 200, 1000])
def test_focal_lengths_from_8_to_1000_mm(gpu, focal_mm):
    fov = 2 * np.arctan(18.0 / focal_mm)  # 36 mm sensor
    fr = framed(cluster(), fov=fov)
    fg = check_ranges(gpu(fr, CFG), fr)
    assert fg.mean() > 0.05


def test_resolution_invariance(gpu):
    """AO at 2x the resolution against the 1x image, compared as means over blocks of 4 x 4
    pixels at 1x (8 x 8 at 2x) that are foreground in both, at a size where the spheres are
    resolved (radius about 2 px at 1x). Per pixel, both images carry the estimator's sampling
    noise (S rays, turned per pixel), which no resolution change can reproduce, so blocks are
    compared: within 0.15 on 95 % of blocks, and no systematic shift beyond 0.03. Measured
    here: 0.120 and +0.011 (the near shell alone: 0.058 and -0.007). At 96 x 72, where the
    spheres are about a pixel, 0.178 and +0.019: the shift holds there too, the block
    differences are the sampling noise and the sphere-scale structure 2x resolves."""
    pts = cluster(3000)
    a = gpu(framed(pts, 192, 144), CFG)
    b = gpu(framed(pts, 384, 288), CFG)

    def blocks(img, fg, k):
        h, w = img.shape
        s = (h // k, k, w // k, k)
        return (
            np.where(fg, img, 0).reshape(s).sum(axis=(1, 3)) / np.maximum(fg.reshape(s).sum(axis=(1, 3)), 1),
            fg.reshape(s).all(axis=(1, 3)),
        )

    ma, fa = blocks(a["AO"], a["Depth"] < BG_DEPTH, 4)
    mb, fb = blocks(b["AO"], b["Depth"] < BG_DEPTH, 8)
    full = fa & fb
    diff = (mb - ma)[full]
    assert full.sum() > 60
    assert np.percentile(np.abs(diff), 95) <= 0.15, np.percentile(np.abs(diff), 95)
    assert abs(diff.mean()) <= 0.03, diff.mean()


# ------------------------------------------------------------------ depth extremes
def test_spheres_at_and_next_to_the_far_and_near_planes(gpu):
    view = look_at((0, -10, 0), (0, 0, 0))
    pts = [
        [0.0, 0.0, 0.0, 0.5],  # front at 9.5 = far - 0.5
        [1.0, 0.5 - 1e-6, 0.0, 0.5],  # front one micro-unit before the far plane
        [-1.0, 0.6, 0.0, 0.5],  # entirely beyond far: culled by the far plane
        [0.0, -9.9, 0.0, 0.05],  # crossing the near plane
    ]
    for ortho in (False, True):
        proj = orthographic(4, 1, 0.1, 10.0) if ortho else perspective(0.6, 1, 0.1, 10.0)
        fr = FrameInput(65, 65, view, proj, 0.1, 10.0, ortho, pts)
        p = gpu(fr, CFG)
        check_ranges(p, fr)
        assert p["Depth"][32, 32] == pytest.approx(9.5, rel=1e-5)


def test_camera_inside_a_sphere_and_points_behind_it(gpu):
    pts = np.vstack([cluster(2000), [[0, 0, 0, 500.0]]])  # a huge sphere around everything
    fr = framed(cluster(2000))
    fr2 = FrameInput(fr.width, fr.height, fr.view, fr.proj, fr.near, fr.far, False, pts)
    p = gpu(fr2, CFG)
    fg = check_ranges(p, fr2)
    assert fg.mean() > 0.2  # the enclosing sphere is culled, the cluster is visible


# ------------------------------------------------------------------ degenerate data
DEGENERATE = {
    "one point": [[0, 0, 0, 1.0]],
    "two coincident": [[0, 0, 0, 1.0], [0, 0, 0, 1.0]],
    "1e5 on 2 positions": np.repeat([[0, 0, 0, 1.0], [1.5, 0.5, 0, 1.0]], 50_000, axis=0),
    "inside one pixel": np.column_stack([np.random.default_rng(0).normal(size=(500, 3)) * 1e-4, np.full(500, 1e-5)]),
    "zero and huge radii": [[0, 0, 0, 0.0], [0, 0, 0, 1e6], [2, 0, 0, 1.0]],
}


@pytest.mark.parametrize("name", DEGENERATE)
def test_degenerate_data(gpu, name):
    pts = np.asarray(DEGENERATE[name], np.float64)
    fr = framed(pts[pts[:, 3] > 0][:1000] if name != "zero and huge radii" else [[2, 0, 0, 1.0]])
    fr = FrameInput(fr.width, fr.height, fr.view, fr.proj, fr.near, fr.far, False, pts)
    for cfg in (CFG, ChainConfig(method="SSAO")):
        check_ranges(gpu(fr, cfg), fr)


def test_empty_object_next_to_a_full_one(blender, clean_scene):
    from pointao.pointao_addon.blender import engine
    from pointao.pointao_addon.blender.blender_scene import frame_camera, points_object

    bpy = blender
    full = cluster(500)
    points_object("full", full[:, :3], 0.5)
    empty = bpy.data.objects.new("empty", bpy.data.meshes.new("empty"))
    clean_scene.collection.objects.link(empty)
    frame_camera(clean_scene, (-15, -15, -15), (15, 15, 15))
    with engine.capture() as cap:
        bpy.ops.render.render()
    assert cap.last.points == len(full)
    assert_finite(cap.last.passes)


# ------------------------------------------------------------------ parameters
PARAMS = {
    "L=1": dict(levels=1),
    "S=1": dict(samples=1),
    "L=8 S=64": dict(levels=8, samples=64),
    "radius 0": dict(radius_scale=0.0),
    "r0 0": dict(r0=0.0),
    "strength 0": dict(strength=0.0),
    "strength max": dict(strength=8.0),
    "thickness 0": dict(thickness=0.0),
    "depth scaling max": dict(depth_scaling=5.0),
}


@pytest.mark.parametrize("name", PARAMS)
def test_parameter_extremes_gpu_and_reference(gpu, name):
    fr = framed(cluster(2000), 64, 48)
    cfg = ChainConfig(method="POINTAO", blur=False, **PARAMS[name])
    p = gpu(fr, cfg)
    check_ranges(p, fr)
    c = cfg.clamped()
    params = fr.ao_params(c)
    reference = ref.pointao(ref.build_pyramid(p["_geo"], c.levels, params), params, split=c.half_res_outer)
    assert np.all(np.isfinite(reference))
    ok, share = fg_agree(p["AO"], reference, p["Depth"] < BG_DEPTH)
    assert ok, share
    if name in ("radius 0", "strength 0"):
        assert np.all(p["AO"] == 1)


def test_every_sample_of_a_level_off_screen(gpu):
    # one sphere filling a 3 x 3 image: the outer levels' radii land outside the image
    fr = FrameInput(
        3, 3, look_at((0, -3, 0), (0, 0, 0)), perspective(0.5, 1, 0.1, 10), 0.1, 10, False, [[0, 0, 0, 1.0]]
    )
    p = gpu(fr, ChainConfig(levels=5, samples=8, radius_scale=8.0))
    check_ranges(p, fr)
    assert np.all(p["AO"] == 1)
