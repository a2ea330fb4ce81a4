"""The GLSL chain against its NumPy twin (pointao_addon/core/reference.py) on the same G-buffer."""

import numpy as np
import pytest

from pointao.pointao_addon.core import contract, demos
from pointao.pointao_addon.core import reference as ref
from pointao.pointao_addon.core.frame import ChainConfig, FrameInput, look_at, orthographic, perspective


def argon_frame(width, height, ortho=False, n=4000):
    d = demos.argon(n)
    pts = np.column_stack([d.positions, d.radii])
    centre = np.zeros(3)
    radius = float(np.linalg.norm(d.positions.max(0) - d.positions.min(0))) / 2
    eye = centre + 2.6 * radius * np.array([-0.6, -0.6, 0.5])
    aspect = width / height
    near, far = 0.5 * radius, 5 * radius
    proj = orthographic(2.2 * radius, aspect, near, far) if ortho else perspective(0.8, aspect, near, far)
    return FrameInput(width, height, look_at(eye, centre), proj, near, far, ortho, pts, d.colors)


def agree(gpu_ao, ref_ao, tol=0.02, share=0.99):
    close = np.abs(gpu_ao - ref_ao) <= tol
    return close.mean() >= share, close.mean(), float(np.abs(gpu_ao - ref_ao).max())


CASES = [
    pytest.param(96, 72, False, 3, 12, id="persp-L3-S12"),
    pytest.param(123, 77, True, 3, 12, id="ortho-odd-size-L3"),
    pytest.param(101, 64, False, 1, 8, id="persp-L1"),
    pytest.param(80, 80, False, 5, 24, id="persp-L5-S24"),
]


@pytest.mark.parametrize("width,height,ortho,levels,samples", CASES)
def test_pointao_matches_reference(gpu, width, height, ortho, levels, samples):
    """Every level evaluated at full resolution (the paper's chain, half_res_outer off)."""
    fr = argon_frame(width, height, ortho)
    cfg = ChainConfig(method="POINTAO", levels=levels, samples=samples, blur=False, half_res_outer=False)
    p = gpu(fr, cfg, keep=True)
    renderer = p["_renderer"]
    try:
        geo0 = p["_geo"]
        params = fr.ao_params(cfg)
        pyramid = ref.build_pyramid(geo0, levels, params)
        # the pyramid itself
        for lvl in range(1, levels):
            g = renderer.targets[f"level{lvl}"].read("geo", 4)
            assert g.shape == pyramid[lvl].shape
            np.testing.assert_allclose(g[..., 1], pyramid[lvl][..., 1], atol=1e-5)
            fg = pyramid[lvl][..., 1] > 0
            np.testing.assert_allclose(g[..., 0][fg], pyramid[lvl][..., 0][fg], rtol=1e-5)
            np.testing.assert_allclose(g[..., 2][fg], pyramid[lvl][..., 2][fg], rtol=1e-4)  # thickness
        ref_ao = ref.pointao(pyramid, params, split=cfg.half_res_outer)
        ok, share, worst = agree(p["AO"], ref_ao)
        assert ok, f"only {share:.4f} of pixels within 0.02 (worst {worst:.3f})"
        assert 0.2 < (geo0[..., 1] > 0).mean() < 0.9  # the scene really fills the image
        assert ref_ao[geo0[..., 1] > 0].min() < 0.9  # and there is occlusion to compare
    finally:
        renderer.free()


def test_blur_matches_reference(gpu):
    fr = argon_frame(90, 70)
    cfg = ChainConfig(method="POINTAO", levels=3, samples=12, blur=True)
    p = gpu(fr, cfg)
    params = fr.ao_params(cfg)
    raw = ref.pointao(ref.build_pyramid(p["_geo"], 3, params), params, split=cfg.half_res_outer)
    ok, share, worst = agree(p["AO"], ref.blur(raw, p["_geo"], params))
    assert ok, f"only {share:.4f} of pixels within 0.02 (worst {worst:.3f})"


