"""The NumPy reference of the AO maths and its guards (pure: no bpy, milliseconds)."""

import numpy as np
import pytest

from pointao.pointao_addon.core import contract
from pointao.pointao_addon.core import reference as ref


def flat_geo(h, w, z=5.0, normal=(0, 0, 1), cov=None):
    """A G-buffer (twin layout) of a face at view depth z; background where cov is 0."""
    g = np.zeros((h, w, 5), np.float32)
    g[..., 4] = contract.SURFACE_MARK if cov is None else np.where(cov > 0, contract.SURFACE_MARK, 0)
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


def test_rays_are_cosine_distributed_unit_vectors_in_the_hemisphere():
    samples = 12
    cells = np.arange(16)
    dirs = np.concatenate([ref.ray_direction(i, cells, samples)[0] for i in range(samples)])
    assert dirs.shape == (16 * samples, 3) and dirs.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1, atol=1e-6)
    assert np.all(dirs[:, 2] > 0)
    # cosine-distributed: E<w, n> = 2/3 (uniform would give 1/2), and the azimuths cover the circle
    assert dirs[:, 2].mean() == pytest.approx(2 / 3, abs=0.01)
    assert np.abs(dirs[:, :2].mean(0)).max() < 0.05
    _, jitter = ref.ray_direction(3, cells, samples)
    assert np.all((jitter >= 0) & (jitter < 1)) and len(np.unique(jitter)) == 16
    np.testing.assert_array_equal(ref.ray_direction(3, cells, samples)[0], ref.ray_direction(3, cells, samples)[0])


def test_tangent_frame_is_orthonormal_for_any_normal():
    rng = np.random.default_rng(1)
    n = rng.normal(size=(2000, 3)).astype(np.float32)
    n[:4] = [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, -1, 0]]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t, b = ref.tangent_frame(n)
    for u, v in ((t, b), (t, n), (b, n)):
        assert np.abs(np.sum(u * v, axis=1)).max() < 1e-5
    for u in (t, b):
        np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1, atol=1e-5)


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
    c = ref.downsample(imp, params(), 8)[..., 1]
    assert c[2, 2] == pytest.approx(9 / 64) and c[1, 1] == pytest.approx(1 / 64) and c[1, 2] == pytest.approx(3 / 64)
    assert c.sum() == pytest.approx(1 / 4)


def test_shell_radii_follow_the_paper_and_never_divide_by_zero():
    u = 2.0
    assert ref.shell_radius(0, 1.5, u, 0.0, 0.0) == pytest.approx(2 * 2.5)
    assert ref.shell_radius(2, 1.5, u, 0.0, 0.0) == pytest.approx(2 * 13.5)
    # with the paper's depth scaling, d = 1 (the back of the scene) stays finite
    far = ref.shell_radius(1, 1.5, u, np.ones(3, np.float32), 0.9)
    assert np.all(np.isfinite(far)) and far[0] == pytest.approx(10 * 2 * 7, rel=1e-5)
    p = ref.AOParams(levels=3, r0=1.5, radius_scale=1.0, diameter=200.0)
    assert p.ao_distance == pytest.approx(13.5 * 2.0)  # u = D / 100


def test_pyramid_keeps_the_front_layer_only():
    # a sheet of spheres (thickness 0.1) at depth 5 over the top half of a wall face at depth 20
    g = flat_geo(16, 16, z=20.0)
    g[..., 4] = contract.SURFACE_MARK
    g[8:, :, 0] = 5.0
    g[8:, :, 4] = 0.1
    p = params(diameter=40.0)
    lvl = ref.downsample(g, p, 16)
    for row, share in ((4, 7 / 8), (3, 1 / 8)):  # texel rows that straddle the sheet's edge (taps 1 3 3 1)
        np.testing.assert_allclose(lvl[row, :, 0], 5.0)  # the sheet's depth, not a blend with the wall
        np.testing.assert_allclose(lvl[row, :, 1], share)  # the wall far behind is out of every shell's reach
        np.testing.assert_allclose(lvl[row, :, 2], 0.1)  # and the sheet's thickness
    np.testing.assert_allclose(lvl[1, :, 2], contract.SURFACE_THICKNESS * p.diameter)  # the wall alone: solid
    # spheres just behind the front layer are hidden, not holes: they keep the coverage
    g2 = g.copy()
    g2[:8, :, 0], g2[:8, :, 4] = 5.3, 0.1  # a second sheet 0.3 behind the first, under the bottom half
    lvl2 = ref.downsample(g2, p, 16)
    np.testing.assert_allclose(lvl2[3:5, :, 1], 1.0)
    np.testing.assert_allclose(lvl2[4, :, 0], 5.0)


