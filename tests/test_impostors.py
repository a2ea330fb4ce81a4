"""Sphere impostors on the real GPU: exact depth, unit normals, correct occlusion."""

import numpy as np
import pytest

from pointao.pointao_addon.core.frame import ChainConfig

from helpers import BG_DEPTH, assert_finite
from scenes import analytic_depth, frame

PHONG = ChainConfig(method="PHONG")


@pytest.mark.parametrize("ortho", [False, True], ids=["perspective", "orthographic"])
def test_centre_pixel_depth_is_the_analytic_sphere_depth(gpu, ortho):
    # odd image size: the centre pixel's centre lies exactly on the sphere centre's ray
    fr = frame([[0, 0, 0, 0.75]], width=65, height=65, ortho=ortho)
    p = gpu(fr, PHONG)
    depth = p["Depth"]
    assert depth[32, 32] == pytest.approx(6.0 - 0.75, rel=1e-6)
    n = p["Normal"][32, 32]
    # the normal at the centre pixel points back at the camera (world -y)
    np.testing.assert_allclose(n, [0, -1, 0], atol=1e-4)


@pytest.mark.parametrize("ortho", [False, True], ids=["perspective", "orthographic"])
def test_depth_and_normals_match_ray_casting_with_overlaps(gpu, ortho):
    # three spheres: one in front overlapping one behind, and one cutting into the first
    pts = [[0.0, 0.0, 0.0, 1.0], [0.8, 2.0, 0.3, 1.2], [-0.9, 0.2, 0.4, 0.7]]
    fr = frame(pts, width=96, height=72, ortho=ortho)
    p = gpu(fr, PHONG)
    z_ref, cov_ref, n_ref = analytic_depth(fr)
    cov = p["Depth"] < BG_DEPTH
    # coverage may differ only on a handful of silhouette pixels (float32 vs float64)
    assert np.count_nonzero(cov != cov_ref) <= 0.005 * cov.size
    both = cov & cov_ref
    err = np.abs(p["Depth"][both] - z_ref[both])
    assert np.percentile(err, 99) < 1e-4 * 6 and err.max() < 0.05
    # world normals: unit length, and along the analytic view-space normal
    n = p["Normal"][both]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-3)
    n_view = n @ fr.view[:3, :3].T
    cos = np.sum(n_view * n_ref[both], axis=1)
    assert np.percentile(cos, 1) > 0.999
    assert_finite(p)


def test_nearer_sphere_hides_the_farther_one(gpu):
    near = [0.0, -1.0, 0.0, 0.5]  # 5 units from the camera
    far = [0.0, 3.0, 0.0, 1.5]  # 9 units, larger, right behind it
    for order in ([near, far], [far, near]):  # draw order must not matter
        p = gpu(frame(order, width=65, height=49), PHONG)
        assert p["Depth"][24, 32] == pytest.approx(4.5, rel=1e-5)
        ring = p["Depth"][24, 32 + 8]  # outside the small sphere (5.8 px), on the big one (9.6 px)
        assert 7.4 < ring < 9.0


def test_points_behind_the_camera_and_camera_inside_a_sphere(gpu):
    pts = [
        [0.0, -8.0, 0.0, 0.5],  # behind the camera (camera at y = -6 looking +y)
        [0.0, -6.0, 0.0, 2.0],  # the camera is inside this one: it is culled
        [0.0, -5.9, 0.0, 0.05],  # right at the near plane
        [0.0, 0.0, 0.0, 1.0],
    ]
    for ortho in (False, True):
        p = gpu(frame(pts, ortho=ortho), ChainConfig())
        assert_finite(p)
        # the centre pixel sees through all three to the unit sphere at the origin, 5 units
        # from the eye: the one behind the eye is not drawn, the one around the eye is culled
        # (perspective) or cut away by the near plane (orthographic), the tiny one in front of
        # the near plane is clipped
        assert p["Depth"][24, 32] == pytest.approx(5.0, rel=1e-3)  # half a pixel off the axis: 5.002
        assert np.all((p["AO"] >= 0) & (p["AO"] <= 1))
