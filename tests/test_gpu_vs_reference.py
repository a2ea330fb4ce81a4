"""The GLSL chain against its NumPy twin (pointao_addon/reference.py) on the same G-buffer."""

import numpy as np
import pytest

from pointao.pointao_addon import demos
from pointao.pointao_addon import reference as ref
from pointao.pointao_addon.frame import ChainConfig, FrameInput, look_at, orthographic, perspective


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
    fr = argon_frame(width, height, ortho)
    cfg = ChainConfig(method="POINTAO", levels=levels, samples=samples, blur=False)
    p = gpu(fr, cfg, keep=True)
    renderer = p["_renderer"]
    try:
        geo0 = p["_geo"]
        pyramid = ref.build_pyramid(geo0, levels)
        # the pyramid itself
        for lvl in range(1, levels):
            g = renderer.targets[f"level{lvl}"].read(0, 4)
            assert g.shape == pyramid[lvl].shape
            np.testing.assert_allclose(g[..., 1], pyramid[lvl][..., 1], atol=1e-5)
            fg = pyramid[lvl][..., 1] > 0
            np.testing.assert_allclose(g[..., 0][fg], pyramid[lvl][..., 0][fg], rtol=1e-5)
        params = fr.ao_params(cfg)
        ref_ao = ref.pointao(pyramid, params)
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
    raw = ref.pointao(ref.build_pyramid(p["_geo"], 3), params)
    ok, share, worst = agree(p["AO"], ref.blur(raw, p["_geo"], params))
    assert ok, f"only {share:.4f} of pixels within 0.02 (worst {worst:.3f})"


def test_ssao_matches_reference(gpu):
    fr = argon_frame(88, 66)
    cfg = ChainConfig(method="SSAO", samples=16, blur=False)
    p = gpu(fr, cfg)
    ref_ao = ref.ssao(p["_geo"], fr.proj, fr.ao_params(cfg))
    ok, share, worst = agree(p["AO"], ref_ao)
    assert ok, f"only {share:.4f} of pixels within 0.02 (worst {worst:.3f})"
    fg = p["_geo"][..., 1] > 0
    assert 0.3 < ref_ao[fg].mean() < 0.9  # Crytek SSAO: flat parts read about 0.5
