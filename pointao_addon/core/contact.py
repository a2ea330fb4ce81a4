"""Sphere-scale contact occlusion in object space (NumPy only, no bpy, no gpu).

Screen space cannot see what lies inside a pixel. When spheres are smaller than a pixel (a
LIDaR tile, tracers on a vortex sheet seen whole), most of Cycles' AO comes from neighbours
within a few radii: on laspy's autzen tile at 320 x 180, Cycles' AO pass within 2 radii
already reads 0.70 on average, against 0.61 at the full AO distance. The G-buffer holds one
sphere per pixel and misses that part.

So every point carries its own visibility function of the surface normal, computed once per
geometry from its neighbours' centres and radii: for the surface point p = c_i + r_i n of
sphere i, each neighbour sphere j whose near side lies within ``reach`` = CONTACT_RADII r_i
of p blocks the cosine-weighted share F_j(n) of the hemisphere (the form factor of a sphere
of angular radius a at angle t to the normal: sin^2 a cos t when it is above the horizon,
tabulated by quadrature where it straddles it; a normal buried inside a neighbour is never
seen and counts as BURIED_VISIBILITY). Occluders are combined as independent, with the
overlap between them taken out:

    log V_i(n) = k_i sum_j log(1 - F_j(n)),
    k_i = min(1, log(1 - U_i) / sum_j log(1 - W_j)):

seen from the sphere's centre, neighbour j covers the share W_j of all directions (a cap; a
hemisphere when j holds the centre), and the caps together cover U_i, counted on
UNION_DIRECTIONS directions. The product of (1 - W_j) is the free share if the caps lay
independently of each other; where neighbours pile up in the same directions (overlapping
LIDaR points, tracers in a vortex core, a clump) the union is smaller than that, the
product counts the overlap twice, and k_i < 1 takes it out. Caps that exclude each other
(the shell of touching neighbours in the bulk of a packing) would give k_i > 1, but that
bulk is never seen: on the normals a camera outside can see the product is right there, so
k_i is at most 1. Measured with ``benchmarks/contact_vs_ray_casting.py`` (150 points of
each study scene, 256 normals, the exposed ones: not buried, the ray along the normal free
for 12 radii; RMSE / bias against cosine-weighted ray casting of the union, product alone ->
with k_i): cluster 0.199 / -0.106 -> 0.128 / -0.017, vortex 0.142 / -0.062 -> 0.122 /
-0.032, autzen 0.096 / -0.037 -> 0.090 / -0.030, argon and cavity unchanged (0.072, 0.097).
It costs 0.4 s on the vortex's 81,554 tracers (0.7 -> 1.2 s), once per geometry.
k_i scales every coefficient below (V^k).

log V_i is projected onto spherical harmonics up to degree 2 (least squares over the sphere,
from the moments of each pair's zonal function, tabulated once), then its degree-2 part
reduced to its dominant axis:

    V_i(n) = exp(c0 + c1 . n + b (a . n)^2),   n in world space, a unit,

8 numbers per point (``coefficients``), evaluated per fragment in the G-buffer pass, so the
per-pixel value follows the normal the pixel sees. The screen-space near shell then counts
only what lies beyond the reach (reference.near_visibility). Neighbours are searched within
one batch of points (one object); a face (a mesh) is not part of this term.
"""

from __future__ import annotations

import hashlib

import numpy as np

from ...importers.spacing import NEIGHBOUR_CELLS, expand_runs
from .contract import CONTACT_RADII, GOLDEN, SEEN_NORMALS, SEEN_PX_HI, SEEN_PX_LO

BURIED_VISIBILITY = 1.0  # a normal buried inside a neighbour is never seen: it counts as free
_LOG_FLOOR = float(np.log(BURIED_VISIBILITY))  # log V given to buried normals
UNION_DIRECTIONS = 64  # directions from a sphere's centre on which its neighbours' union U_i is measured
UNION_FLOOR = 0.02  # 1 - U_i is taken as at least this (U_i is a count of 64 directions)
UNION_SMALL = (0.02, 0.1)  # k_i blends to 1 as sum_j W_j falls through this range (U_i too coarse there)
EXPONENT_RANGE = (0.25, 1.0)  # k_i is clamped to it: at most 1 (module doc), 0.25 a guard
_TABLE_X = 96  # table steps in centre distance / r_i
_TABLE_RHO = np.geomspace(0.25, 4.0, 17)  # neighbour radius / r_i
_NORMALS = 1024
_CHUNK = 3_000_000  # candidate pairs per step
_tables: dict = {}


