"""The object-space contact term (pointao_addon/core/contact.py): against ray casting, its bounds,
hard inputs, and the G-buffer's per-pixel value against the NumPy evaluation."""

import numpy as np
import pytest

from pointao.pointao_addon.core import contact
from pointao.pointao_addon.core.frame import ChainConfig, FrameInput, look_at, perspective


def ray_cast_visibility(centres, radii, i, normal, reach, rays=512, seed=0):
    """Cosine-weighted share of rays from sphere i's surface point with ``normal`` that no
    other sphere blocks within ``reach`` (None when the point is buried)."""
    rng = np.random.default_rng(seed)
    p = centres[i] + radii[i] * normal
    others = np.delete(np.arange(len(centres)), i)
    c, r = centres[others], radii[others]
    if np.any(np.linalg.norm(c - p, axis=1) < r):
        return None
    a = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
    t1 = np.cross(normal, a)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal, t1)
    u = rng.uniform(size=(rays, 2))
    phi, s = 2 * np.pi * u[:, 0], np.sqrt(u[:, 1])
    w = (s * np.cos(phi))[:, None] * t1 + (s * np.sin(phi))[:, None] * t2 + np.sqrt(1 - u[:, 1])[:, None] * normal
    o = p - c
    b = w @ o.T
    disc = b * b - ((o * o).sum(1) - r * r)
    sq = np.sqrt(np.maximum(disc, 0))
    hit = (disc > 0) & (sq - b > 0) & (-b - sq < reach)
    return 1.0 - hit.any(1).mean()