def test_gtao_matches_reference(gpu):
    fr = argon_frame(90, 70)
    cfg = ChainConfig(method="GTAO", blur=False)
    p = gpu(fr, cfg)
    assert p["_stages"] == ["upload", "gbuffer", "gtao", "shade"]
    ref_ao = ref.gtao(p["_geo"], fr.ao_params(cfg))
    ok, share, worst = agree(p["AO"], ref_ao)
    assert ok, f"only {share:.4f} of pixels within 0.02 (worst {worst:.3f})"
    fg = p["_geo"][..., 1] > 0
    assert 0.3 < ref_ao[fg].mean() < 0.95 and ref_ao[fg].min() < 0.5


def test_gbuffer_thickness_is_the_sphere_diameter_and_marks_faces(gpu):
    fr = argon_frame(64, 48)
    p = gpu(fr, ChainConfig(method="PHONG"))
    fg = p["_geo"][..., 1] > 0
    np.testing.assert_allclose(p["_geo"][..., 4][fg], 2 * fr.points[0, 3])  # every argon atom has r = 0.5
    assert np.all(p["_geo"][..., 4][~fg] == 0)


def test_ssao_matches_reference(gpu):
    fr = argon_frame(88, 66)
    cfg = ChainConfig(method="SSAO", samples=16, blur=False)
    p = gpu(fr, cfg)
    ref_ao = ref.ssao(p["_geo"], fr.proj, fr.ao_params(cfg))
    ok, share, worst = agree(p["AO"], ref_ao)
    assert ok, f"only {share:.4f} of pixels within 0.02 (worst {worst:.3f})"
    fg = p["_geo"][..., 1] > 0
    assert 0.3 < ref_ao[fg].mean() < 0.9  # Crytek SSAO: flat parts read about 0.5


@pytest.mark.parametrize("width,height,levels", [(96, 72, 3), (123, 77, 4)], ids=["persp-L3", "odd-size-L4"])
def test_half_resolution_outer_levels_match_reference(gpu, width, height, levels):
    fr = argon_frame(width, height, ortho=width % 2 == 1)
    cfg = ChainConfig(method="POINTAO", levels=levels, samples=12, blur=False, half_res_outer=True)
    p = gpu(fr, cfg, keep=True)
    renderer = p["_renderer"]
    try:
        assert p["_stages"] == ["upload", "gbuffer", "pyramid", "pointao_outer", "pointao", "shade"]
        params = fr.ao_params(cfg)
        pyramid = ref.build_pyramid(p["_geo"], levels, params)
        outer = renderer.targets["ao_outer"].read("ao", 4)[..., :2]
        want = ref.outer_levels(pyramid, params)
        fg = want[..., 1] < contract.BACKGROUND_Z
        assert np.array_equal(outer[..., 1] < contract.BACKGROUND_Z, fg)
        assert (np.abs(outer[..., 0] - want[..., 0])[fg] <= 0.02).mean() >= 0.99
        ref_ao = ref.pointao(pyramid, params, split=True)
        ok, share, worst = agree(p["AO"], ref_ao)
        assert ok, f"only {share:.4f} of pixels within 0.02 (worst {worst:.3f})"
        # and the split chain stays close to evaluating every level at full resolution: it draws
        # the far shells' rays on a quarter of the pixels, so it differs in noise, not in the picture
        exact = ref.blur(ref.pointao(pyramid, params), p["_geo"], params)
        split = ref.blur(ref_ao, p["_geo"], params)
        fgp = p["_geo"][..., 1] > 0
        d = np.where(fgp, split - exact, 0)
        hh, ww = (d.shape[0] // 8) * 8, (d.shape[1] // 8) * 8
        full = fgp[:hh, :ww].reshape(hh // 8, 8, ww // 8, 8).all(axis=(1, 3))
        blocks = d[:hh, :ww].reshape(hh // 8, 8, ww // 8, 8).mean(axis=(1, 3))[full]
        print(f"split vs exact: 8x8 block means abs {np.abs(blocks).mean():.4f}, bias {d[fgp].mean():+.4f}")
        # (the contact term and the far shells combine as nested, min(), and the far term is the
        # mean over the rays the pixel's own near shell lets through: the half-resolution term
        # takes both from one pixel of each 2 x 2 block, which shifts this sub-pixel argon by
        # about -0.032 on average)
        assert full.sum() >= 10 and np.abs(blocks).mean() < 0.04 and abs(d[fgp].mean()) < 0.04
    finally:
        renderer.free()
