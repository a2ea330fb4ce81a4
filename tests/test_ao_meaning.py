"""AO means something: cavities and crevices dark, exposed fronts bright, Phong = 1."""

import numpy as np
import pytest

from pointao.pointao_addon.core import demos
from pointao.pointao_addon.core.frame import ChainConfig, FrameInput, look_at, perspective

from helpers import BG_DEPTH, assert_finite
from scenes import frame

METHODS = ["PHONG", "SSAO", "GTAO", "POINTAO"]


def pixel_of(fr, world):
    """Pixel (row from the bottom, column) onto which a world point projects."""
    clip = fr.proj @ fr.view @ np.append(world, 1.0)
    ndc = clip[:2] / clip[3]
    return int((ndc[1] * 0.5 + 0.5) * fr.height), int((ndc[0] * 0.5 + 0.5) * fr.width)


def test_isolated_sphere_is_unoccluded_away_from_its_rim(gpu):
    fr = frame([[0, 0, 0, 1.0]], width=97, height=97, fov=0.5)
    p = gpu(fr, ChainConfig(method="POINTAO", levels=4, samples=24))
    n_view = p["Normal"] @ fr.view[:3, :3].T
    inner = (p["Depth"] < BG_DEPTH) & (n_view[..., 2] > 0.5)  # away from the rim
    assert inner.sum() > 500
    assert p["AO"][inner].min() > 0.97
    assert np.all(p["AO"][p["Depth"] >= BG_DEPTH] == 1.0)  # background never occluded


def test_crevices_between_touching_spheres_are_darker_than_an_isolated_sphere(gpu):
    # a 5 x 5 sheet of touching spheres facing the camera, and one lone sphere beside it
    g = np.arange(-2, 3) * 2.0
    sheet = [[x, 0.0, z, 1.0] for x in g for z in g]
    lone = [12.0, 0.0, 0.0, 1.0]
    fr = frame(sheet + [lone], width=160, height=80, eye=(5.0, -26.0, 0.0), target=(5.0, 0.0, 0.0), fov=0.5)
    p = gpu(fr, ChainConfig(method="POINTAO"))
    ao = p["AO"]

    def window(world):
        r, c = pixel_of(fr, np.asarray(world, float))
        return ao[r - 1 : r + 2, c - 1 : c + 2].mean()

    # 0.8 r from a centre towards a neighbour: inside the crevice on the sheet; the same
    # place on the lone sphere looks at empty space
    crevices = [window([x + 0.8, -0.6, z]) for x in g[:-1] for z in g[1:-1]]
    lone_side = window([12.8, -0.6, 0.0])
    assert lone_side > 0.97
    assert np.mean(crevices) < lone_side - 0.1


def test_argon_cavity_wall_is_darker_than_an_exposed_sphere_front(gpu):
    d = demos.argon(20_000)
    lone_centre = np.array([25.0, -25.0, 38.0])  # well above the block, in view
    pts = np.vstack([np.column_stack([d.positions, d.radii]), np.append(lone_centre, 3.0)])
    eye = np.array([-70.0, -70.0, 60.0])
    fr = FrameInput(160, 120, look_at(eye, (0, 0, 8)), perspective(0.9, 160 / 120, 1.0, 400.0), 1.0, 400.0, False, pts)
    p = gpu(fr, ChainConfig(method="POINTAO", levels=4, samples=16))
    ao, depth = p["AO"], p["Depth"]
    fg = depth < BG_DEPTH
    # world position of every pixel, from the depth pass
    inv = np.linalg.inv(fr.proj)
    ys, xs = np.mgrid[0 : fr.height, 0 : fr.width]
    ndc = np.stack([(xs + 0.5) / fr.width * 2 - 1, (ys + 0.5) / fr.height * 2 - 1], -1)
    ray = np.concatenate([ndc, np.ones_like(ndc)], -1) @ inv.T
    ray = ray[..., :3] / ray[..., 3:]
    view_pos = ray / -ray[..., 2:3] * depth[..., None]
    world = (np.concatenate([view_pos, np.ones_like(depth[..., None])], -1) @ np.linalg.inv(fr.view).T)[..., :3]
    side = np.ptp(d.positions, axis=0).max()
    r_bubble = 0.32 * side
    dist = np.linalg.norm(world, axis=-1)
    wall = fg & (dist > r_bubble - 1.0) & (dist < r_bubble + 1.5)
    lone = fg & (np.linalg.norm(world - lone_centre, axis=-1) < 3.5)
    lone_front = lone & ((p["Normal"] @ (eye - lone_centre) / np.linalg.norm(eye - lone_centre)) > 0.6)
    assert wall.sum() > 30 and lone_front.sum() > 10
    assert ao[lone_front].mean() > 0.97
    assert ao[wall].mean() < ao[lone_front].mean() - 0.05


def test_phong_has_no_occlusion(gpu):
    d = demos.argon(5_000)
    fr = frame(np.column_stack([d.positions, d.radii]), eye=(-60, -60, 50), far=400.0)
    p = gpu(fr, ChainConfig(method="PHONG"))
    assert np.all(p["AO"] == 1.0)
    assert p["_stages"] == ["upload", "gbuffer", "shade"]


@pytest.mark.parametrize("method", METHODS)
def test_every_pass_is_finite_and_in_range(gpu, method):
    d = demos.vortex(3_000)
    fr = frame(np.column_stack([d.positions, d.radii * 4]), eye=(4, -2, 1.5), target=(1.5, 0, 0.3))
    p = gpu(fr, ChainConfig(method=method))
    assert_finite(p)
    assert np.all((p["AO"] >= 0) & (p["AO"] <= 1))
    fg = p["Depth"] < BG_DEPTH
    assert fg.any()
    assert np.all((p["Depth"][fg] >= fr.near) & (p["Depth"][fg] <= fr.far))
    np.testing.assert_allclose(np.linalg.norm(p["Normal"][fg], axis=-1), 1, atol=1e-3)
    assert np.all(p["Normal"][~fg] == 0)
    assert np.all((p["Combined"] >= 0) & (p["Combined"] <= 1.5))


def test_empty_scene_renders_background_and_valid_empty_passes(gpu):
    fr = frame(np.zeros((0, 4)))
    cfg = ChainConfig(method="POINTAO", background=(0.2, 0.3, 0.4))
    p = gpu(fr, cfg)
    np.testing.assert_allclose(p["Combined"][..., :3], np.broadcast_to([0.2, 0.3, 0.4], p["Combined"][..., :3].shape))
    assert np.all(p["Combined"][..., 3] == 1)
    assert np.all(p["AO"] == 1) and np.all(p["Depth"] == BG_DEPTH) and np.all(p["Normal"] == 0)
    transparent = gpu(fr, ChainConfig(method="POINTAO", transparent=True))
    assert np.all(transparent["Combined"] == 0)


def test_bad_points_are_skipped_and_counted(gpu):
    pts = [[0, 0, 0, 1.0], [np.nan, 0, 0, 1], [0, np.inf, 0, 1], [1, 0, 0, 0.0], [1, 0, 0, -2.0], [0, 0, 1, np.nan]]
    fr = frame(pts)
    assert fr.point_count == 1 and fr.skipped == 5
    p = gpu(fr, ChainConfig())
    assert_finite(p)
    assert (p["Depth"] < BG_DEPTH).sum() > 50