def sheet(n=14, spacing=1.4, radius=1.0, seed=3):
    """A jittered square sheet of spheres (a LIDaR ground, a vortex sheet)."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2) * spacing
    pos = np.column_stack([g, np.zeros(len(g))]) + rng.normal(scale=0.15 * spacing, size=(len(g), 3))
    return pos, np.full(len(pos), radius)


def test_isolated_sphere_is_unoccluded_and_far_neighbours_do_not_count():
    pts = np.array([[0, 0, 0, 1.0], [10, 0, 0, 1.0]])  # 8 apart from surface to surface: beyond 2 radii
    coef = contact.coefficients(pts)
    normals = contact.fibonacci_sphere(64)
    assert np.allclose(contact.visibility(coef[0], normals), 1.0)
    assert np.allclose(contact.coefficients(pts[:1]), [[0, 0, 0, 0, 0, 0, 0, 1]])


def test_neighbour_shadows_the_side_facing_it():
    pts = np.array([[0, 0, 0, 1.0], [2.2, 0, 0, 1.0]])
    v = contact.visibility(contact.coefficients(pts)[0], np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0]]))
    # the far side is free (1); the degree-2 fit of one neighbour's sharp shadow rings to ~0.89 there
    assert v[0] < 0.75 and v[1] > 0.85 and v[2] > 0.95  # up: the neighbour sits on its horizon


def test_sheet_matches_ray_casting():
    """The visible normals of a jittered sheet of overlapping spheres (spacing 1.4 r, as the
    automatic radius gives a LIDaR tile): the fitted visibility against cosine-weighted ray
    casting within the reach. Measured: mean 0.686 vs 0.708, correlation 0.89 (0.62 and 0.89
    before the union exponent: the neighbours' shadows pile up more than independent ones would)."""
    pos, rad = sheet()
    coef = contact.coefficients(np.column_stack([pos, rad]))
    normals = contact.fibonacci_sphere(48)
    inner = np.flatnonzero(np.all(np.abs(pos[:, :2] - pos[:, :2].mean(0)) < 5, axis=1))
    exact, fit = [], []
    for i in inner:
        for k, n in enumerate(normals):
            v = ray_cast_visibility(pos, rad, i, n, contact.CONTACT_RADII * rad[i], seed=k)
            if v is not None:
                exact.append(v)
                fit.append(contact.visibility(coef[i], n))
    exact, fit = np.array(exact), np.array(fit)
    print(f"sheet: mean {fit.mean():.3f} vs ray-cast {exact.mean():.3f}, corr {np.corrcoef(fit, exact)[0, 1]:.2f}")
    assert -0.05 < fit.mean() - exact.mean() < 0.02
    assert np.corrcoef(fit, exact)[0, 1] > 0.8
    assert exact.min() < 0.7  # the sheet really occludes its sides


def clump(n=400, radius=3.0, seed=6):
    """A random ball of heavily overlapping spheres of radius 0.5 (the study's cluster, tracers
    in a vortex core): neighbours pile up in the same directions."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * radius * rng.uniform(size=(n, 1)) ** (1 / 3), np.full(n, 0.5)


def exposed(pos, rad, i, n, far=12.0):
    """Whether the surface point of sphere i with normal n looks out: the straight ray along n
    meets no sphere within ``far`` radii (what a camera outside the set can see)."""
    p = pos[i] + rad[i] * n
    o = p - np.delete(pos, i, 0)
    r = np.delete(rad, i)
    b = o @ n
    disc = b * b - ((o * o).sum(1) - r * r)
    hit = (disc > 0) & (np.sqrt(np.maximum(disc, 0)) - b > 0) & (-b < far * rad[i])
    return not hit.any() and not np.any(np.linalg.norm(o, axis=1) < r)


def test_clump_of_overlapping_spheres_is_not_counted_twice(monkeypatch):
    """Exposed normals of a clump of overlapping spheres against ray casting: independent
    occluders (the product alone) count the piled-up neighbours twice and come out too dark;
    the union exponent takes the overlap out. Measured (269 normals): mean 0.810 vs ray casting
    0.814 (RMSE 0.129); the product alone 0.712 (RMSE 0.212)."""
    pos, rad = clump()
    normals = contact.fibonacci_sphere(24)
    pairs = [(i, k) for i in range(0, len(pos), 4) for k, n in enumerate(normals) if exposed(pos, rad, i, n)]

    def compare():
        coef = contact.coefficients(np.column_stack([pos, rad]))
        fit = np.array([contact.visibility(coef[i], normals[k]) for i, k in pairs])
        exact = np.array(
            [ray_cast_visibility(pos, rad, i, normals[k], contact.CONTACT_RADII * rad[i], seed=k) for i, k in pairs]
        )
        return fit, exact

    fit, exact = compare()
    monkeypatch.setattr(contact, "union_exponent", lambda union: np.ones(len(union[1])))
    product, _ = compare()
    rmse = np.sqrt(np.mean((fit - exact) ** 2))
    rmse_product = np.sqrt(np.mean((product - exact) ** 2))
    print(
        f"clump: {len(pairs)} normals, mean {fit.mean():.3f} vs ray-cast {exact.mean():.3f} (rmse {rmse:.3f}), "
        f"product alone {product.mean():.3f} (rmse {rmse_product:.3f})"
    )
    assert exact.min() < 0.5  # the clump really occludes
    assert product.mean() - exact.mean() < -0.05  # counted twice: too dark
    assert abs(fit.mean() - exact.mean()) < 0.03
    assert rmse < rmse_product - 0.02


def test_union_exponent_takes_out_overlap_and_never_darkens():
    """k = min(log(1 - U) / sum log(1 - W), 1) seen from a sphere's centre: the same cap twice
    (complete overlap) gives 1/2, two caps on opposite sides (disjoint: their shadows add, which
    the product under-counts, but only in the bulk of a packing, which no camera sees) 1, one
    small cap alone exactly 1."""

    def k_of(directions, cos_cap):
        union = (np.zeros((1, contact.UNION_DIRECTIONS // 64), np.uint64), np.zeros(1))
        e = np.asarray(directions, float)
        contact._add_caps(union, np.zeros(len(e), np.int64), e, np.full(len(e), cos_cap))
        return float(contact.union_exponent(union)[0])

    c = np.cos(np.radians(50))  # caps of 50 degrees: W = 0.18 each
    assert k_of([[0, 0, 1], [0, 0, 1]], c) == pytest.approx(0.5, abs=0.05)
    assert k_of([[0, 0, 1], [0, 0, -1]], c) == 1.0
    assert k_of([[0, 0, 1]], np.cos(np.radians(10))) == 1.0  # W = 0.008: below UNION_SMALL
    three = k_of([[0, 0, 1], [0, 0.2, 0.98], [0, 0, -1]], c)  # two caps overlapping, one apart
    assert 0.5 < three < 1.0


@pytest.mark.parametrize(
    "pts",
    [
        np.zeros((5, 4)) + [1.0, 2.0, 3.0, 0.5],  # the same point five times
        np.array([[0, 0, 0, 1.0], [0, 0, 1e-12, 1.0], [1e8, 0, 0, 1e-6], [1e8, 0, 1e-6, 1e-6]]),
        np.column_stack([np.random.default_rng(0).normal(size=(300, 3)) * 0.1, np.full(300, 0.5)]),  # buried
        np.array([[0, 0, 0, 1e3], [1.5, 0, 0, 1e-3], [0, 1e3, 0, 1.0]]),  # radii 1e6 apart
    ],
    ids=["duplicates", "far-apart-scales", "heavily-overlapping", "mixed-radii"],
)
def test_hard_inputs_stay_finite_and_bounded(pts):
    coef = contact.coefficients(pts)
    assert coef.shape == (len(pts), 8) and np.all(np.isfinite(coef))
    v = contact.visibility(coef[:, None, :], contact.fibonacci_sphere(32)[None, :, :])
    assert np.all((v >= 0) & (v <= 1))


def test_cache_returns_the_same_coefficients_and_forgets_old_sets(monkeypatch):
    pos, rad = sheet(6)
    pts = np.column_stack([pos, rad])
    a = contact.cached_coefficients(pts)
    assert contact.cached_coefficients(pts.copy()) is a
    monkeypatch.setattr(contact, "CACHE_POINTS", len(pts))
    b = contact.cached_coefficients(pts + [0.0, 0.0, 1.0, 0.0])  # new content: computed, the old set dropped
    assert b is not a and len(contact._cache) == 1


def two_spheres_frame(size=96, distance=12.0, speck=False):
    """Two touching spheres; with ``speck`` a tiny sphere far behind them as well, which is
    drawn below a pixel, so the frame calls for the contact term."""
    pts = np.array([[-1.05, 0, 0, 1.0], [1.05, 0, 0, 1.0]] + ([[0, 25.0, 0, 0.01]] if speck else []))
    eye = np.array([0.0, -distance, 3.0])
    proj = perspective(0.5, 1.0, 1.0, 40.0)
    return FrameInput(size, size, look_at(eye, np.zeros(3)), proj, 1.0, 40.0, False, pts), pts


def test_gbuffer_contact_equals_numpy_at_each_pixel_normal(gpu):
    fr, pts = two_spheres_frame(speck=True)
    p = gpu(fr, ChainConfig(method="POINTAO"))
    assert "gbuffer" in p["_stages"]
    geo = p["_geo"]
    fg = geo[..., 1] > 0
    coef = contact.coefficients(pts)
    n_world = p["Normal"][fg]
    v = np.stack([contact.visibility(coef[k], n_world) for k in range(3)], axis=-1)
    got = geo[..., 5][fg]
    err = np.abs(v - got[:, None]).min(axis=1)  # the pixel shows one of the two spheres
    assert fg.sum() > 500 and np.quantile(err, 0.99) < 0.01
    assert got.min() < 0.8 and got.max() > 0.99  # the facing sides are darkened, the outer ones not


def test_gbuffer_contact_of_a_sphere_below_a_pixel_is_the_mean_over_its_seen_half(gpu):
    """A layer of touching spheres far below a pixel (0.3 px radius, a LIDaR tile's ground):
    the G-buffer's contact value is contact.seen_visibility's mean over the half of a sphere
    the eye sees, not V at the one normal the pixel's centre hits; that mean lies within the V
    of the half's normals and weighs the dark ones (facing into the neighbours, hidden) less
    than a plain mean would."""
    xs = np.arange(-10, 10) * 2.05
    gx, gy = np.meshgrid(xs, xs)
    pts = np.c_[gx.ravel(), gy.ravel(), np.zeros(gx.size), np.ones(gx.size)]
    eye = np.array([0.0, -300.0, 200.0])
    proj = perspective(0.5, 1.0, 1.0, 1000.0)
    fr = FrameInput(64, 64, look_at(eye, np.zeros(3)), proj, 1.0, 1000.0, False, pts)
    p = gpu(fr, ChainConfig(method="POINTAO"))
    assert p["_contact_stage"]  # the coefficients' CPU work is a stage of its own, before the G-buffer
    geo = p["_geo"]
    fg = geo[..., 1] > 0
    coef = contact.coefficients(pts)
    view = fr.view
    centres = (np.c_[pts[:, :3], np.ones(len(pts))] @ view.T)[:, :3]
    rho = pts[:, 3] * fr.pixels_per_unit_coeff() / -centres[:, 2]
    assert fg.sum() > 30 and np.all(rho < contact.SEEN_PX_LO)
    n_world = p["Normal"][fg]
    eyes = -centres / np.linalg.norm(centres, axis=1, keepdims=True)
    got = geo[..., 5][fg]
    inner = len(xs) // 2 * len(xs) + len(xs) // 2  # a sphere in the middle, neighbours all round
    want = contact.seen_visibility(coef, n_world[:1].repeat(len(pts), 0), eyes, view[:3, :3].T, rho)
    at_normal = contact.visibility(coef[:, None, :], n_world[None])  # (spheres, pixels)
    # each pixel shows one sphere: its seen mean, not its V at the pixel's normal
    err = np.abs(want[:, None] - got[None]).min(axis=0)
    assert np.quantile(err, 0.95) < 2e-3, err
    assert np.quantile(np.abs(at_normal - got[None]).min(axis=0), 0.5) > 0.01
    half = contact.seen_normals(eyes[inner])
    assert half.shape == (contact.SEEN_NORMALS, 3) and np.all(half @ eyes[inner] > 0)  # the seen half
    v = contact.visibility(coef[inner], half @ view[:3, :3])
    assert v.min() < 0.8 and v.min() <= want[inner] <= v.max() and want[inner] > v.mean()


def test_the_contact_work_is_announced_once_per_point_set(gpu):
    """The renderer tells its notify callback (the render engine's status line) before the
    contact term's CPU work starts, naming the point count; a re-render of the same points
    does not compute or announce it again."""
    from pointao.pointao_addon.gpu.chain import Renderer

    small, pts = two_spheres_frame(size=64, distance=400.0)  # sub-pixel: the frame needs the term
    r = Renderer()
    said = []
    r.notify = said.append
    try:
        first = [n for n, _ in r.render(small, ChainConfig(method="POINTAO"))]
        again = [n for n, _ in r.render(small, ChainConfig(method="POINTAO", strength=0.5))]
    finally:
        r.free()
    assert "contact" in first and "contact" not in again
    assert len(said) == 1 and f"{len(pts):,} points" in said[0]


def test_contact_is_left_out_where_every_sphere_is_resolved_and_for_other_methods(gpu):
    from pointao.pointao_addon.gpu.chain import Renderer

    fr, _ = two_spheres_frame()  # spheres of ~20 px radius
    r = Renderer()
    try:
        r.render(fr, ChainConfig(method="POINTAO"))
        assert r.chain[0].contact is False
        geo = r.read_passes(fr, ("Depth",))["_geo"]
        assert np.all(geo[..., 5][geo[..., 1] > 0] == 1)
        small, _ = two_spheres_frame(size=64, distance=400.0)  # sub-pixel
        r.render(small, ChainConfig(method="POINTAO"))
        assert r.chain[0].contact is True
        r.render(small, ChainConfig(method="POINTAO", contact=False))
        assert r.chain[0].contact is False
        r.render(small, ChainConfig(method="GTAO"))
        assert r.chain[0].contact is False
    finally:
        r.free()