def fibonacci_sphere(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    s = np.sqrt(1 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)


def _form_factor_table(n_s=65, n_h=129, rays=4096):
    """F(s, h) on a grid of s in [0, 1] and h in [-1, 1], by quadrature over a cosine-weighted
    Fibonacci set of directions (the closed form sin^2 a cos t holds only above the horizon)."""
    k = np.arange(rays) + 0.5
    cos_t = np.sqrt(1 - k / rays)  # cosine-weighted: sin^2 of the polar angle uniform
    sin_t = np.sqrt(1 - cos_t * cos_t)
    phi = np.pi * (1 + 5**0.5) * k
    wx, wz = sin_t * np.cos(phi), cos_t
    s = np.linspace(0, 1, n_s)
    h = np.linspace(-1, 1, n_h)
    ex, ez = np.sqrt(1 - h * h), h  # the sphere's direction in the x-z plane
    dot = ex[:, None] * wx[None, :] + ez[:, None] * wz[None, :]  # (n_h, rays)
    lim = np.sqrt(1 - s * s)
    return np.stack([(dot > c).mean(1) for c in lim])  # (n_s, n_h)


def form_factor(s: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Cosine-weighted share of the hemisphere a sphere of sin(angular radius) ``s`` covers at
    cos(angle to the normal) ``h`` (tabulated, bilinear)."""
    if "ff" not in _tables:
        _tables["ff"] = _form_factor_table()
    tab = _tables["ff"]
    n_s, n_h = tab.shape
    fs = np.clip(s, 0, 1) * (n_s - 1)
    fh = (np.clip(h, -1, 1) + 1) * 0.5 * (n_h - 1)
    i = np.minimum(fs.astype(np.int64), n_s - 2)
    j = np.minimum(fh.astype(np.int64), n_h - 2)
    a, b = fs - i, fh - j
    return (
        tab[i, j] * (1 - a) * (1 - b)
        + tab[i + 1, j] * a * (1 - b)
        + tab[i, j + 1] * (1 - a) * b
        + tab[i + 1, j + 1] * a * b
    )


def log_visibility(x, rho, mu, reach=CONTACT_RADII):
    """log(1 - F) at the surface point of a unit sphere with normal n, for a neighbour of
    radius ``rho`` whose centre lies ``x`` away in direction e, mu = n . e (all in r_i)."""
    # p = n, centre of j = x e: w = x e - n, |w|^2 = x^2 - 2 x mu + 1
    d2 = np.maximum(x * x - 2 * x * mu + 1, 1e-12)
    d = np.sqrt(d2)
    buried = d <= rho
    s = np.clip(rho / d, 0, 1)
    h = (x * mu - 1) / d  # n . w / |w|
    f = np.clip(form_factor(s, h), 0, 1)
    g = np.log(np.maximum(1 - f, 1e-3))
    g = np.where(buried, _LOG_FLOOR, g)
    return np.where(d - rho < reach, g, 0.0)


def _pair_row(rho, reach):
    """Moments over the unit sphere of one neighbour's zonal log-visibility g(n . e):
    T0 = mean g, T1 = mean g mu, T2 = mean g mu^2, on a grid of centre distance x (in r_i)
    for a neighbour of radius ``rho``; and the grid's x step."""
    mu = fibonacci_sphere(_NORMALS)[:, 2]  # e = z: only mu matters
    step = (1 + rho + reach) / _TABLE_X
    x = np.arange(_TABLE_X + 1) * step
    g = log_visibility(x[:, None], rho, mu[None, :], reach)
    row = np.stack([g.mean(1), (g * mu).mean(1), (g * mu * mu).mean(1)], axis=-1)
    row[-1] = 0.0  # beyond the reach
    return row, step


def pair_tables(reach, rows):
    """The _TABLE_RHO rows ``rows`` of the pair moment table (made once each, on first use):
    (tables (len(_TABLE_RHO), _TABLE_X + 1, 3), x steps)."""
    key = ("pairs", float(reach))
    if key not in _tables:
        _tables[key] = (np.zeros((len(_TABLE_RHO), _TABLE_X + 1, 3)), np.zeros(len(_TABLE_RHO)), set())
    tabs, steps, done = _tables[key]
    for i in set(int(k) for k in rows) - done:
        tabs[i], steps[i] = _pair_row(_TABLE_RHO[i], reach)
        done.add(i)
    return tabs, steps


def _lookup(x, rho, reach):
    grid = np.log(_TABLE_RHO)
    fi = np.clip(
        np.interp(np.log(np.clip(rho, _TABLE_RHO[0], _TABLE_RHO[-1])), grid, np.arange(len(grid))), 0, len(grid) - 1
    )
    i0 = np.minimum(np.floor(fi).astype(np.int64), len(grid) - 2)
    wr = fi - i0
    used = np.unique(i0)
    need = set(used) | {k + 1 for k in np.unique(i0[wr > 0])}
    tabs, steps = pair_tables(reach, need)
    rows = [(i0, 1 - wr)] + ([(i0 + 1, wr)] if np.any(wr > 0) else [])  # equal radii: one row
    out = 0.0
    for ii, wi in rows:
        fx = np.clip(x / np.where(steps[ii] > 0, steps[ii], 1), 0, _TABLE_X)
        j0 = np.minimum(np.floor(fx).astype(np.int64), _TABLE_X - 1)
        wx = (fx - j0)[:, None]
        out = out + wi[:, None] * (tabs[ii, j0] * (1 - wx) + tabs[ii, j0 + 1] * wx)
    return out


_HALF = np.array([o for o in NEIGHBOUR_CELLS if tuple(o) > (0, 0, 0)], np.int64)  # 13 of the 26 neighbours


def _pairs(centres, h):
    """Yield (i, j) index arrays of every unordered pair of points in the same or adjacent
    cells of edge ``h``, each pair once, in chunks."""
    lo = centres.min(0) - h
    cells = np.floor((centres - lo) / h).astype(np.int64)
    dims = cells.max(0) + 2
    keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    order = np.argsort(keys, kind="stable")
    skeys = keys[order]
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    n = len(centres)
    # cells holding points: each point's cell, and where each cell's run starts in the order
    ukeys, first_of, cell_of = np.unique(skeys, return_index=True, return_inverse=True)
    run_end = np.append(first_of[1:], n)
    ucells = cells[order[first_of]]
    point_cell = np.empty(n, np.int64)
    point_cell[order] = cell_of
    for off in [None, *_HALF]:
        if off is None:  # the own cell: the points after this one in the sorted order
            start = rank + 1
            count = run_end[point_cell] - start
        else:
            nk = ((ucells[:, 0] + off[0]) * dims[1] + ucells[:, 1] + off[1]) * dims[2] + ucells[:, 2] + off[2]
            at = np.minimum(np.searchsorted(ukeys, nk), len(ukeys) - 1)
            hit = ukeys[at] == nk
            cell_start = np.where(hit, first_of[at], 0)
            cell_count = np.where(hit, run_end[at] - first_of[at], 0)
            start = cell_start[point_cell]
            count = cell_count[point_cell]
        for owner, at in expand_runs(start, count, chunk=_CHUNK):
            yield owner, order[at]


_PAIRS6 = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _accumulate(acc, i, e, t, sign):
    """Add one direction of pairs (owner i, unit direction ``sign`` e to the neighbour, table
    moments t) to the moment sums."""
    m0, m1, m2 = acc
    n = len(m0)
    t0, t1, t2 = t[:, 0], t[:, 1], t[:, 2]
    # a zonal function's mean(g n n^T) = A e e^T + B (I - e e^T): A = T2, B = (T0 - T2) / 2
    b_ = 0.5 * (t0 - t2)
    a_b = t2 - b_
    m0 += np.bincount(i, t0, n)
    for k in range(3):
        m1[:, k] += np.bincount(i, sign * t1 * e[:, k], n)
    for k, (p, q) in enumerate(_PAIRS6):
        m2[:, k] += np.bincount(i, a_b * e[:, p] * e[:, q] + (b_ if p == q else 0.0), n)


def _dominant_axis(mat, iterations=12):
    """Unit eigenvector of the eigenvalue of largest magnitude of symmetric 3x3 matrices
    (N, 3, 3), and that eigenvalue, by power iteration (NumPy's eigh is 6x slower here)."""
    norms = (mat * mat).sum(1)
    x = mat[np.arange(len(mat)), :, np.argmax(norms, axis=1)]  # the largest column: a good start
    for _ in range(iterations):
        y = np.einsum("nij,nj->ni", mat, x)
        length = np.sqrt((y * y).sum(1))
        ok = length > 1e-30
        x = np.where(ok[:, None], y / np.where(ok, length, 1)[:, None], x)
    x /= np.maximum(np.sqrt((x * x).sum(1)), 1e-30)[:, None]
    return x, np.einsum("ni,nij,nj->n", x, mat, x)


_POPCOUNT = np.array([bin(k).count("1") for k in range(256)], np.uint8)
_UNION_CHUNK = 200_000  # pairs per step of the cap masks (UNION_DIRECTIONS bytes each)


def _add_caps(union, own, e, cos_cap):
    """Add neighbours' caps (unit direction ``e`` from the centre of ``own``, cosine of their
    angular radius) to the owners' union masks over UNION_DIRECTIONS directions and to the sum
    of log(1 - W_j), W_j = (1 - cos) / 2 the cap's share of all directions."""
    masks, log_free = union
    dirs = _tables.setdefault("union_dirs", fibonacci_sphere(UNION_DIRECTIONS).astype(np.float32))
    log_free += np.bincount(own, np.log1p(-0.5 * (1 - cos_cap)), len(log_free))
    for s in range(0, len(own), _UNION_CHUNK):
        sl = slice(s, s + _UNION_CHUNK)
        order = np.argsort(own[sl], kind="stable")
        owners = own[sl][order]
        inside = (e[sl][order].astype(np.float32) @ dirs.T) > cos_cap[sl][order, None].astype(np.float32)
        packed = np.packbits(inside, axis=1).view(np.uint64)  # (pairs, UNION_DIRECTIONS / 64)
        first = np.flatnonzero(np.r_[True, owners[1:] != owners[:-1]])
        masks[owners[first]] |= np.bitwise_or.reduceat(packed, first, axis=0)


def union_exponent(union):
    """k_i of every point from its union masks and sum of log(1 - W_j) (module doc)."""
    masks, log_free = union
    covered = _POPCOUNT[masks.view(np.uint8)].sum(1) / UNION_DIRECTIONS
    ratio = np.log(np.maximum(1 - covered, UNION_FLOOR)) / np.minimum(log_free, -1e-12)
    lo, hi = UNION_SMALL
    t = np.clip((-log_free - lo) / (hi - lo), 0, 1)
    blend = t * t * (3 - 2 * t)
    return 1 + (np.clip(ratio, *EXPONENT_RANGE) - 1) * blend


def _add_pairs(acc, c, r, i, j, reach, union=None):
    """Add the unordered pairs (i, j) that are within either one's reach to the moment sums."""
    v = c[j] - c[i]
    dist = np.sqrt((v * v).sum(1))
    ri, rj = r[i], r[j]
    # i sees j when j's near side is within i's reach, and the other way round
    near_i = dist < (1 + reach) * ri + rj
    near_j = dist < (1 + reach) * rj + ri
    keep = np.flatnonzero((near_i | near_j) & (dist > 1e-6 * np.minimum(ri, rj)))
    if not len(keep):
        return
    i, j, dist, ri, rj = i[keep], j[keep], dist[keep], ri[keep], rj[keep]
    e = v[keep] / dist[:, None]
    if union is not None:  # the caps seen from each centre (a neighbour holding it: a hemisphere)
        for own, other, sign, sel in ((i, rj, 1.0, near_i[keep]), (j, ri, -1.0, near_j[keep])):
            cos_cap = np.sqrt(np.maximum(1 - (other[sel] / dist[sel]) ** 2, 0))
            _add_caps(union, own[sel], sign * e[sel], cos_cap)
    if np.array_equal(ri, rj):  # one lookup serves both directions (the direction flips, the moments do not)
        t = _lookup(dist / ri, np.ones_like(ri), reach)
        _accumulate(acc, i, e, t, 1.0)
        _accumulate(acc, j, e, t, -1.0)
        return
    for own, other, sign, sel in ((i, j, 1.0, near_i[keep]), (j, i, -1.0, near_j[keep])):
        t = _lookup(dist[sel] / r[own[sel]], r[other[sel]] / r[own[sel]], reach)
        _accumulate(acc, own[sel], e[sel], t, sign)


def coefficients(points: np.ndarray, reach=CONTACT_RADII) -> np.ndarray:
    """(N, 8) float32 per point (xyz + radius, world units): c0, c1 (xyz), b, a (xyz) of
    V(n) = exp(c0 + c1 . n + b (a . n)^2) (module doc). Points without neighbours get
    (0, 0, 0, 0, 0, 0, 0, 1): visibility 1."""
    pts = np.asarray(points, np.float64).reshape(-1, 4)
    n = len(pts)
    out = np.zeros((n, 8), np.float32)
    out[:, 7] = 1.0
    if n < 2:
        return out
    c = (pts[:, :3] - pts[:, :3].mean(0)).astype(np.float32)  # relative: float32 is exact enough
    r = pts[:, 3].astype(np.float32)
    acc = (np.zeros(n), np.zeros((n, 3)), np.zeros((n, 6)))  # mean g, mean g n, mean g n n^T
    union = (np.zeros((n, UNION_DIRECTIONS // 64), np.uint64), np.zeros(n))  # cap masks, sum log(1 - W_j)
    # cells fit the common radius; the few larger spheres (a probe among atoms) are paired with
    # every point directly, so one big sphere does not make every cell hold the whole scene
    r_cell = float(np.quantile(r, 0.98)) if n > 50 else float(r.max())
    big = np.flatnonzero(r > r_cell)
    if len(big) * n > 50_000_000:  # many distinct large radii: cells for the largest
        r_cell, big = float(r.max()), big[:0]
    small = np.ones(n, bool)
    small[big] = False
    for i, j in _pairs(c, r_cell * (2 + reach)):
        if len(big):
            both = small[i] & small[j]
            i, j = i[both], j[both]
        _add_pairs(acc, c, r, i, j, reach, union)
    for k, b in enumerate(big):  # each big sphere with every point, each pair once
        j = np.delete(np.arange(n), big[: k + 1])
        _add_pairs(acc, c, r, np.full(len(j), b), j, reach, union)
    m0, m1, m2 = acc
    mat = np.empty((n, 3, 3))
    for k, (p, q) in enumerate(_PAIRS6):
        mat[:, p, q] = mat[:, q, p] = m2[:, k]
    traceless = mat - (m0 / 3)[:, None, None] * np.eye(3)
    # least squares on the sphere: g ~ m0 + 3 m1 . n + (15/2) n^T T n; the degree-2 part is
    # reduced to its dominant axis a: (15/2) T ~ (3/2) lam (a a^T - I/3), lam = (15/2) tau,
    # so b = (45/4) tau and the constant takes -b/3
    axis, tau = _dominant_axis(traceless)
    b = 11.25 * tau
    k = union_exponent(union)  # V^k: every coefficient of log V scaled
    out[:, 0] = k * (m0 - b / 3)
    out[:, 1:4] = k[:, None] * 3 * m1
    out[:, 4] = k * b
    out[:, 5:8] = axis
    return out


_cache: dict = {}
MAX_POINTS = 1_000_000  # objects with more points go without the term: it costs about 30 us a point (NumPy, 2 cores:
# lidar demo 250,000 points 7.4 s, 1,000,000 29.4 s), once per point set; at 2,000,000 (the limit until 24 Dec 2026)
# the built-in lidar demo, of exactly that many, spent a minute in it before its first frame
CACHE_POINTS = 8_000_000  # coefficients kept for this many points in all (256 MB), newest first


def cached_coefficients(points: np.ndarray) -> np.ndarray:
    """``coefficients`` of a point set, kept for the last sets (up to CACHE_POINTS) by content, so a
    re-render of the same points (new settings, a new view, a render after the viewport) does
    not compute them again."""
    pts = np.ascontiguousarray(points, np.float64)
    key = (pts.shape, hashlib.blake2b(pts.data, digest_size=16).digest())
    coef = _cache.pop(key, None)
    if coef is None:
        coef = coefficients(pts)
    _cache[key] = coef
    while len(_cache) > 1 and sum(len(v) for v in _cache.values()) > CACHE_POINTS:
        _cache.pop(next(iter(_cache)))
    return coef


def seen_normals(eye: np.ndarray) -> np.ndarray:
    """(..., SEEN_NORMALS, 3) the normals over the half of a sphere the eye sees, as it sees them
    (cosine-weighted about ``eye``, the view-space unit vector from the sphere towards the eye,
    a Fibonacci set in the eye's tangent frame): twin of the set in gbuffer_points_frag.glsl."""
    from .reference import tangent_frame

    e = np.asarray(eye, np.float32)
    t, b = tangent_frame(e)
    j = np.arange(SEEN_NORMALS)
    u = ((j + 0.5) / SEEN_NORMALS).astype(np.float32)
    phi = (np.float32(2 * np.pi) * ((j * GOLDEN) % 1.0)).astype(np.float32)
    across = np.cos(phi)[:, None] * t[..., None, :] + np.sin(phi)[:, None] * b[..., None, :]
    return (np.sqrt(1 - u)[:, None] * e[..., None, :] + np.sqrt(u)[:, None] * across).astype(np.float32)


def seen_visibility(coef: np.ndarray, normal: np.ndarray, eye: np.ndarray, to_world: np.ndarray, rho) -> np.ndarray:
    """The contact value the G-buffer writes for a pixel of a sphere (twin of
    gbuffer_points_frag.glsl): V at the pixel's world normal ``normal``, and for a sphere of
    ``rho`` px radius below SEEN_PX_HI the mean of V over the half of the sphere the eye sees
    instead (all of it below SEEN_PX_LO, blended between): a pixel that holds a whole sphere
    shows all of that half, not the one point its centre hits. Over seen_normals(eye)
    (``to_world`` the view's 3 x 3 rotation back to world), each weighed by V itself: the part
    of a sphere facing n is seen about as often as the hemisphere over n is free, and the parts
    that face into its neighbours are hidden. Rows of coef (..., 8), normal and eye (..., 3),
    rho (...)."""
    from .reference import smoothstep

    coef = np.asarray(coef, np.float32)
    vis = visibility(coef, normal)
    v = visibility(coef[..., None, :], seen_normals(eye) @ np.asarray(to_world, np.float32).T)
    wsum = v.sum(-1)
    seen = np.where(wsum > 0, (v * v).sum(-1) / np.maximum(wsum, np.float32(1e-30)), vis)
    spread = np.float32(1) - smoothstep(np.float32(SEEN_PX_LO), np.float32(SEEN_PX_HI), np.asarray(rho, np.float32))
    return (vis + (seen - vis) * spread).astype(np.float32)


def visibility(coef: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """V(n) of ``coefficients`` rows (..., 8) at world normals (..., 3), clamped to [0, 1]."""
    coef = np.asarray(coef, np.float32)
    nn = np.asarray(normals, np.float32)
    g = coef[..., 0] + (coef[..., 1:4] * nn).sum(-1) + coef[..., 4] * (coef[..., 5:8] * nn).sum(-1) ** 2
    return np.clip(np.exp(np.minimum(g, 0)), 0, 1).astype(np.float32)
