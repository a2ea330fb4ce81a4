"""PointAO's occupancy grid (core/occupancy.py): the grid itself, the GLSL against its NumPy
twin, and what it is for: a thin sheet in front of a wall casts no shadow from its far side,
a solid clump still does."""

import dataclasses

import numpy as np
import pytest

from pointao.pointao_addon.core import occupancy
from pointao.pointao_addon.core import reference as ref
from pointao.pointao_addon.core.frame import ChainConfig, FrameInput, look_at, perspective

from .test_gpu_vs_reference import agree, argon_frame


def with_grid(frame, params):
    lay = occupancy.layout(frame.points)
    grid = occupancy.build(frame.points, lay)
    m = lay.view_to_voxel(frame.view_local(), frame.origin())
    return dataclasses.replace(params, occupancy=(grid, m, 1.0 / lay.h))


def test_grid_holds_cross_sections_and_is_empty_at_its_border():
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0, 10, (4000, 3)), np.full(4000, 0.02)])
    lay = occupancy.layout(pts)
    grid = occupancy.build(pts, lay)
    assert np.prod(lay.dims) == pytest.approx(occupancy.GRID_CELLS**3, rel=0.15)
    assert grid.shape == lay.dims[::-1]
    # trilinear splatting keeps every cross-section (none is clipped at 1 here)
    np.testing.assert_allclose(grid.sum() * lay.h**2, np.pi * 0.02**2 * 4000, rtol=1e-5)
    assert grid[0].max() == grid[-1].max() == grid[:, 0].max() == grid[:, :, -1].max() == 0
    # a lookup at a voxel centre is that voxel; outside the grid, 0
    assert occupancy.occupancy_at(grid, np.array([5.0, 6.0, 7.0])) == pytest.approx(grid[7, 6, 5])
    assert occupancy.occupancy_at(grid, np.array([-3.0, 6.0, 7.0])) == 0