def params(**kw):
    base = dict(levels=3, samples=12, z_lo=4.0, diameter=2.0, ppu_coeff=200.0, ortho=False)
    base.update(kw)
    if "proj" not in base:  # a perspective projection whose P[1][1] matches ppu_coeff for a 40 px high image
        f = 2 * base["ppu_coeff"] / 40.0
        base["proj"] = np.array([[f, 0, 0, 0], [0, f, 0, 0], [0, 0, -1.0, -0.2], [0, 0, -1, 0]])
    return ref.AOParams(**base)


def test_flat_wall_facing_the_camera_is_unoccluded():
    g = flat_geo(40, 40)
    ao = ref.pointao(ref.build_pyramid(g, 3, params()), params())
    assert np.all(ao == 1.0)


def test_step_occludes_the_lower_side_only():
    # left half nearer the camera (a step up): the far side next to the step is darker
    g = flat_geo(40, 60, z=5.0)
    g[:, :30, 0] = 4.85  # a step about one level radius high
    p = params()
    ao = ref.pointao(ref.build_pyramid(g, 3, p), p)
    beside = ao[:, 31:35].mean()  # beside the step, on the far side
    assert beside < 0.96
    assert ao[:, 50:].mean() > beside + 0.03
    assert ao[:, :28].min() > 0.99  # the near side sees nothing above it
    gt = ref.gtao(g, p)  # the horizon-based peer agrees on where the shadow is
    assert gt[:, 31:35].mean() < 0.96 and gt[:, :28].min() > 0.99 and ref.gtao(flat_geo(40, 60), p).min() > 0.998


def test_strength_is_visibility_through_k_copies_of_the_occluders():
    g = flat_geo(40, 60, z=5.0)
    g[:, :30, 0] = 4.85
    p1, p3 = params(), params(strength=3.0)
    a1 = ref.pointao(ref.build_pyramid(g, 3, p1), p1)
    a3 = ref.pointao(ref.build_pyramid(g, 3, p3), p3)
    np.testing.assert_allclose(a3, a1**3, atol=1e-5)
    assert a1.min() < 0.9


def test_a_thin_sheet_in_front_of_a_wall_casts_no_halo():
    # the wall (a face) at depth 6; a sheet of small spheres at depth 4.6 over the top rows
    wall = flat_geo(40, 60, z=6.0)
    p = params(levels=4, diameter=4.0, thickness=1.0)  # no occupancy grid here: the no-grid depth of an occluder
    alone = ref.pointao(ref.build_pyramid(wall, 4, p), p)
    sheet = wall.copy()
    sheet[28:, :, 0] = 4.6
    sheet[28:, :, 4] = 0.02
    with_sheet = ref.pointao(ref.build_pyramid(sheet, 4, p), p)
    below = slice(18, 27)  # wall rows just below the sheet's edge
    assert np.abs(with_sheet[below] - alone[below]).max() < 0.02
    solid = sheet.copy()
    solid[28:, :, 4] = contract.SURFACE_MARK  # the same shape as a solid face does shadow the wall
    assert ref.pointao(ref.build_pyramid(solid, 4, p), p)[below].mean() < alone[below].mean() - 0.02


def test_all_samples_off_screen_count_as_free_without_nan():
    g = flat_geo(1, 1)
    p = params(ppu_coeff=1e6)
    ao = ref.pointao(ref.build_pyramid(g, 3, p), p)
    assert ao.shape == (1, 1) and ao[0, 0] == 1.0


