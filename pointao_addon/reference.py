"""NumPy twin of the GPU pass chain (no bpy, no gpu).

Every function here mirrors one GLSL stage in ``shaders/`` line for line, on the
same G-buffer layout, so tests can hold the two together. It is also the
written-down definition of the method as implemented:

G-buffer ("geo", H x W x 4, float32, row 0 = bottom of the image):
    geo[..., 0]  z    view-space distance along the viewing axis (scene units, > 0)
    geo[..., 1]  cov  coverage, 1 on a surface, 0 on background (also in the pyramid)
    geo[..., 2:] oct  view-space unit normal, octahedral encoding

PointAO for a pixel P (paper section 4, notes/algorithm.md), levels l = 0..L-1, j = l + 1:

    radius_j(P) = z(P) * (j^2 + j*r0) / (1 - c * d_j(P))          [pixels]

    d_j(P)  normalised depth of P read at level j: (z - z_lo) / D clamped to [0, 1],
            where [z_lo, z_lo + D] is the depth slab of the scene's bounding sphere.
            Guard: the paper's d runs to 1 at the far clip plane, so 1/(1 - d) is
            infinite there. We normalise over the content, not the clip range, and
            scale by c = 0.75, so the factor stays in [1, 4] for any clip range.
    z(P)    the zoom: pixels per scene unit at P's depth, times the reach unit
            u = radius_scale * D / 100. Pixels per unit are (H/2) * P[1][1] / z
            (perspective) or (H/2) * P[1][1] (orthographic), so the AO reach is a
            fixed length in the scene: invariant under scaling the scene and the
            camera together, and under changing the resolution (the pixel radius
            scales with H).

    AO(P) = clamp(1 - 2 * strength / L_used * sum_l (1/N_l) sum_i g_l(w_i) * V * cov_q, 0, 1)
            (the 2 is 1 / E<w, n> for the kernel, uniform in height over the hemisphere, so a
            fully occluded hemisphere reads 0 at strength 1)
    g_l(w) = (1 - smoothstep(bias, lambda_l, dz)) * <w/|w|, n_l(P)>
    lambda_l = max(falloff * R_l / D, 2*bias)   R_l the level radius in scene units
            An occluder further in front of P than about ``falloff`` level radii lies
            outside the sampled hemisphere and fades out (no halos from objects floating
            far in front). OpenWalnut's LineAO uses falloff * (1 - l/(L-1))^2 in clip
            depth instead: that is 0/0 for L = 1, gives smoothstep reversed edges on the
            last level, and shuts the outer levels off exactly where PointAO needs them.
            The floor 2*bias keeps the smoothstep edges ordered.
    dz = (z_l(P) - z_q) / D
    V = dz > bias and z_q < z_s - bias*D: the occluder is in front of P and in front of
        the sample point s = P + R w (R the level radius in scene units), i.e. it blocks
        the direction w as V(w, P) in the paper's eq. 1 asks. Without the second test a
        convex glyph occludes itself wherever its own centre is nearer the eye.

N_l counts the samples that land on the image; a level with none is skipped
(guard against 1/0). Coarse occluders carry their coverage cov_q, so holes
between points occlude less, as they should.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

F32 = np.float32
REACH_UNIT = 1.0 / 100.0  # u = radius_scale * D * REACH_UNIT
DEPTH_FACTOR = 0.75  # c in 1 / (1 - c d): radius grows at most 4x from front to back
DEPTH_BIAS = 2.0e-4  # in units of the scene diameter D
MAX_LEVELS = 8
BACKGROUND_Z = 3.0e38  # depth the AO stages write on background (common.glsl)
COSINE_NORM = 2.0  # 1 / E<w, n> of the kernel
BLUR_TOLERANCE = 0.01  # in units of D
MAX_SAMPLES = 64


@dataclass
class AOParams:
    """Everything the AO stages read besides the G-buffer."""

    levels: int = 3
    samples: int = 16
    r0: float = 1.5
    radius_scale: float = 1.0
    strength: float = 1.0
    falloff: float = 2.0
    z_lo: float = 0.0  # front of the scene's bounding sphere, view depth
    diameter: float = 1.0  # D: the bounding sphere's diameter
    ppu_coeff: float = 1.0  # (H/2) * P[1][1]
    ortho: bool = False
    # Crytek SSAO: one radius as a fraction of D
    ssao_radius: float = 0.03
    ssao_strength: float = 1.0
    seed: int = 7

    @property
    def reach_px_unit(self) -> float:
        return float(self.radius_scale * self.diameter * REACH_UNIT)


# ---------------------------------------------------------------- encodings
def oct_encode(n: np.ndarray) -> np.ndarray:
    """Unit vectors (..., 3) to octahedral coordinates (..., 2) in [-1, 1]."""
    n = np.asarray(n, dtype=F32)
    s = np.abs(n[..., 0]) + np.abs(n[..., 1]) + np.abs(n[..., 2])
    s = np.where(s > 0, s, F32(1))
    p = n[..., :2] / s[..., None]
    neg = n[..., 2] < 0
    sign = np.where(p >= 0, F32(1), F32(-1))
    folded = (1 - np.abs(p[..., ::-1])) * sign
    return np.where(neg[..., None], folded, p).astype(F32)


def oct_decode(e: np.ndarray) -> np.ndarray:
    """Octahedral coordinates (..., 2) to unit vectors (..., 3)."""
    e = np.asarray(e, dtype=F32)
    z = 1 - np.abs(e[..., 0]) - np.abs(e[..., 1])
    t = np.clip(-z, 0, None)
    x = e[..., 0] + np.where(e[..., 0] >= 0, -t, t)
    y = e[..., 1] + np.where(e[..., 1] >= 0, -t, t)
    v = np.stack([x, y, z], axis=-1)
    return safe_normalize(v, np.array([0, 0, 1], F32))


def safe_normalize(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Normalise along the last axis; zero vectors become ``fallback``."""
    v = np.asarray(v, dtype=F32)
    length = np.sqrt(np.sum(v * v, axis=-1, keepdims=True))
    ok = length > 1e-12
    out = v / np.where(ok, length, F32(1))
    return np.where(ok, out, np.broadcast_to(fallback, v.shape)).astype(F32)