def test_a_dense_block_saturates_and_the_space_beside_it_is_empty():
    g = np.stack(np.meshgrid(*[np.arange(20.0)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pts = np.column_stack([g, np.full(len(g), 0.5)])
    far = np.array([[60.0, 0.0, 0.0, 0.5]])  # stretches the box: the block is a third of it
    both = np.vstack([pts, far])
    lay = occupancy.layout(both)
    grid = occupancy.build(both, lay)
    centre = (np.array([10.0, 10.0, 10.0]) - lay.lo) / lay.h - 0.5
    empty = (np.array([40.0, 10.0, 10.0]) - lay.lo) / lay.h - 0.5
    assert occupancy.occupancy_at(grid, centre) > 0.5
    assert occupancy.occupancy_at(grid, empty) == 0


@pytest.mark.parametrize("half", [False, True], ids=["full", "split"])
def test_gpu_matches_reference_with_the_grid(gpu, half):
    fr = argon_frame(96, 72)
    cfg = ChainConfig(
        method="POINTAO", levels=3, samples=12, blur=False, half_res_outer=half, occupancy=True, thickness=3.0
    )
    p = gpu(fr, cfg, keep=True)
    renderer = p["_renderer"]
    try:
        assert renderer.grid.builds == 1
        params = with_grid(fr, fr.ao_params(cfg))
        pyramid = ref.build_pyramid(p["_geo"], 3, params)
        ref_ao = ref.pointao(pyramid, params, split=half)
        ok, share, worst = agree(p["AO"], ref_ao)
        assert ok, f"only {share:.4f} of pixels within 0.02 (worst {worst:.3f})"
        # the grid changes the picture (else this compares nothing new)
        plain = ref.pointao(pyramid, dataclasses.replace(params, occupancy=None), split=half)
        assert np.abs(plain - ref_ao).max() > 0.05
    finally:
        renderer.free()
    assert renderer.grid.texture is None


# ---------------------------------------------------------------- sheet against clump
WALL = 20.0  # half side of the wall (a mesh face at z = 0, facing +z)
LAYERS_AT = (5.0, 4.0, 3.0, 2.0, 1.0)  # heights of the clump's layers; the sheet is the first alone


def over_wall(pts, view, width, height):
    """A frame of spheres ``pts`` above the wall (a face at z = 0, facing +z) seen through ``view``."""
    quad = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float64) * WALL
    quad[:, 2] = 0.0
    return FrameInput(
        width,
        height,
        view,
        perspective(0.9, width / height, 1.0, 200.0),
        1.0,
        200.0,
        False,
        pts,
        tri_positions=quad,
        tri_normals=np.tile([0.0, 0.0, 1.0], (6, 1)),
        tri_colors=np.tile([0.8, 0.8, 0.8, 1.0], (6, 1)),
    )


def sheet_or_clump(layers: int, occupancy: bool, width=192, height=144):
    """A 12 x 12 layer of touching spheres (r 0.5) 5 units above a wall, seen from above at a
    slant; with layers > 1 more layers below it fill the gap to the wall (a clump with the same
    front). Returns the frame, the config and the AO pass."""
    g = np.arange(12.0) - 5.5
    xy = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    pts = np.vstack([np.column_stack([xy, np.full(len(xy), z), np.full(len(xy), 0.5)]) for z in LAYERS_AT[:layers]])
    fr = over_wall(pts, look_at((6.0, -10.0, 40.0), (0.0, 0.0, 0.0)), width, height)
    cfg = ChainConfig(method="POINTAO", levels=3, samples=12, thickness=6.0, occupancy=occupancy, contact=False)
    return fr, cfg


def wall_ring(fr, geo, lo=0.5, hi=3.0):
    """Pixels on the wall whose point lies between ``lo`` and ``hi`` units outside the layer's
    square (in x and y), and their world positions."""
    h, w = geo.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    p = fr.ao_params(ChainConfig())
    pos = ref.view_position(xx + 0.5, yy + 0.5, geo[..., 0], p, (w, h)).astype(np.float64)
    world = pos @ np.linalg.inv(fr.view)[:3, :3].T + np.linalg.inv(fr.view)[:3, 3]
    outside = np.max(np.abs(world[..., :2]), axis=-1) - 6.0
    ring = (geo[..., 1] > 0) & (geo[..., 4] < 0) & (outside > lo) & (outside < hi)
    return ring, world


def ray_cast_ao(points, at, distance, rays=4096, seed=1, normals=None):
    """Cycles' AO at points ``at`` (k x 3; normal +z, or ``normals``): the cosine-weighted share
    of rays that reach ``distance`` without meeting a sphere, by brute force. A point on a
    sphere's surface is not inside it (c > 0 below), so its own sphere never blocks it."""
    rng = np.random.default_rng(seed)
    u1, u2 = rng.random(rays), rng.random(rays)
    local = np.column_stack(
        [np.sqrt(u1) * np.cos(2 * np.pi * u2), np.sqrt(u1) * np.sin(2 * np.pi * u2), np.sqrt(1 - u1)]
    )
    out = []
    for k, a in enumerate(at):
        n = np.array([0.0, 0.0, 1.0]) if normals is None else normals[k] / np.linalg.norm(normals[k])
        t = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
        t /= np.linalg.norm(t)
        d = local[:, :1] * t + local[:, 1:2] * np.cross(n, t) + local[:, 2:3] * n
        o = points[:, :3] - (a + 1e-4 * n)  # (n, 3)
        b = d @ o.T  # (rays, n)
        c = np.sum(o * o, axis=1) - points[:, 3] ** 2
        disc = b * b - c
        t_near = b - np.sqrt(np.maximum(disc, 0))
        hit = (disc > 0) & (t_near > 0) & (t_near < distance) & (c > 0)
        out.append(1.0 - hit.any(axis=1).mean())
    return np.array(out)


def test_a_sheet_casts_no_shadow_from_its_far_side_and_a_clump_does(gpu):
    """Seen from the front, a single layer of spheres 5 units above a wall and a clump of five
    layers with the same front are nearly the same depth buffer: without the grid the far
    shells give the wall right beside them about the same shadow, a deep one at a thickness
    that fills clumps (between the sheet and the wall there is nothing). With the grid the
    wall beside the sheet comes close to what ray casting gives, and the clump still darkens."""
    ring_ao = {}
    for layers in (1, 5):
        for occ in (False, True):
            fr, cfg = sheet_or_clump(layers, occ)
            p = gpu(fr, cfg)
            ring, world = wall_ring(fr, p["_geo"], 0.3, 1.5)
            assert ring.sum() > 200
            ring_ao[layers, occ] = float(p["AO"][ring].mean())
        pick = np.flatnonzero(ring.ravel())[:: max(1, ring.sum() // 40)]
        truth = ray_cast_ao(fr.points, world.reshape(-1, 3)[pick], fr.ao_params(cfg).ao_distance)
        ring_ao[layers, "ray cast"] = float(truth.mean())
    print(ring_ao)
    sheet_truth, clump_truth = ring_ao[1, "ray cast"], ring_ao[5, "ray cast"]
    assert clump_truth < sheet_truth - 0.1  # the scenes differ where it is tested
    # depth only: the two look alike, the sheet's far side is taken for matter
    assert abs(ring_ao[1, False] - ring_ao[5, False]) < 0.05
    assert ring_ao[1, False] < sheet_truth - 0.2
    # with the grid: the sheet's false shadow mostly gone, and the clump darker than the sheet
    assert abs(ring_ao[1, True] - sheet_truth) < 0.3 * abs(ring_ao[1, False] - sheet_truth)
    assert ring_ao[5, True] < ring_ao[1, True] - 0.03
    assert abs(ring_ao[5, True] - clump_truth) < abs(ring_ao[5, False] - clump_truth)


def test_the_grid_cache_follows_the_point_set_not_only_its_geometry_key():
    """A final render of a time series gives every frame the same geometry key (the same
    object) but new points: the cached grid must be the new points' (the real-Blender test
    of `blender -b -f 2` against an in-process render found frame 1's grid reused)."""
    from pointao.pointao_addon.core import occupancy

    rng = np.random.default_rng(3)
    first = np.column_stack([rng.uniform(-1, 1, (500, 3)), np.full(500, 0.1)])
    second = first.copy()
    second[:, :3] += 0.5
    g1, _ = occupancy.cached_grid(("same", "key"), first)
    assert occupancy.cached_grid(("same", "key"), first)[0] is g1  # the same array: built once
    g2, _ = occupancy.cached_grid(("same", "key"), second)
    assert g2 is not g1
    np.testing.assert_array_equal(g2, occupancy.build(second, occupancy.layout(second)))


def test_the_packed_grid_gives_the_trilinear_lookup_in_two_fetches(gpu):
    """gpu/occupancy.packed_grid: each texel holds a voxel with its +x, +y, +x+y neighbours
    and a zero border, so matter_at in pointao_frag.glsl reads layers z and z + 1 only. The
    shader's arithmetic in NumPy against occupancy_at (8 lookups, 0 outside), inside the grid,
    across its border and far outside it."""
    from pointao.pointao_addon.gpu.occupancy import packed_grid

    rng = np.random.default_rng(8)
    grid = rng.uniform(0.0, 1.0, (5, 7, 6)).astype(np.float32)  # (nz, ny, nx)
    tex = packed_grid(grid)
    assert tex.shape == (7, 8, 7, 4)
    v = rng.uniform(-2.5, 8.5, (20000, 3)).astype(np.float32)  # (x, y, z) voxel coordinates
    b = np.floor(v)
    f = v - b
    i = b.astype(np.int64) + 1
    n = np.array(grid.shape[::-1])
    inside = np.all((i >= 0) & (i <= n), axis=1)
    ic = np.clip(i, 0, n)
    wxy = np.stack(
        [(1 - f[:, 0]) * (1 - f[:, 1]), f[:, 0] * (1 - f[:, 1]), (1 - f[:, 0]) * f[:, 1], f[:, 0] * f[:, 1]], 1
    )
    lo = (tex[ic[:, 2], ic[:, 1], ic[:, 0]] * wxy).sum(1)
    hi = (tex[np.minimum(ic[:, 2] + 1, n[2] + 1), ic[:, 1], ic[:, 0]] * wxy).sum(1)
    got = np.where(inside, lo * (1 - f[:, 2]) + hi * f[:, 2], 0.0)
    want = occupancy.occupancy_at(grid, v)
    assert 0.2 < inside.mean() < 0.9 and (want[inside] > 0).mean() > 0.9
    np.testing.assert_allclose(got, want, atol=2e-6)


# ---------------------------------------------------------------- the near shell inside a cloud
def floating_cloud(width=192, height=144, per_unit3=400, radius=0.06):
    """A slab of spheres too small for the pixels (0.3 px radius: a tree's crown in a LIDaR scan)
    3 x 1 x 3 units, floating 5 units above a floor (a face at z = 0, which sets the scene's
    size and so the reach), seen from the front (-y) with the sky behind its upper part."""
    rng = np.random.default_rng(11)
    lo, hi = np.array([-1.5, -0.5, 5.0]), np.array([1.5, 0.5, 8.0])
    xyz = lo + rng.random((int(per_unit3 * np.prod(hi - lo)), 3)) * (hi - lo)
    pts = np.column_stack([xyz, np.full(len(xyz), radius)])
    fr = over_wall(pts, look_at((3.0, -16.0, 9.0), (0.0, 0.0, 5.0)), width, height)
    return fr, ChainConfig(method="POINTAO", levels=3, samples=12, blur=False)


def test_the_near_shell_dims_the_rays_that_run_hidden_inside_a_cloud(gpu, monkeypatch):
    """A ray from the front of a cloud of unresolved spheres runs behind the front the G-buffer
    sees; the near shell's layer rule blocks it only in the first diameters behind that front,
    and beyond the cloud's back (within the far shells) there is sky. The occupancy grid knows
    the matter in between (NEAR_GRID_GAIN): with it the cloud is darker and closer to ray
    casting (still too bright: points inside the cloud but in front of the fronts the G-buffer
    holds count as free), in the full-resolution and the split chain alike."""
    fr, cfg = floating_cloud()
    p = gpu(fr, cfg, keep=True)
    renderer = p["_renderer"]
    try:
        geo = p["_geo"]
        params = with_grid(fr, fr.ao_params(cfg))
        pyramid = ref.build_pyramid(geo, 3, params)
        split = ref.pointao(pyramid, params, split=True)
        ok, share, worst = agree(p["AO"], split)
        assert ok, f"GPU against twin: only {share:.4f} of pixels within 0.02 (worst {worst:.3f})"
        full = ref.pointao(pyramid, params)
        monkeypatch.setattr(ref, "NEAR_GRID_GAIN", 0.0)
        split_off, full_off = ref.pointao(pyramid, params, split=True), ref.pointao(pyramid, params)
    finally:
        renderer.free()
    h, w = geo.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    inv = np.linalg.inv(fr.view)
    pos = ref.view_position(xx + 0.5, yy + 0.5, geo[..., 0], params, (w, h)).astype(np.float64)
    world = pos @ inv[:3, :3].T + inv[:3, 3]
    normals = ref.oct_decode(geo[..., 2:4]).astype(np.float64) @ inv[:3, :3].T
    cloud = (geo[..., 1] > 0) & (geo[..., 4] > 0)
    inner = cloud.copy()  # away from its outline
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(cloud, dy, 0), dx, 1)
    pick = np.flatnonzero(inner.ravel())
    assert len(pick) > 300
    pick = pick[:: len(pick) // 60]
    truth = ray_cast_ao(
        fr.points, world.reshape(-1, 3)[pick], params.ao_distance, 1024, 3, normals.reshape(-1, 3)[pick]
    )
    for name, on, off in (("full", full, full_off), ("split", split, split_off)):
        a_on, a_off = on.ravel()[pick], off.ravel()[pick]
        print(f"{name}: ray cast {truth.mean():.3f}, near grid {a_on.mean():.3f}, without {a_off.mean():.3f}")
        assert a_on.mean() < a_off.mean() - 0.008
        assert np.sqrt(np.mean((a_on - truth) ** 2)) < np.sqrt(np.mean((a_off - truth) ** 2)) - 0.005
    floor = (geo[..., 1] > 0) & (geo[..., 4] < 0) & ~np.any(inner, axis=0)[None]  # floor pixels left and right of it
    np.testing.assert_allclose(full[floor], full_off[floor], atol=0.02)


def splat_corners(pts, lay):
    """The grid as the plain splat of every point's 8 corners over an (N, 3) array: what
    occupancy.build computes axis by axis (the same sums, in the same order)."""
    nx, ny, nz = lay.dims
    g = (pts[:, :3] - np.asarray(lay.lo)) / lay.h - 0.5
    base = np.floor(g)
    f = g - base
    base = base.astype(np.int64)
    area = np.pi * pts[:, 3] ** 2 / (lay.h * lay.h)
    acc = np.zeros(nx * ny * nz)
    for corner in range(8):
        o = np.array([corner & 1, corner >> 1 & 1, corner >> 2 & 1])
        idx = base + o
        w = np.prod(np.where(o, f, 1 - f), axis=1) * area
        ok = np.all((idx >= 0) & (idx < np.array([nx, ny, nz])), axis=1)
        acc += np.bincount((idx[ok, 2] * ny + idx[ok, 1]) * nx + idx[ok, 0], weights=w[ok], minlength=acc.size)
    return np.minimum(acc, 1.0).astype(np.float32).reshape(nz, ny, nx)


def test_build_is_the_plain_splat_to_the_bit():
    rng = np.random.default_rng(7)
    pts = np.column_stack([rng.normal(0, 3, (20000, 3)) * (1, 2, 0.3), rng.uniform(0.01, 0.2, 20000)])
    lay = occupancy.layout(pts)
    np.testing.assert_array_equal(occupancy.build(pts, lay), splat_corners(pts, lay))
    # a layout that does not hold every point (corners outside are dropped, as in the splat)
    small = occupancy.layout(pts[:200])
    np.testing.assert_array_equal(occupancy.build(pts, small), splat_corners(pts, small))
    outside = np.any(
        (pts[:, :3] < np.asarray(small.lo)) | (pts[:, :3] > np.asarray(small.lo) + np.asarray(small.dims) * small.h),
        axis=1,
    )
    assert outside.sum() > 100