@pytest.mark.parametrize("strength", [0.0, 8.0])
def test_strength_extremes_stay_in_range(strength):
    g = flat_geo(40, 60, z=5.0)
    g[:, :30, 0] = 4.9
    p = params(strength=strength)
    ao = ref.pointao(ref.build_pyramid(g, 3, p), p)
    assert np.all(np.isfinite(ao)) and ao.min() >= 0 and ao.max() <= 1
    if strength == 0:
        assert np.all(ao == 1)
    else:
        assert ao.min() < 0.5


def test_blur_averages_the_ray_tile_but_not_across_depth_or_normal_edges():
    g = flat_geo(16, 16, z=5.0)
    g[:, 8:, 0] = 9.0  # a depth edge at column 8
    ao = np.tile(np.array([[0.2, 1.0], [1.0, 0.2]], np.float32), (8, 8))
    p = params()
    b = ref.blur(ao, g, p)
    assert np.allclose(b[4:12, 2:6], 0.6, atol=1e-6)  # the 4x4 tile averages out
    ao2 = np.where(np.arange(16)[None, :] < 8, 0.0, 1.0).astype(np.float32) * np.ones((16, 1), np.float32)
    b2 = ref.blur(ao2, g, p)
    np.testing.assert_array_equal(b2, ao2)  # no bleeding across the edge
    crease = flat_geo(16, 16, z=5.0)
    crease[:, 8:, 2:4] = ref.oct_encode(np.array([1.0, 0.0, 0.0], np.float32))  # a 90 degree crease, same depth
    np.testing.assert_array_equal(ref.blur(ao2, crease, p), ao2)


def test_unresolved_floor_blocks_the_rays_into_it_once():
    """Sides of spheres on a floor of spheres drawn below a pixel (a LIDaR tile's ground):
    the near shell stops most of the rays that point into the floor (it is a layer of spheres
    the G-buffer does not resolve, not the few it happens to hold: a ray inside it is dimmed
    by LAYER_GAIN per diameter of its path, one through its back is blocked) and none of
    those above it (nothing else is there); the far shells do not count the stopped rays
    again (far is the mean over the rays the near shell lets through), so the AO is about the
    share of rays above the floor, not its square."""
    h = w = 40
    g = flat_geo(h, w, z=5.0)
    g[..., 4] = 0.006  # spheres of radius 0.003: 0.12 px at this depth, far below CONTACT_PX_HI
    tilt = np.radians(60.0)
    n = np.array([np.sin(tilt), 0.0, np.cos(tilt)], np.float32)
    yy, xx = np.mgrid[10:30:5, 10:30:5]  # 16 sides, apart so they do not shadow each other
    g[yy, xx, 2:4] = ref.oct_encode(n[None])
    p = params(levels=3, samples=12, radius_scale=0.6)  # R_0 = 0.03: 10 radii
    _, pos, nrm, th = ref._pixels(g, xx, yy, p)
    cell = ref.pattern_cell(xx, yy)
    frame = ref.tangent_frame(nrm)
    into = np.mean([ref._ray(i, pos, nrm, frame, cell, 12)[0][..., 2] < -0.05 for i in range(12)])
    assert 0.12 < into < 0.3  # about (tilt - sin cos) / pi of a cosine-weighted hemisphere
    r_near = ref.shell_radii(g[yy, xx, 0], p, 1)[0]
    _, beyond = ref.near_visibility(g, pos, nrm, th, cell, r_near, p)
    assert 1 - into - 0.02 < beyond.mean() < 1 - 0.5 * into
    for split in (False, True):
        ao = ref.pointao(ref.build_pyramid(g, 3, p), p, split=split)[yy, xx]
        assert 1 - into - 0.06 < ao.mean() < 1 - 0.5 * into, split  # not (1 - into)^2
    # a floor the pixels resolve (spheres of 3 px radius): the layer rule is off there
    g[..., 4] = 0.15
    _, pos, nrm, th = ref._pixels(g, xx, yy, p)
    _, beyond = ref.near_visibility(g, pos, nrm, th, cell, r_near, p)
    assert beyond.mean() > 1 - 0.5 * into