# ---------------------------------------------------------------- sampling
def sample_kernel(levels: int, samples: int, seed: int = 7) -> np.ndarray:
    """Sample vectors, (levels, samples, 3) float32, in the +z hemisphere.

    Directions are stratified (a spherical Fibonacci set, randomly turned per
    level), lengths grow from 0.2 to 1 so near occluders are sampled more
    densely (the vectors are deliberately not normalised, as in LineAO).
    """
    rng = np.random.default_rng(seed)
    out = np.zeros((levels, samples, 3), dtype=np.float64)
    i = np.arange(samples) + 0.5
    golden = np.pi * (3.0 - np.sqrt(5.0))
    for lvl in range(levels):
        cos_t = 1.0 - i / samples  # uniform in the hemisphere's height
        sin_t = np.sqrt(np.clip(1.0 - cos_t**2, 0.0, 1.0))
        phi = golden * i + rng.uniform(0, 2 * np.pi)
        d = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1)
        scale = 0.2 + 0.8 * (rng.permutation(samples) + 0.5) / samples
        out[lvl] = d * scale[:, None]
    return out.astype(F32)


def ssao_kernel(samples: int, seed: int = 11) -> np.ndarray:
    """Crytek SSAO sample offsets inside the unit sphere, (samples, 3) float32."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(samples, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    scale = 0.1 + 0.9 * ((np.arange(samples) + 0.5) / samples) ** 2
    return (d * scale[:, None]).astype(F32)


def rotation_angle(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per-pixel rotation of the kernel: a 4x4 interleaved pattern of 16 angles.

    The blur stage averages exactly this 4x4 footprint, which removes the pattern.
    """
    order = np.array([0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5])
    k = order[(np.asarray(y) % 4) * 4 + (np.asarray(x) % 4)]
    return ((k.astype(F32) + F32(0.5)) * F32(2 * np.pi / 16)).astype(F32)


