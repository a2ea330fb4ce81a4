"""The NumPy reference of the AO maths and its guards (pure: no bpy, milliseconds)."""

import numpy as np
import pytest

from pointao.pointao_addon import reference as ref


def flat_geo(h, w, z=5.0, normal=(0, 0, 1), cov=None):
    g = np.zeros((h, w, 4), np.float32)
    g[..., 0] = z
    g[..., 1] = 1 if cov is None else cov
    g[..., 2:4] = ref.oct_encode(np.broadcast_to(np.asarray(normal, np.float32), (h, w, 3)))
    if cov is not None:
        g[..., 0] *= cov > 0
    return g


def test_octahedral_round_trip_covers_the_sphere():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(5000, 3)).astype(np.float32)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n[:3] = [[0, 0, 1], [0, 0, -1], [1, 0, 0]]
    back = ref.oct_decode(ref.oct_encode(n))
    assert np.abs(back - n).max() < 1e-5
    assert np.all(np.abs(ref.oct_encode(n)) <= 1)


def test_safe_normalize_guards_zero_vectors():
    v = np.array([[0, 0, 0], [3, 0, 4]], np.float32)
    out = ref.safe_normalize(v, np.array([0, 0, 1], np.float32))
    np.testing.assert_allclose(out, [[0, 0, 1], [0.6, 0, 0.8]], atol=1e-7)


def test_kernel_is_in_the_hemisphere_and_not_normalised():
    k = ref.sample_kernel(5, 32)
    assert k.shape == (5, 32, 3) and k.dtype == np.float32
    assert np.all(k[..., 2] >= 0)
    lengths = np.linalg.norm(k, axis=-1)
    assert lengths.min() >= 0.2 - 1e-6 and lengths.max() <= 1 + 1e-6
    # the directions are uniform in height, so E<w/|w|, z> = 1/2 (COSINE_NORM = 2)
    cos = k[..., 2] / lengths
    assert cos.mean() == pytest.approx(1 / ref.COSINE_NORM, abs=0.01)
    np.testing.assert_array_equal(ref.sample_kernel(5, 32), k)  # deterministic


def test_level_sizes_round_up_odd_sizes():
    assert ref.level_sizes(123, 77, 4) == [(123, 77), (62, 39), (31, 20), (16, 10)]
    assert ref.level_sizes(1, 1, 3) == [(1, 1), (1, 1), (1, 1)]


def test_pyramid_keeps_background_out_of_foreground_depth():
    # a foreground square at depth 2 on background: no level may blend in the background's 0
    cov = np.zeros((32, 32), np.float32)
    cov[8:24, 8:24] = 1
    g = flat_geo(32, 32, z=2.0, cov=cov)
    pyr = ref.build_pyramid(g, 4)
    for lvl in pyr[1:]:
        fg = lvl[..., 1] > 0
        np.testing.assert_allclose(lvl[..., 0][fg], 2.0, rtol=1e-6)
        assert np.all(lvl[..., 1] <= 1) and np.all(lvl[..., 1] >= 0)
        assert 0 < lvl[..., 1][fg].min() < 1  # partial coverage at the silhouette
    assert pyr[1][..., 1].max() == pytest.approx(1.0)  # full inside
    # binomial weights: a unit impulse at pixel 4 reaches texel 2 with weight 3/8 and
    # texel 1 with 1/8 per axis; total coverage shrinks with the area (1/4)
    imp = flat_geo(8, 8, cov=np.pad(np.ones((1, 1), np.float32), ((4, 3), (4, 3))))
    c = ref.downsample(imp)[..., 1]
    assert c[2, 2] == pytest.approx(9 / 64) and c[1, 1] == pytest.approx(1 / 64) and c[1, 2] == pytest.approx(3 / 64)
    assert c.sum() == pytest.approx(1 / 4)


def test_radius_grows_with_level_and_depth_and_never_divides_by_zero():
    zoom = np.float32(2.0)
    assert ref.radius_for_level(1, 1.5, zoom, np.float32(0)) == pytest.approx(2 * 2.5)
    assert ref.radius_for_level(3, 1.5, zoom, np.float32(0)) == pytest.approx(2 * 13.5)
    # d = 1 (far plane, background) is finite: at most 1 / (1 - 0.75) = 4x
    far = ref.radius_for_level(2, 1.5, zoom, np.float32(1.0))
    assert np.isfinite(far) and far == pytest.approx(4 * 2 * 7)


def test_depth_lambda_follows_the_level_radius_and_keeps_smoothstep_edges_ordered():
    radii = np.array([0.0, 0.01, 0.1, 1.0], np.float32)
    lam = ref.depth_lambda(radii, 2.0, 2.0)
    assert np.all(np.isfinite(lam)) and np.all(lam >= 2 * ref.DEPTH_BIAS)
    np.testing.assert_allclose(lam[2:], [0.1, 1.0], rtol=1e-6)
    assert np.all(ref.depth_lambda(radii, 2.0, 0.0) == np.float32(2 * ref.DEPTH_BIAS))  # falloff 0


def params(**kw):
    base = dict(levels=3, samples=12, z_lo=4.0, diameter=2.0, ppu_coeff=200.0, ortho=False)
    base.update(kw)
    return ref.AOParams(**base)


def test_flat_wall_facing_the_camera_is_unoccluded():
    g = flat_geo(40, 40)
    ao = ref.pointao(ref.build_pyramid(g, 3), params())
    assert np.all(ao == 1.0)


def test_step_occludes_the_lower_side_only():
    # left half nearer the camera (a step up): the far side next to the step is darker
    g = flat_geo(40, 60, z=5.0)
    g[:, :30, 0] = 4.85  # a step about one level radius high
    ao = ref.pointao(ref.build_pyramid(g, 3), params())
    beside = ao[:, 31:35].mean()  # beside the step, on the far side
    assert beside < 0.96
    assert ao[:, 50:].mean() > beside + 0.03
    assert ao[:, :28].min() > 0.99  # the near side sees nothing above it


def test_all_samples_off_screen_skips_the_level_without_nan():
    g = flat_geo(1, 1)
    ao = ref.pointao(ref.build_pyramid(g, 3), params(ppu_coeff=1e6))
    assert ao.shape == (1, 1) and ao[0, 0] == 1.0


@pytest.mark.parametrize("strength", [0.0, 8.0])
def test_strength_extremes_stay_in_range(strength):
    g = flat_geo(40, 60, z=5.0)
    g[:, :30, 0] = 4.9
    ao = ref.pointao(ref.build_pyramid(g, 3), params(strength=strength))
    assert np.all(np.isfinite(ao)) and ao.min() >= 0 and ao.max() <= 1
    if strength == 0:
        assert np.all(ao == 1)
    else:
        assert ao.min() < 0.5


def test_blur_averages_the_rotation_tile_but_not_across_depth_edges():
    g = flat_geo(16, 16, z=5.0)
    g[:, 8:, 0] = 9.0  # a depth edge at column 8
    ao = np.tile(np.array([[0.2, 1.0], [1.0, 0.2]], np.float32), (8, 8))
    p = params()
    b = ref.blur(ao, g, p)
    assert np.allclose(b[4:12, 2:6], 0.6, atol=1e-6)  # the 4x4 tile averages out
    ao2 = np.where(np.arange(16)[None, :] < 8, 0.0, 1.0).astype(np.float32) * np.ones((16, 1), np.float32)
    b2 = ref.blur(ao2, g, p)
    np.testing.assert_array_equal(b2, ao2)  # no bleeding across the edge