def level_sizes(width: int, height: int, levels: int) -> list[tuple[int, int]]:
    sizes = [(int(width), int(height))]
    for _ in range(1, levels):
        w, h = sizes[-1]
        sizes.append((max(1, (w + 1) // 2), max(1, (h + 1) // 2)))
    return sizes


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0, 1)
    return t * t * (3 - 2 * t)


def radius_for_level(j: int, r0: float, zoom_px: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Paper section 4: z(P) (j^2 + j r0) / (1 - d_j(P)), with the guarded d (see module doc)."""
    return zoom_px * F32(j * j + j * r0) / (1 - F32(DEPTH_FACTOR) * d)


def depth_lambda(radius_world, diameter: float, falloff: float):
    """Width of the depth falloff (units of D): ``falloff`` level radii, never below
    2*bias (no reversed smoothstep)."""
    return np.maximum(F32(falloff) * radius_world / F32(diameter), F32(2.0 * DEPTH_BIAS)).astype(F32)


def pixels_per_unit(z: np.ndarray, p: AOParams) -> np.ndarray:
    """Pixels per scene unit at view depth z."""
    if p.ortho:
        return np.full_like(z, F32(p.ppu_coeff))
    return (F32(p.ppu_coeff) / np.maximum(z, F32(1e-20))).astype(F32)


def zoom_pixels(ppu: np.ndarray, p: AOParams, height: int) -> np.ndarray:
    """z(P): pixels covered by the reach unit (see module doc), at most 4 image heights."""
    return np.minimum(ppu * F32(p.reach_px_unit), F32(4 * height)).astype(F32)


# ---------------------------------------------------------------- pyramid
def downsample(geo: np.ndarray) -> np.ndarray:
    """One pyramid step: binomial [1 3 3 1] filter, stride 2, coverage-weighted.

    Background (cov 0) never enters a foreground depth or normal; the output
    coverage is the weighted mean of the input coverage.
    """
    h, w = geo.shape[:2]
    nh, nw = max(1, (h + 1) // 2), max(1, (w + 1) // 2)
    taps = np.array([1, 3, 3, 1], dtype=F32)
    z = geo[..., 0]
    c = geo[..., 1]
    n = oct_decode(geo[..., 2:4])
    wsum = np.zeros((nh, nw), F32)
    csum = np.zeros((nh, nw), F32)
    zsum = np.zeros((nh, nw), F32)
    nsum = np.zeros((nh, nw, 3), F32)
    iy = np.arange(nh)
    ix = np.arange(nw)
    for a in range(4):
        sy = 2 * iy - 1 + a
        vy = (sy >= 0) & (sy < h)
        sy = np.clip(sy, 0, h - 1)
        for b in range(4):
            sx = 2 * ix - 1 + b
            vx = (sx >= 0) & (sx < w)
            sx = np.clip(sx, 0, w - 1)
            wt = (taps[a] * taps[b]) * (vy[:, None] & vx[None, :]).astype(F32)
            cc = c[sy[:, None], sx[None, :]] * wt
            wsum += wt
            csum += cc
            zsum += cc * z[sy[:, None], sx[None, :]]
            nsum += cc[..., None] * n[sy[:, None], sx[None, :]]
    out = np.zeros((nh, nw, 4), F32)
    has = csum > 0
    out[..., 0] = np.where(has, zsum / np.where(has, csum, 1), 0)
    out[..., 1] = csum / wsum
    nrm = safe_normalize(nsum, np.array([0, 0, 1], F32))
    out[..., 2:4] = np.where(has[..., None], oct_encode(nrm), 0)
    return out


def build_pyramid(geo0: np.ndarray, levels: int) -> list[np.ndarray]:
    pyr = [np.asarray(geo0, dtype=F32)]
    for _ in range(1, levels):
        pyr.append(downsample(pyr[-1]))
    return pyr


# ---------------------------------------------------------------- AO stages
def level_occlusion(g, lvl, kernel, px, py, z0, n0, zoom, inv_ppu, ca, sa, p: AOParams, size0):
    """Occlusion of one level (the mean over on-screen samples, in [0, 1] before the cosine
    normalisation) at the pixel centres (px, py) given in level-0 pixels, and whether the
    level had any sample on screen. Twin of accumulate_level in pointao_frag.glsl."""
    w, h = size0
    lh, lw = g.shape[:2]
    d_inv = F32(1.0 / p.diameter)
    sx_scale, sy_scale = F32(lw / w), F32(lh / h)
    tx = np.minimum((px * sx_scale).astype(np.int64), lw - 1)
    ty = np.minimum((py * sy_scale).astype(np.int64), lh - 1)
    own = g[ty, tx]
    own_ok = own[..., 1] > 0
    zl = np.where(own_ok, own[..., 0], z0)
    nl = np.where(own_ok[..., None], oct_decode(own[..., 2:4]), n0)
    dl = np.clip((zl - F32(p.z_lo)) * d_inv, 0, 1)
    radius = radius_for_level(lvl + 1, p.r0, zoom, dl)
    lam = depth_lambda(radius * inv_ppu, p.diameter, p.falloff)
    acc = np.zeros(px.shape, F32)
    cnt = np.zeros(px.shape, F32)
    for i in range(p.samples):
        k = kernel[lvl, i]
        wx = ca * k[0] - sa * k[1]
        wy = sa * k[0] + ca * k[1]
        wv = np.stack([wx, wy, np.broadcast_to(k[2], wx.shape)], axis=-1).astype(F32)
        flip = np.sum(wv * nl, axis=-1) < 0
        wv = np.where(flip[..., None], -wv, wv)
        sxp = px + radius * wv[..., 0]
        syp = py + radius * wv[..., 1]
        on = (sxp >= 0) & (sxp < w) & (syp >= 0) & (syp < h)
        qx = np.clip((np.where(on, sxp, 0) * sx_scale).astype(np.int64), 0, lw - 1)
        qy = np.clip((np.where(on, syp, 0) * sy_scale).astype(np.int64), 0, lh - 1)
        q = g[qy, qx]
        dz = (zl - q[..., 0]) * d_inv
        z_s = zl - wv[..., 2] * radius * inv_ppu
        ahead = (z_s - q[..., 0]) * d_inv > F32(DEPTH_BIAS)
        occ = (q[..., 1] > 0) & (dz > F32(DEPTH_BIAS)) & ahead
        gd = 1 - smoothstep(F32(DEPTH_BIAS), lam, dz)
        klen = F32(np.linalg.norm(k))
        cos_w = np.sum(wv * nl, axis=-1) / klen
        acc += np.where(on & occ, gd * cos_w * q[..., 1], 0).astype(F32)
        cnt += on.astype(F32)
    has = cnt > 0
    return np.where(has, acc / np.where(has, cnt, 1), 0).astype(F32), has


def _pixel_setup(geo, xx, yy, centres, p: AOParams, height):
    px, py = centres
    ang = rotation_angle(xx, yy)
    z0 = geo[..., 0]
    n0 = oct_decode(geo[..., 2:4])
    ppu = pixels_per_unit(z0, p)
    zoom = zoom_pixels(ppu, p, height)
    inv_ppu = F32(1) / np.maximum(ppu, F32(1e-30))
    return dict(px=px, py=py, z0=z0, n0=n0, zoom=zoom, inv_ppu=inv_ppu,
                ca=np.cos(ang).astype(F32), sa=np.sin(ang).astype(F32))  # fmt: skip


def outer_levels(pyramid: list[np.ndarray], p: AOParams) -> np.ndarray:
    """Levels 1..L-1 evaluated on the level-1 grid (half resolution), as the split chain does.
    Returns (level-1 h, w, 3): summed occlusion, levels used, and depth (BACKGROUND_Z off the
    foreground). Twin of the COARSE variant of pointao_frag.glsl."""
    g1 = pyramid[1]
    h1, w1 = g1.shape[:2]
    h, w = pyramid[0].shape[:2]
    kernel = sample_kernel(len(pyramid), p.samples, p.seed)
    yy, xx = np.mgrid[0:h1, 0:w1]
    centres = ((xx.astype(F32) + F32(0.5)) * F32(w / w1), (yy.astype(F32) + F32(0.5)) * F32(h / h1))
    s = _pixel_setup(g1, xx, yy, centres, p, h)
    total = np.zeros((h1, w1), F32)
    used = np.zeros((h1, w1), F32)
    for lvl in range(1, len(pyramid)):
        occ, has = level_occlusion(pyramid[lvl], lvl, kernel, size0=(w, h), p=p, **s)
        total += occ
        used += has.astype(F32)
    fg = g1[..., 1] > 0
    out = np.zeros((h1, w1, 3), F32)
    out[..., 0] = np.where(fg, total, 0)
    out[..., 1] = np.where(fg, used, 0)
    out[..., 2] = np.where(fg, g1[..., 0], F32(BACKGROUND_Z))
    return out


def upsample_outer(outer: np.ndarray, geo0: np.ndarray, p: AOParams):
    """Joint-bilateral upsampling of the half-resolution sums to full resolution: bilinear
    weights over the 2 x 2 nearest coarse texels, keeping only those within the blur's depth
    tolerance (x2, coarse texels are 2 pixels); without any, the closest in depth."""
    h, w = geo0.shape[:2]
    h1, w1 = outer.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    cx = (xx.astype(F32) + F32(0.5)) * F32(w1 / w) - F32(0.5)
    cy = (yy.astype(F32) + F32(0.5)) * F32(h1 / h) - F32(0.5)
    bx, by = np.floor(cx), np.floor(cy)
    fx, fy = cx - bx, cy - by
    z0 = geo0[..., 0]
    lim = F32(BLUR_TOLERANCE * p.diameter) + F32(16) / np.maximum(pixels_per_unit(z0, p), F32(1e-30))
    wsum = np.zeros((h, w), F32)
    tsum = np.zeros((h, w), F32)
    usum = np.zeros((h, w), F32)
    best = np.full((h, w), np.inf, F32)
    best_t = np.zeros((h, w), F32)
    best_u = np.zeros((h, w), F32)
    for dy in (0, 1):
        for dx in (0, 1):
            qx = np.clip(bx.astype(np.int64) + dx, 0, w1 - 1)
            qy = np.clip(by.astype(np.int64) + dy, 0, h1 - 1)
            c = outer[qy, qx]
            wb = (fx if dx else 1 - fx) * (fy if dy else 1 - fy)
            gap = np.abs(c[..., 2] - z0)
            fg = c[..., 2] < F32(BACKGROUND_Z)
            ok = fg & (gap <= lim)
            wt = np.where(ok, wb + F32(1e-4), 0).astype(F32)
            wsum += wt
            tsum += wt * c[..., 0]
            usum += wt * c[..., 1]
            closer = fg & (gap < best)
            best = np.where(closer, gap, best)
            best_t = np.where(closer, c[..., 0], best_t)
            best_u = np.where(closer, c[..., 1], best_u)
    has = wsum > 0
    total = np.where(has, tsum / np.where(has, wsum, 1), best_t).astype(F32)
    used = np.where(has, usum / np.where(has, wsum, 1), best_u).astype(F32)
    return total, used


def pointao(pyramid: list[np.ndarray], p: AOParams, split: bool = False) -> np.ndarray:
    """PointAO on a pyramid; returns AO (H x W) in [0, 1], 1 on background.

    With ``split`` (and L > 1), levels 1..L-1 are evaluated at half resolution and
    upsampled (outer_levels, upsample_outer): they read the coarse pyramid levels and have
    radii of several pixels, so their occlusion varies slowly; level 0 keeps full resolution
    for the crisp contact shadows."""
    geo0 = pyramid[0]
    h, w = geo0.shape[:2]
    kernel = sample_kernel(len(pyramid), p.samples, p.seed)
    yy, xx = np.mgrid[0:h, 0:w]
    s = _pixel_setup(geo0, xx, yy, (xx.astype(F32) + F32(0.5), yy.astype(F32) + F32(0.5)), p, h)
    fg = geo0[..., 1] > 0
    total = np.zeros((h, w), F32)
    used = np.zeros((h, w), F32)
    full_levels = 1 if split and len(pyramid) > 1 else len(pyramid)
    for lvl in range(full_levels):
        occ, has = level_occlusion(pyramid[lvl], lvl, kernel, size0=(w, h), p=p, **s)
        total += occ
        used += has.astype(F32)
    if full_levels < len(pyramid):
        t_out, u_out = upsample_outer(outer_levels(pyramid, p), geo0, p)
        total += t_out
        used += u_out
    ao = 1 - F32(COSINE_NORM * p.strength) * total / np.maximum(used, 1)
    ao = np.where(used > 0, ao, 1)
    return np.where(fg, np.clip(ao, 0, 1), 1).astype(F32)


def blur(ao: np.ndarray, geo0: np.ndarray, p: AOParams) -> np.ndarray:
    """Depth-aware 4x4 box over the rotation tile. Neighbours further in depth than
    0.01 D + 8 pixel footprints (a slope of 2 across the tile), and background, are left out."""
    h, w = ao.shape
    z = geo0[..., 0]
    fg = geo0[..., 1] > 0
    acc = np.zeros((h, w), F32)
    wsum = np.zeros((h, w), F32)
    lim = F32(BLUR_TOLERANCE * p.diameter) + F32(8) / np.maximum(pixels_per_unit(z, p), F32(1e-30))
    for dy in range(-2, 2):
        for dx in range(-2, 2):
            yy = np.arange(h)[:, None] + dy
            xx = np.arange(w)[None, :] + dx
            ok = (yy >= 0) & (yy < h) & (xx >= 0) & (xx < w)
            yc, xc = np.clip(yy, 0, h - 1), np.clip(xx, 0, w - 1)
            yc, xc = np.broadcast_arrays(yc, xc)
            same = ok & fg[yc, xc] & (np.abs(z[yc, xc] - z) <= lim)
            acc += np.where(same, ao[yc, xc], 0)
            wsum += same.astype(F32)
    out = np.where(wsum > 0, acc / np.maximum(wsum, 1), ao)
    return np.where(fg, out, 1).astype(F32)


def ssao(geo0: np.ndarray, proj: np.ndarray, p: AOParams) -> np.ndarray:
    """Crytek SSAO (twin of shaders/ssao_frag.glsl): sample points in a sphere of one
    radius R = ssao_radius * D around P, projected; the share that lies behind the visible
    surface is the occlusion, occluders much further than R in depth count R / gap."""
    h, w = geo0.shape[:2]
    pm = np.asarray(proj, np.float64).astype(F32)
    kernel = ssao_kernel(p.samples)
    yy, xx = np.mgrid[0:h, 0:w]
    pcx = xx.astype(F32) + F32(0.5)
    pcy = yy.astype(F32) + F32(0.5)
    z0 = geo0[..., 0]
    fg = geo0[..., 1] > 0
    ndc_x = pcx / F32(w) * 2 - 1
    ndc_y = pcy / F32(h) * 2 - 1
    if p.ortho:
        vx = (ndc_x - pm[0, 3]) / pm[0, 0]
        vy = (ndc_y - pm[1, 3]) / pm[1, 1]
    else:
        vx = z0 * (ndc_x + pm[0, 2]) / pm[0, 0]
        vy = z0 * (ndc_y + pm[1, 2]) / pm[1, 1]
    vz = -z0
    radius = F32(p.ssao_radius * p.diameter)
    bias = F32(DEPTH_BIAS * p.diameter)
    ang = rotation_angle(xx, yy)
    ca, sa = np.cos(ang).astype(F32), np.sin(ang).astype(F32)
    occ = np.zeros((h, w), F32)
    cnt = np.zeros((h, w), F32)
    for k in kernel:
        sx = vx + radius * (ca * k[0] - sa * k[1])
        sy = vy + radius * (sa * k[0] + ca * k[1])
        sz = vz + radius * k[2]
        cx = pm[0, 0] * sx + pm[0, 1] * sy + pm[0, 2] * sz + pm[0, 3]
        cy = pm[1, 0] * sx + pm[1, 1] * sy + pm[1, 2] * sz + pm[1, 3]
        cw = pm[3, 0] * sx + pm[3, 1] * sy + pm[3, 2] * sz + pm[3, 3]
        front = cw > 0
        cw = np.where(front, cw, 1)
        spx = (cx / cw * F32(0.5) + F32(0.5)) * F32(w)
        spy = (cy / cw * F32(0.5) + F32(0.5)) * F32(h)
        on = front & (spx >= 0) & (spx < w) & (spy >= 0) & (spy < h)
        qx = np.clip(np.where(on, spx, 0).astype(np.int64), 0, w - 1)
        qy = np.clip(np.where(on, spy, 0).astype(np.int64), 0, h - 1)
        q = geo0[qy, qx]
        gap = np.abs(z0 - q[..., 0])
        hit = (q[..., 1] > 0) & (q[..., 0] < -sz - bias)
        weight = np.where(gap < radius, F32(1), radius / np.maximum(gap, F32(1e-30)))
        occ += np.where(on & hit, weight, 0).astype(F32)
        cnt += on.astype(F32)
    ao = np.where(cnt > 0, 1 - F32(p.ssao_strength) * occ / np.maximum(cnt, 1), 1)
    return np.where(fg, np.clip(ao, 0, 1), 1).astype(F32)
