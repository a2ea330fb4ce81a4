"""NumPy twin of the GPU pass chain (no bpy, no gpu).

Every function here mirrors one GLSL stage in ``shaders/`` on the same G-buffer layout, so
tests can hold the two together. It is also the written-down definition of the method as
implemented.

G-buffer (H x W, row 0 = bottom of the image):
    geo[..., 0]    z      view-space distance along the viewing axis (scene units, > 0)
    geo[..., 1]    cov    coverage, 1 on a surface, 0 on background
    geo[..., 2:4]  oct    view-space unit normal, octahedral encoding
    geo[..., 4]    thick  the occluder's thickness: 2 r for a sphere of radius r (the sphere
                          is then known exactly: centre = position - r n), SURFACE_MARK (< 0)
                          for a mesh face, 0 on background
    geo[..., 5]    vis_c  the sphere's contact visibility at this pixel's normal (contact.py:
                          object-space occlusion by neighbours within CONTACT_RADII radii);
                          1 on faces, and when the channel is absent
Pyramid levels l >= 1 (W/2^l x H/2^l, binomial filter, coverage-weighted):
    (z, cov, thick, 0); a face counts SURFACE_THICKNESS * D thick there.

What PointAO estimates: Cycles' Ambient Occlusion pass, i.e. the cosine-weighted share of
the hemisphere around the normal that is free of geometry within the AO distance

    ao_distance = R_{L-1},   R_l = u (j^2 + j r0) / (1 - c d(P)),  j = l + 1,
    u = radius_scale * D / 100 (D the diameter of the scene's bounding sphere),

d(P) the depth of P over the scene's depth slab, c the depth scaling (0 by default: the
reach is one distance in the scene; the paper's up to 1/(1 - c) growth towards the back
is available). Level l of the pyramid covers the distance shell (R_{l-1}, R_l] (R_{-1} = 0):
near shells are read at full resolution, far shells at coarse resolution, so the cost per
shell stays a few texels (paper section 4: small radii for crisp detail, large radii on
coarse levels for the global shadow).

For a pixel P (view position p, normal n), S rays w_i, cosine-distributed in the hemisphere
of n (a Fibonacci set of 16 S directions split over the 4 x 4 pixel tile, so the 4 x 4 blur
sees all of them):

    contact(P) = V_i(n), sphere i's own visibility function (contact.py): what its neighbours
        within CONTACT_RADII r_i block, seen in object space, so also inside a pixel; computed
        only when some sphere may be drawn below CONTACT_PX_HI px (1 otherwise)
    near(P) = 1/S sum_i T_i, T_i ray i's transmittance through shell 0
        NEAR_STEPS points along the ray in (0, R_0] are looked up at level 0. A looked-up
        sphere is tested against the whole ray segment analytically (its centre and radius
        are in the G-buffer), so a sphere between P and the sample point blocks the ray, and
        P's own sphere never does. A sphere the look-ups cannot resolve (drawn below
        UNRESOLVED_PX px radius, one of many inside its pixel; or with a diameter below
        UNRESOLVED_STEPS x the step R_0 / NEAR_STEPS between the ray's points, which then skip
        the spheres between them) stands for a rough layer of such spheres, and the ray point
        is inside that layer when it lies behind the sphere's front by less than
        UNRESOLVED_LAYER diameters (without it a ray into the ground of a LIDaR tile, or along
        a vortex sheet of tracers, passes between the few spheres the look-ups find). Each
        point inside a layer dims the ray by exp(-LAYER_GAIN L / diameter), L the stretch of
        ray it stands for (the step, the first point's distance from P): the layer has
        an optical depth of LAYER_GAIN per diameter of path, so what it blocks does not grow
        with the number of points looked up. near'
        leaves out the spheres whose near side lies within the contact reach of P. A
        looked-up face blocks when the ray point lies behind it, by less than
        SURFACE_THICKNESS * D. T_i is 0 for a blocked ray; with the occupancy grid, an
        unblocked one is also dimmed by exp(-NEAR_GRID_GAIN c L / h) over the stretch L it runs
        behind looked-up spheres (hidden from the G-buffer; c at the stretch's middle, one
        look-up): the inside of a tree's crown whose back opens onto the sky is matter.
    far(P) = 1/S' sum_i' prod_{l >= 1} prod_k (1 - sum_q b_q cov_q [z_q < z_s < z_q + depth_q])
    depth_q = max(thick_q, thickness * (R_l - R_{l-1})): the spheres' diameter, or, for what the
              shell sees as a clump of spheres, ``thickness`` times the shell's width (a depth in
              scene units, so the picture does not change with the resolution)
        FAR_STEPS points per shell on level l, each tested against the 4 nearest texels q
        (bilinear weights b_q); an occluder lies between its front depth z_q and z_q +
        depth_q, so a thin sheet in front of a surface does not shadow it (no halos), and coverage makes holes between
        points occlude less. Each texel holds only the front layer of its footprint, and a
        texel whose depth is that of P's own sphere under the lookup is skipped (a convex
        sphere never blocks its own outward rays; the deep far-shell thickness would).
        With the occupancy grid (setting ``occupancy``; core/occupancy.py: the points' cross-
        section per voxel, c, built once per point set) the depth buffer no longer decides
        alone what lies behind a front: a ray point s occludes by a texel fully within the
        texel's sphere diameter and where the ray went through the texel's whole front layer
        since its previous point s - (R_l - R_{l-1}) / FAR_STEPS w (it crossed the surface seen
        there: a sheet blocks what passes through it), and between that and z_q + depth_q by
        1 - exp(-GRID_GAIN c(s_mid) |segment| / h), GRID_GAIN x the grid's optical depth of the
        ray's last segment (s_mid half way back; a gain tuned across the study's scenes): a
        sheet's far side is empty space, a clump's inside is not.
    AO(P) = clamp(vis ^ strength, 0, 1),
    vis = w near * far + (1 - w) min(contact, near' * far),  w = smoothstep(CONTACT_PX_LO,
        CONTACT_PX_HI, sphere radius in pixels), near' = near without the spheres within the
        contact reach: on resolved spheres the screen-space shell sees the neighbours; below a
        pixel the contact term stands in for them, and it nests with the far shells (the rays it
        blocks, into the surface the sphere sits on, are mostly those the far shells block).

Each ray is followed as one ray through all shells: far(P) is the mean over the rays the
near shell lets through (beyond the contact reach; weighed by T_i), so near x far is the share of rays free
through every shell and a ray the near shell stops (into the surface P sits on) is not counted
again far. Strength 1 is
the physical estimate; strength k is visibility through k copies of the occluders.
Points of a ray off the image or behind the near plane are unknown and count as free (the
screen-space limit: an occluder nobody sees cannot be counted). With ``split`` the far group
is evaluated on the level-1 grid and upsampled across depth edges (and, on resolved spheres,
normal edges: far(P) depends on P's hemisphere).
"""

from __future__ import annotations

from dataclasses import field, make_dataclass, replace

import numpy as np

from .contract import (
    BACKGROUND_Z,
    BLUR_GAP_PX,
    BLUR_POWER_MAX,
    BLUR_POWER_MIN,
    BLUR_SOFT_PX,
    BLUR_SPHERE_PX,
    CONTACT_PX_HI,
    CONTACT_PX_LO,
    CONTACT_RADII,
    DEPTH_START,
    FAR_STEPS,
    GOLDEN,
    GRID_GAIN,
    GTAO_FADE,
    GTAO_STEPS,
    JITTER,
    LAYER_GAIN,
    LAYER_TEXELS,
    NEAR_GRID_GAIN,
    NEAR_STEPS,
    OWN_SPHERE,
    PASS_BACKGROUND_DEPTH,
    PATTERN,
    PATTERN_CELLS,
    PATTERN_SIDE,
    SURFACE_THICKNESS,
    UNRESOLVED_LAYER,
    UNRESOLVED_PX,
    UNRESOLVED_STEPS,
    UPSAMPLE_FLOOR,
    UPSAMPLE_GAP_PX,
    UPSAMPLE_NORMAL_POWER,
)
from .settings import twin_fields

F32 = np.float32
REACH_UNIT = 1.0 / 100.0  # u = radius_scale * D * REACH_UNIT
DEPTH_BIAS = 2.0e-4  # in units of the scene diameter D
BLUR_TOLERANCE = 0.01  # in units of D


# what the AO stages read besides the settings (core/settings.py, those marked ``twin``)
VIEW_FIELDS = [
    ("z_lo", float, field(default=0.0)),  # front of the scene's bounding sphere, view depth
    ("diameter", float, field(default=1.0)),  # D: the bounding sphere's diameter
    ("ppu_coeff", float, field(default=1.0)),  # (H/2) * P[1][1]
    ("ortho", bool, field(default=False)),
    ("proj", np.ndarray, field(default_factory=lambda: np.eye(4))),  # view -> clip
    ("near", float, field(default=1e-3)),
    ("seed", int, field(default=7)),  # SSAO's kernel
    # PointAO's occupancy grid (core/occupancy.py): (grid (nz, ny, nx), view -> voxel 4x4, 1 / voxel
    # side), or None
    ("occupancy", object, field(default=None)),
]


class AOParams(make_dataclass("_AOFields", twin_fields() + VIEW_FIELDS)):
    """Everything the AO stages read besides the G-buffer: the settings marked ``twin`` in
    core/settings.py (levels, samples, r0, radius_scale, strength, thickness, depth_scaling,
    ssao_radius as a fraction of D, ssao_strength) with their defaults, and VIEW_FIELDS."""

    @property
    def reach_unit(self) -> float:
        """u in scene units."""
        return float(self.radius_scale * self.diameter * REACH_UNIT)

    @property
    def ao_distance(self) -> float:
        """The Cycles AO distance the settings correspond to (scene units; with depth
        scaling, at the front of the scene)."""
        return shell_radius(self.levels - 1, self.r0, self.reach_unit, 0.0, 0.0)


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
def pattern_cell(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Cell 0..15 of a pixel in the 4 x 4 interleaved tile (the blur averages one tile)."""
    return np.asarray(PATTERN)[(np.asarray(y) % PATTERN_SIDE) * PATTERN_SIDE + (np.asarray(x) % PATTERN_SIDE)]


def rotation_angle(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per-pixel rotation of the SSAO kernel: one of 16 angles by the pixel's tile cell."""
    return ((pattern_cell(x, y).astype(F32) + F32(0.5)) * F32(2 * np.pi / PATTERN_CELLS)).astype(F32)


def ray_direction(i: int, cell: np.ndarray, samples: int):
    """Ray i of a pixel in tile cell ``cell``: member i * 16 + cell of a cosine-distributed
    Fibonacci set of 16 S directions (local frame, z = the normal), and its step jitter."""
    m = F32(i * PATTERN_CELLS) + cell.astype(F32)
    u = (m + F32(0.5)) / F32(PATTERN_CELLS * samples)
    cos_t = np.sqrt(np.maximum(F32(1) - u, F32(0)))
    sin_t = np.sqrt(u)
    phi = F32(2 * np.pi) * np.modf(m * F32(GOLDEN))[0]
    jitter = np.modf(F32(0.5) + m * F32(JITTER))[0]
    local = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1).astype(F32)
    return local, jitter.astype(F32)


def tangent_frame(n: np.ndarray):
    """Two unit vectors completing the unit normal n to an orthonormal frame, without a
    division by zero anywhere (Duff et al. 2017)."""
    s = np.where(n[..., 2] >= 0, F32(1), F32(-1))
    a = F32(-1) / (s + n[..., 2])
    b = n[..., 0] * n[..., 1] * a
    t = np.stack([1 + s * n[..., 0] ** 2 * a, s * b, -s * n[..., 0]], axis=-1)
    bt = np.stack([b, s + n[..., 1] ** 2 * a, -n[..., 1]], axis=-1)
    return t.astype(F32), bt.astype(F32)


def ssao_kernel(samples: int, seed: int = 11) -> np.ndarray:
    """Crytek SSAO sample offsets inside the unit sphere, (samples, 3) float32."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(samples, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    scale = 0.1 + 0.9 * ((np.arange(samples) + 0.5) / samples) ** 2
    return (d * scale[:, None]).astype(F32)


def level_sizes(width: int, height: int, levels: int) -> list[tuple[int, int]]:
    sizes = [(int(width), int(height))]
    for _ in range(1, levels):
        w, h = sizes[-1]
        sizes.append((max(1, (w + 1) // 2), max(1, (h + 1) // 2)))
    return sizes


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0, 1)
    return t * t * (3 - 2 * t)


def shell_radius(level: int, r0: float, unit, d, depth_scaling: float):
    """Outer radius R_l of distance shell ``level`` in scene units: paper section 4,
    u (j^2 + j r0) / (1 - c d) with j = level + 1 (j = 0 would give radius 0), d the depth of
    P over the scene's depth slab in [0, 1] and c < 1 (see module doc)."""
    j = level + 1
    if isinstance(d, np.ndarray):
        return (F32(unit) * F32(j * j + j * r0) / (F32(1) - F32(depth_scaling) * d)).astype(F32)
    return float(unit) * (j * j + j * r0) / (1.0 - depth_scaling * float(d))


def pixels_per_unit(z: np.ndarray, p: AOParams) -> np.ndarray:
    """Pixels per scene unit at view depth z."""
    if p.ortho:
        return np.full_like(z, F32(p.ppu_coeff))
    return (F32(p.ppu_coeff) / np.maximum(z, F32(1e-20))).astype(F32)


def view_position(pcx, pcy, z, p: AOParams, size):
    """View-space position of the surface at pixel centre (pcx, pcy) (level-0 pixels) and
    view depth z."""
    w, h = size
    pm = np.asarray(p.proj, np.float64).astype(F32)
    ndc_x = pcx / F32(w) * 2 - 1
    ndc_y = pcy / F32(h) * 2 - 1
    if p.ortho:
        vx = (ndc_x - pm[0, 3]) / pm[0, 0]
        vy = (ndc_y - pm[1, 3]) / pm[1, 1]
    else:
        vx = z * (ndc_x + pm[0, 2]) / pm[0, 0]
        vy = z * (ndc_y + pm[1, 2]) / pm[1, 1]
    return np.stack([vx, vy, -z], axis=-1).astype(F32)


def project(s, p: AOParams, size):
    """Pixel coordinates (level 0) of view-space points, and whether they are on the image
    and in front of the near plane."""
    w, h = size
    pm = np.asarray(p.proj, np.float64).astype(F32)
    cx = pm[0, 0] * s[..., 0] + pm[0, 1] * s[..., 1] + pm[0, 2] * s[..., 2] + pm[0, 3]
    cy = pm[1, 0] * s[..., 0] + pm[1, 1] * s[..., 1] + pm[1, 2] * s[..., 2] + pm[1, 3]
    cw = pm[3, 0] * s[..., 0] + pm[3, 1] * s[..., 1] + pm[3, 2] * s[..., 2] + pm[3, 3]
    front = (cw > 0) & (-s[..., 2] > F32(p.near))
    cw = np.where(front, cw, F32(1))
    spx = (cx / cw * F32(0.5) + F32(0.5)) * F32(w)
    spy = (cy / cw * F32(0.5) + F32(0.5)) * F32(h)
    ok = front & (spx >= 0) & (spx < w) & (spy >= 0) & (spy < h)
    return np.where(ok, spx, 0).astype(F32), np.where(ok, spy, 0).astype(F32), ok


# ---------------------------------------------------------------- pyramid
def effective_thickness(thick: np.ndarray, diameter: float) -> np.ndarray:
    """Thickness a level-0 texel contributes to the pyramid: a face counts as solid."""
    return np.where(thick < 0, F32(SURFACE_THICKNESS * diameter), thick).astype(F32)


def downsample(geo: np.ndarray, p: AOParams, width: int) -> np.ndarray:
    """One pyramid step: binomial [1 3 3 1] filter, stride 2, over the front layer of the
    footprint only: the covered taps within the nearest covered tap's thickness (a face:
    solid), and at least LAYER_TEXELS source texels, behind it (a rough surface of small
    spheres keeps its coverage at every resolution). What lies further back is hidden at this
    level, so a sheet in front of a wall takes neither the wall's depth nor its solid thickness
    (no halo on the wall), while a floor at a grazing angle keeps its whole footprint (an
    unbiased, planar depth). The
    coverage counts hidden taps too, up to the depth the far shells test this level's
    occluders over (thickness x its shell width): what lies just behind the front layer is no
    hole, it still blocks light (counting it as one made coarse levels see through clumps of
    small spheres, brighter the lower the resolution), while a wall far behind a sparse sheet
    stays out. Output (z, coverage, front layer's
    thickness, 0). From level 0 (5 channels) the
    thickness is channel 4 with faces made solid; from coarser levels it is channel 2.
    ``width`` is the level-0 image width (texel sizes are measured in level-0 pixels). Twin of
    pyramid_frag.glsl."""
    h, w = geo.shape[:2]
    nh, nw = max(1, (h + 1) // 2), max(1, (w + 1) // 2)
    taps = np.array([1, 3, 3, 1], dtype=F32)
    th_all = effective_thickness(geo[..., 4], p.diameter) if geo.shape[-1] >= 5 else geo[..., 2]
    iy, ix = np.arange(nh), np.arange(nw)

    def tap(k):
        sy, sx = 2 * iy - 1 + (k >> 2), 2 * ix - 1 + (k & 3)
        ok = ((sy >= 0) & (sy < h))[:, None] & ((sx >= 0) & (sx < w))[None, :]
        yy, xx = np.clip(sy, 0, h - 1)[:, None], np.clip(sx, 0, w - 1)[None, :]
        g = geo[yy, xx]
        return ok, g, th_all[yy, xx], taps[k & 3] * taps[k >> 2]

    texel = F32(width) / F32(w)  # a source texel, in level-0 pixels
    l_out = int(np.round(np.log2(texel))) + 1  # the level this step makes
    shell = F32(p.thickness) * F32(
        shell_radius(l_out, p.r0, p.reach_unit, 0.0, 0.0) - shell_radius(l_out - 1, p.r0, p.reach_unit, 0.0, 0.0)
    )
    zmin = np.full((nh, nw), F32(DEPTH_START))
    tol = np.zeros((nh, nw), F32)
    for k in range(16):
        ok, g, th, _ = tap(k)
        nearer = ok & (g[..., 1] > 0) & (g[..., 0] < zmin)
        zmin = np.where(nearer, g[..., 0], zmin)
        layer = np.maximum(th, F32(LAYER_TEXELS) * texel / pixels_per_unit(g[..., 0], p))
        tol = np.where(nearer, layer, tol).astype(F32)
    wsum = np.zeros((nh, nw), F32)
    csum = np.zeros((nh, nw), F32)
    call = np.zeros((nh, nw), F32)
    zsum = np.zeros((nh, nw), F32)
    tsum = np.zeros((nh, nw), F32)
    for k in range(16):
        ok, g, th, wt = tap(k)
        hidden = np.maximum(tol, shell)
        call += np.where(ok & (g[..., 1] > 0) & (g[..., 0] <= zmin + hidden), g[..., 1] * wt, F32(0)).astype(F32)
        cc = np.where(ok & (g[..., 1] > 0) & (g[..., 0] <= zmin + tol), g[..., 1] * wt, F32(0)).astype(F32)
        wsum += np.where(ok, wt, F32(0))
        csum += cc
        zsum += cc * g[..., 0]
        tsum += cc * th
    out = np.zeros((nh, nw, 4), F32)
    has = csum > 0
    out[..., 0] = np.where(has, zsum / np.where(has, csum, 1), 0)
    out[..., 1] = np.where(has, call / wsum, 0)
    out[..., 2] = np.where(has, tsum / np.where(has, csum, 1), 0)
    return out


def build_pyramid(geo0: np.ndarray, levels: int, p: AOParams | None = None) -> list[np.ndarray]:
    p = p or AOParams()
    pyr = [np.asarray(geo0, dtype=F32)]
    for _ in range(1, levels):
        pyr.append(downsample(pyr[-1], p, geo0.shape[1]))
    return pyr


# ---------------------------------------------------------------- AO stages
def _depth_slab_d(z, p: AOParams):
    return np.clip((z - F32(p.z_lo)) * F32(1.0 / p.diameter), 0, 1).astype(F32)


def _texel(g, spx, spy, size):
    """The texel of pyramid level ``g`` under level-0 pixel coordinates (nearest)."""
    w, h = size
    lh, lw = g.shape[:2]
    qx = np.clip((spx * F32(lw / w)).astype(np.int64), 0, lw - 1)
    qy = np.clip((spy * F32(lh / h)).astype(np.int64), 0, lh - 1)
    return g[qy, qx], qx, qy


def _ray(i, pos, nrm, frame, cell, samples):
    loc, jitter = ray_direction(i, cell, samples)
    t, bt = frame
    wdir = t * loc[..., 0:1] + bt * loc[..., 1:2] + nrm * loc[..., 2:3]
    return wdir.astype(F32), jitter


def near_rays(geo0, pos, nrm, th_own, cell, r_near, p: AOParams):
    """For each of P's rays, its transmittance through the first shell (0, R_0], read from
    level 0 (module doc): 0 where a look-up blocks it, else exp(-NEAR_GRID_GAIN c L / h) over
    the stretch L it runs behind looked-up spheres unblocked (c: the occupancy grid at the
    stretch's middle; 1 without the grid). Yields (over all spheres, counting only what lies
    beyond the contact reach) per ray. Twin of near_ray in pointao_frag.glsl."""
    h, w = geo0.shape[:2]
    size = (w, h)
    frame = tangent_frame(nrm)
    c_own = pos - F32(0.5) * th_own[..., None] * nrm
    own_lim = (F32(OWN_SPHERE * 0.5) * th_own) ** 2
    reach = F32(CONTACT_RADII * 0.5) * np.maximum(th_own, F32(0))  # the contact term's part
    bias = F32(DEPTH_BIAS * p.diameter)
    solid = F32(SURFACE_THICKNESS * p.diameter)
    step_diameter = F32(UNRESOLVED_STEPS) * F32(1.0 / NEAR_STEPS) * r_near  # smaller: skipped between points
    step = F32(1.0 / NEAR_STEPS) * r_near
    for i in range(p.samples):
        wdir, jitter = _ray(i, pos, nrm, frame, cell, p.samples)
        blocked = np.zeros(pos.shape[:-1], bool)
        blocked_far = np.zeros(pos.shape[:-1], bool)
        behind = np.zeros(pos.shape[:-1], F32)  # length of the ray behind unblocking fronts
        t_behind = np.zeros(pos.shape[:-1], F32)  # ... and its first moment
        tau_layer = np.zeros(pos.shape[:-1], F32)  # optical depth of the unresolved layers it ran through
        tau_layer_far = np.zeros(pos.shape[:-1], F32)  # ... of those beyond the contact reach
        z_prev = -pos[..., 2]  # depth of the ray's previous point
        for k in range(NEAR_STEPS):
            t = (F32(k) + jitter) * F32(1.0 / NEAR_STEPS) * r_near
            seg = np.minimum(t, step)
            s = pos + t[..., None] * wdir
            spx, spy, ok = project(s, p, size)
            q, qx, qy = _texel(geo0, spx, spy, size)
            zq, thq = q[..., 0], q[..., 4]
            nq = oct_decode(q[..., 2:4])
            rq = F32(0.5) * thq
            qpos = view_position(qx.astype(F32) + F32(0.5), qy.astype(F32) + F32(0.5), zq, p, size)
            centre = qpos - rq[..., None] * nq
            own = (th_own > 0) & (np.sum((centre - c_own) ** 2, axis=-1) < own_lim)
            o = pos - centre
            beyond = np.sqrt(np.sum(o * o, axis=-1)) - rq >= reach
            b = np.sum(o * wdir, axis=-1)
            c = np.sum(o * o, axis=-1) - rq * rq
            disc = b * b - c
            sq = np.sqrt(np.maximum(disc, F32(0)))
            crossed = (disc > 0) & (sq - b > 0) & (-b - sq < r_near)  # the segment meets the sphere
            # a sphere the pixel does not resolve stands for a rough layer of them
            dz = -s[..., 2] - zq
            unresolved = (rq * pixels_per_unit(zq, p) < F32(UNRESOLVED_PX)) | (thq < step_diameter)
            back = F32(UNRESOLVED_LAYER) * thq
            # ... which the ray crossed when it went through its back since its previous point
            # (depth z_prev), in front of it; inside it, a ray is dimmed by an optical depth of
            # LAYER_GAIN per diameter of its path
            hit = crossed | (unresolved & (dz >= back) & (z_prev - zq < back))
            layer = unresolved & ~hit & (dz > bias) & (dz < back)
            z_prev = -s[..., 2]
            sphere = (thq > 0) & ~own & hit
            below = -np.sum((s - qpos) * nq, axis=-1)  # faces are turned towards the eye
            face = (thq < 0) & (below > bias) & (below < solid)
            # the GPU stops a ray at its first blocked look-up beyond the reach
            live = ok & (q[..., 1] > 0) & ~blocked_far
            blocked |= live & (sphere | face)
            blocked_far |= live & ((sphere & beyond) | face)
            dimmed = live & (thq > 0) & ~own & layer
            dt = F32(LAYER_GAIN) * seg / np.where(dimmed, thq, F32(1))
            tau_layer = np.where(dimmed, tau_layer + dt, tau_layer).astype(F32)
            tau_layer_far = np.where(dimmed & beyond, tau_layer_far + dt, tau_layer_far).astype(F32)
            hidden = live & (thq > 0) & ~own & ~hit & ~layer & (dz > bias) & (t > reach)
            behind = np.where(hidden, behind + seg, behind).astype(F32)
            t_behind = np.where(hidden, t_behind + seg * (t - F32(0.5) * seg), t_behind).astype(F32)
        tr = np.ones(pos.shape[:-1], F32)
        if p.occupancy is not None:
            gone = (behind > 0) & ~blocked_far
            mid = (pos + (t_behind / np.where(gone, behind, F32(1)))[..., None] * wdir).astype(F32)
            tau = F32(NEAR_GRID_GAIN) * matter_at(mid, p) * behind * F32(p.occupancy[2])
            tr = np.where(gone, np.exp(-tau.astype(F32)), F32(1)).astype(F32)
        yield (
            np.where(blocked, F32(0), tr * np.exp(-tau_layer)).astype(F32),
            np.where(blocked_far, F32(0), tr * np.exp(-tau_layer_far)).astype(F32),
        )


def near_visibility(geo0, pos, nrm, th_own, cell, r_near, p: AOParams):
    """near(P): the mean transmittance of P's rays through the first shell (0, R_0]
    (near_rays); (all spheres, only spheres beyond the contact reach).
    Twin of near_visibility in pointao_frag.glsl."""
    free = np.zeros(pos.shape[:-1], F32)
    free_far = np.zeros(pos.shape[:-1], F32)
    for through, through_far in near_rays(geo0, pos, nrm, th_own, cell, r_near, p):
        free += through
        free_far += through_far
    return (free / F32(p.samples)).astype(F32), (free_far / F32(p.samples)).astype(F32)


def screen_weight(pos, th_own, p: AOParams):
    """Weight of the screen-space near shell against the contact term (module doc); twin of
    screen_weight in pointao_frag.glsl."""
    rho = F32(0.5) * np.maximum(th_own, F32(0)) * pixels_per_unit(-pos[..., 2], p)
    return smoothstep(F32(CONTACT_PX_LO), F32(CONTACT_PX_HI), rho).astype(F32)


def coarse_occlusion(g, spx, spy, zs, bias, p: AOParams, size, c_own, r_own, clump, tau=None, zprev=None):
    """Occlusion of ray points (depth zs) by coarse level ``g``, filtered bilinearly: each of
    the 4 nearest texels tests the point against its own front layer (depth to depth +
    thickness * its sphere diameter) and weighs in with its coverage, so the result is smooth
    across texels without blending a sheet's depth with the wall behind it. The point must
    lie behind a texel by more than the texel disagrees with the interpolated depth: exact on
    a sloped plane, and at a depth edge the wall behind a sheet does not claim the space in
    front of it. Texels on P's own sphere are skipped.

    With the occupancy grid (``tau``: the optical depth of the ray's last segment in the grid,
    ``zprev``: the depth of the ray's previous point; core/occupancy.py) a texel occludes
    fully within its spheres' diameter and where the ray went through its whole front layer
    since the previous point (it crossed the surface seen there, sheet or clump; a ray grazing
    a rough surface does not go through a whole layer), and further behind, up to the clump
    depth, by 1 - exp(-tau): a sheet's far side is empty space, a clump's inside is not.
    Without it, fully anywhere between the front and the clump depth.
    Twin of coarse_occlusion in pointao_frag.glsl."""
    w, h = size
    lh, lw = g.shape[:2]
    cx = spx * F32(lw / w) - F32(0.5)
    cy = spy * F32(lh / h) - F32(0.5)
    bx, by = np.floor(cx), np.floor(cy)
    fx, fy = cx - bx, cy - by
    tex_x, tex_y = F32(w) / F32(lw), F32(h) / F32(lh)  # a texel in level-0 pixels
    taps = []
    wsum = np.zeros(spx.shape, F32)
    zsum = np.zeros(spx.shape, F32)
    for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        qx = np.clip(bx.astype(np.int64) + dx, 0, lw - 1)
        qy = np.clip(by.astype(np.int64) + dy, 0, lh - 1)
        t = g[qy, qx]
        wb = (fx if dx else 1 - fx) * (fy if dy else 1 - fy)
        taps.append((qx, qy, t, wb))
        wsum += wb * t[..., 1]
        zsum += wb * t[..., 1] * t[..., 0]
    z_lerp = np.where(wsum > 0, zsum / np.where(wsum > 0, wsum, 1), 0).astype(F32)
    occ = np.zeros(spx.shape, F32)
    for qx, qy, t, wb in taps:
        foot = tex_y / pixels_per_unit(t[..., 0], p)
        z = t[..., 0] + np.abs(t[..., 0] - z_lerp)
        xq = view_position((qx.astype(F32) + F32(0.5)) * tex_x, (qy.astype(F32) + F32(0.5)) * tex_y, t[..., 0], p, size)
        lim = r_own + foot
        own = (r_own > 0) & (np.sum((xq - c_own) ** 2, axis=-1) < lim * lim)
        deep = t[..., 0] + np.maximum(t[..., 2], clump)  # the spheres' diameter, or the clump depth
        live = (t[..., 1] > 0) & ~own
        behind = zs > z + bias
        if tau is None:
            hit = (live & behind & (zs < deep)).astype(F32)
        else:
            zlo, zhi = np.minimum(zprev, zs), np.maximum(zprev, zs)
            crossed = (zlo < z) & (zhi > z + np.maximum(F32(bias), t[..., 2])) & (zhi < deep)
            solid = crossed | (behind & (zs < t[..., 0] + t[..., 2]))
            inside = np.where(zs < deep, F32(1) - np.exp(-tau), F32(0))
            hit = np.where(live & (behind | crossed), np.where(solid, F32(1), inside), F32(0)).astype(F32)
        occ += (wb * t[..., 1] * hit).astype(F32)
    return occ.astype(F32)


def matter_at(s, p: AOParams):
    """The occupancy grid at view-space points s (..., 3) (twin of matter_at in
    pointao_frag.glsl: the view -> voxel matrix in float32, then occupancy_at)."""
    from .occupancy import occupancy_at

    grid, m, _ = p.occupancy
    m = np.asarray(m, np.float64).astype(F32)
    v = (s[..., 0:1] * m[:3, 0] + s[..., 1:2] * m[:3, 1] + s[..., 2:3] * m[:3, 2] + m[:3, 3]).astype(F32)
    return occupancy_at(grid, v)


def shell_visibility(pyramid, pos, nrm, th_own, cell, radii, p: AOParams):
    """Every shell along each of P's rays, one walk per ray: (near(P) over all spheres, near(P)
    beyond the contact reach, far(P)), as near_visibility and near_rays define the first two.

    far(P): the mean over P's rays of their transmittance through shells 1..L-1, each read
    from its pyramid level (module doc). ``radii`` are the shell radii R_0..R_{L-1}. With the
    occupancy grid (``p.occupancy``) each ray point also carries its last segment: the
    previous point's depth and the segment's optical depth in the grid (its length x the grid
    value half way back / h; one lookup).

    The mean is over the rays that leave the first shell (near_rays, beyond the contact
    reach), each weighed by its transmittance through it: a ray is one ray through all shells,
    so one that the near shell stops never reaches the far ones (into the surface P sits on, it
    would be counted there again: near x far then counts it twice). near x far is then the
    share of rays free through every shell. Without such rays, 1. Twin of shell_visibility in
    pointao_frag.glsl."""
    h, w = pyramid[0].shape[:2]
    size = (w, h)
    frame = tangent_frame(nrm)
    bias = F32(DEPTH_BIAS * p.diameter)
    r_own = F32(0.5) * np.maximum(th_own, F32(0))
    c_own = pos - r_own[..., None] * nrm
    total = np.zeros(pos.shape[:-1], F32)
    free = np.zeros(pos.shape[:-1], F32)
    count = np.zeros(pos.shape[:-1], F32)  # rays free beyond the contact reach
    near = near_rays(pyramid[0], pos, nrm, th_own, cell, radii[0], p)
    for i in range(p.samples):
        through, through_far = next(near)
        free += through
        wdir, jitter = _ray(i, pos, nrm, frame, cell, p.samples)
        v = np.ones(pos.shape[:-1], F32)
        for lvl in range(1, len(pyramid)):
            r_a, r_b = radii[lvl - 1], radii[lvl]
            for k in range(FAR_STEPS):
                t = r_a + (F32(k) + jitter) * F32(1.0 / FAR_STEPS) * (r_b - r_a)
                s = pos + t[..., None] * wdir
                spx, spy, ok = project(s, p, size)
                clump = F32(p.thickness) * (r_b - r_a)
                tau = zprev = None
                if p.occupancy is not None:
                    seg = (F32(1.0 / FAR_STEPS) * (r_b - r_a)).astype(F32)
                    zprev = -(s - seg[..., None] * wdir)[..., 2]
                    half = (s - (F32(0.5) * seg)[..., None] * wdir).astype(F32)
                    tau = (F32(GRID_GAIN) * matter_at(half, p) * seg * F32(p.occupancy[2])).astype(F32)
                occ = coarse_occlusion(
                    pyramid[lvl], spx, spy, -s[..., 2], bias, p, size, c_own, r_own, clump, tau, zprev
                )
                v = np.where(ok, v * (F32(1) - occ), v).astype(F32)
        total += through_far * v
        count += through_far
    far = np.where(count > 0, total / np.where(count > 0, count, F32(1)), F32(1)).astype(F32)
    n = F32(p.samples)
    return (free / n).astype(F32), (count / n).astype(F32), far


def shell_radii(z, p: AOParams, levels: int):
    d = _depth_slab_d(z, p)
    return [shell_radius(lvl, p.r0, p.reach_unit, d, p.depth_scaling) for lvl in range(levels)]


def _pixels(geo0, xx, yy, p: AOParams):
    """View position, normal and own thickness of level-0 pixels (xx, yy)."""
    h, w = geo0.shape[:2]
    g = geo0[yy, xx]
    pos = view_position(xx.astype(F32) + F32(0.5), yy.astype(F32) + F32(0.5), g[..., 0], p, (w, h))
    return g, pos, oct_decode(g[..., 2:4]), g[..., 4]


def outer_levels(pyramid: list[np.ndarray], p: AOParams) -> np.ndarray:
    """far(P) on the level-1 grid (half resolution), as the split chain does. P of a coarse
    texel is the first covered pixel of its 2 x 2 level-0 block; its rays follow the texel's
    own tile cell. Returns (level-1 h, w, 4): far, P's depth (BACKGROUND_Z where the block is
    empty) and P's normal (octahedral, as in the G-buffer). Twin of the OUTER_LEVELS variant of
    pointao_frag.glsl."""
    geo0 = pyramid[0]
    h, w = geo0.shape[:2]
    h1, w1 = pyramid[1].shape[:2]
    ty, tx = np.mgrid[0:h1, 0:w1]
    px, py = np.zeros_like(tx), np.zeros_like(ty)
    found = np.zeros(tx.shape, bool)
    for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        cx, cy = np.minimum(2 * tx + dx, w - 1), np.minimum(2 * ty + dy, h - 1)
        take = ~found & (geo0[cy, cx, 1] > 0)
        px, py = np.where(take, cx, px), np.where(take, cy, py)
        found |= take
    g, pos, nrm, th = _pixels(geo0, px, py, p)
    far = shell_visibility(pyramid, pos, nrm, th, pattern_cell(tx, ty), shell_radii(g[..., 0], p, len(pyramid)), p)[2]
    out = np.zeros((h1, w1, 4), F32)
    out[..., 0] = np.where(found, far, 1)
    out[..., 1] = np.where(found, g[..., 0], F32(BACKGROUND_Z))
    out[..., 2:4] = np.where(found[..., None], g[..., 2:4], F32(0))
    return out


def upsample_outer(outer: np.ndarray, geo0: np.ndarray, p: AOParams) -> np.ndarray:
    """Joint-bilateral upsampling of the half-resolution far term to full resolution over the
    4 x 4 nearest coarse texels (a tent of two texels' radius): a 4 x 4 block of coarse texels
    holds all 16 ray cells, so the cell pattern averages out (the full-resolution 4 x 4 blur
    sees only 4 of them). Texels beyond the blur's depth tolerance (x2, coarse texels are 2
    pixels) are left out; without any, the closest in depth. On spheres the G-buffer resolves
    (screen_weight) a texel also weighs max(<n_q, n_P>, 0)^UPSAMPLE_NORMAL_POWER: far(P) is
    that of P's hemisphere, and a coarse texel's P may face elsewhere on the same sphere."""
    h, w = geo0.shape[:2]
    h1, w1 = outer.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    cx = (xx.astype(F32) + F32(0.5)) * F32(w1 / w) - F32(0.5)
    cy = (yy.astype(F32) + F32(0.5)) * F32(h1 / h) - F32(0.5)
    bx, by = np.floor(cx), np.floor(cy)
    fx, fy = cx - bx, cy - by
    z0 = geo0[..., 0]
    _, pos, n0, th = _pixels(geo0, xx, yy, p)
    power = (F32(UPSAMPLE_NORMAL_POWER) * screen_weight(pos, th, p)).astype(F32)
    lim = F32(BLUR_TOLERANCE * p.diameter) + F32(UPSAMPLE_GAP_PX) / np.maximum(pixels_per_unit(z0, p), F32(1e-30))
    wsum = np.zeros((h, w), F32)
    vsum = np.zeros((h, w), F32)
    best = np.full((h, w), F32(DEPTH_START))
    best_v = np.ones((h, w), F32)
    for dy in range(-1, 3):
        for dx in range(-1, 3):
            qx = np.clip(bx.astype(np.int64) + dx, 0, w1 - 1)
            qy = np.clip(by.astype(np.int64) + dy, 0, h1 - 1)
            c = outer[qy, qx]
            tx = np.maximum(F32(1) - np.abs(F32(dx) - fx) * F32(0.5), F32(0))
            ty = np.maximum(F32(1) - np.abs(F32(dy) - fy) * F32(0.5), F32(0))
            gap = np.abs(c[..., 1] - z0)
            fg = c[..., 1] < F32(BACKGROUND_Z)
            facing = np.maximum(np.sum(oct_decode(c[..., 2:4]) * n0, axis=-1), F32(1e-6))
            wn = np.power(facing, power).astype(F32)
            wt = np.where(fg & (gap <= lim), (tx * ty + F32(UPSAMPLE_FLOOR)) * wn + F32(UPSAMPLE_FLOOR), 0).astype(F32)
            wsum += wt
            vsum += wt * c[..., 0]
            closer = fg & (gap < best)
            best = np.where(closer, gap, best)
            best_v = np.where(closer, c[..., 0], best_v)
    return np.where(wsum > 0, vsum / np.where(wsum > 0, wsum, 1), best_v).astype(F32)


def pointao(pyramid: list[np.ndarray], p: AOParams, split: bool = False) -> np.ndarray:
    """PointAO on a pyramid; returns AO (H x W) in [0, 1], 1 on background (module doc).

    With ``split`` (and L > 1) the far shells are evaluated at half resolution and upsampled
    (outer_levels, upsample_outer): they read the coarse pyramid levels and vary slowly; the
    near shell keeps full resolution for the crisp contact shadows."""
    geo0 = pyramid[0]
    h, w = geo0.shape[:2]
    if not (p.reach_unit > 0 and p.strength > 0):  # the chain leaves the AO stages out then
        return np.ones((h, w), F32)
    yy, xx = np.mgrid[0:h, 0:w]
    g, pos, nrm, th = _pixels(geo0, xx, yy, p)
    fg = g[..., 1] > 0
    cell = pattern_cell(xx, yy)
    radii = shell_radii(g[..., 0], p, len(pyramid))
    if len(pyramid) > 1 and not split:  # near and far along the same walk of each ray
        full, beyond, far = shell_visibility(pyramid, pos, nrm, th, cell, radii, p)
    else:
        full, beyond = near_visibility(geo0, pos, nrm, th, cell, radii[0], p)
        far = upsample_outer(outer_levels(pyramid, p), geo0, p) if len(pyramid) > 1 else np.ones_like(full)
    vis_c = geo0[..., 5] if geo0.shape[-1] > 5 else np.ones_like(full)
    w = screen_weight(pos, th, p)
    # contact and screen-space shells block mostly the same rays: nested, not independent
    vis = np.minimum(vis_c, beyond * far) * (1 - w) + (full * far) * w
    ao = np.power(np.clip(vis, 0, 1), F32(p.strength))
    return np.where(fg, np.clip(ao, 0, 1), 1).astype(F32)


def blur_power(thick, ppu):
    """Power of the blur's normal weight: BLUR_POWER_MAX on spheres of BLUR_SPHERE_PX pixels
    radius and more and on faces (the crevices between spheres are resolved: keep them),
    BLUR_POWER_MIN on spheres smaller than BLUR_SOFT_PX pixels (the filter only removes noise)."""
    rho = np.where(thick < 0, F32(1e30), F32(0.5) * thick * ppu)
    span = F32(BLUR_POWER_MAX - BLUR_POWER_MIN)
    return (F32(BLUR_POWER_MIN) + span * smoothstep(F32(BLUR_SOFT_PX), F32(BLUR_SPHERE_PX), rho)).astype(F32)


def blur(ao: np.ndarray, geo0: np.ndarray, p: AOParams) -> np.ndarray:
    """Depth- and normal-aware 4x4 filter over the ray tile: neighbours further in depth
    than 0.01 D + 8 pixel footprints, and background, are left out; the others weigh
    max(<n_q, n_P>, 0)^blur_power, so the AO of a crevice does not bleed across it."""
    h, w = ao.shape
    z = geo0[..., 0]
    n = oct_decode(geo0[..., 2:4])
    fg = geo0[..., 1] > 0
    acc = np.zeros((h, w), F32)
    wsum = np.zeros((h, w), F32)
    ppu = pixels_per_unit(z, p)
    lim = F32(BLUR_TOLERANCE * p.diameter) + F32(BLUR_GAP_PX) / np.maximum(ppu, F32(1e-30))
    power = blur_power(geo0[..., 4], ppu)
    for dy in range(-2, 2):
        for dx in range(-2, 2):
            yy = np.arange(h)[:, None] + dy
            xx = np.arange(w)[None, :] + dx
            ok = (yy >= 0) & (yy < h) & (xx >= 0) & (xx < w)
            yc, xc = np.clip(yy, 0, h - 1), np.clip(xx, 0, w - 1)
            yc, xc = np.broadcast_arrays(yc, xc)
            same = ok & fg[yc, xc] & (np.abs(z[yc, xc] - z) <= lim)
            cos_n = np.maximum(np.sum(n[yc, xc] * n, axis=-1), F32(0))
            wt = np.where(same, np.power(cos_n, power), F32(0)).astype(F32)
            acc += wt * ao[yc, xc]
            wsum += wt
    out = np.where(wsum > 0, acc / np.where(wsum > 0, wsum, 1), ao)
    return np.where(fg, out, 1).astype(F32)


def gtao(geo0: np.ndarray, p: AOParams) -> np.ndarray:
    """Ground-truth-based AO (Jimenez et al. 2016), the horizon-based method EEVEE's AO
    builds on: per pixel max(1, S / 4) screen-space slices, turned by the pixel's tile cell;
    on each side of P the highest horizon within the AO distance (faded out over its last
    GTAO_FADE), then the cosine-weighted visible arc between the two horizons integrated in
    closed form against the normal projected into the slice. Twin of gtao_frag.glsl."""
    h, w = geo0.shape[:2]
    size = (w, h)
    yy, xx = np.mgrid[0:h, 0:w]
    g, pos, nrm, _ = _pixels(geo0, xx, yy, p)
    fg = g[..., 1] > 0
    cell = pattern_cell(xx, yy).astype(F32)
    jitter = np.modf(F32(0.5) + cell * F32(GOLDEN))[0].astype(F32)
    radius = shell_radii(g[..., 0], p, p.levels)[-1]
    r_px = radius * pixels_per_unit(g[..., 0], p)
    if p.ortho:
        view = np.broadcast_to(np.array([0, 0, 1], F32), pos.shape)
    else:
        view = safe_normalize(-pos, np.array([0, 0, 1], F32))
    pcx, pcy = xx.astype(F32) + F32(0.5), yy.astype(F32) + F32(0.5)
    slices = max(1, p.samples // 4)
    total = np.zeros((h, w), F32)
    for s in range(slices):
        phi = F32(np.pi) * (F32(s) + (cell + F32(0.5)) / F32(PATTERN_CELLS)) / F32(slices)
        dx, dy = np.cos(phi).astype(F32), np.sin(phi).astype(F32)
        horizon = []
        for side in (1, -1):
            best = np.full((h, w), F32(-1))
            alive = np.ones((h, w), bool)
            for k in range(GTAO_STEPS):
                dist = np.maximum((F32(k) + jitter) / F32(GTAO_STEPS) * r_px, F32(1))
                sx, sy = pcx + F32(side) * dx * dist, pcy + F32(side) * dy * dist
                alive &= (sx >= 0) & (sx < w) & (sy >= 0) & (sy < h)
                qx = np.clip(np.where(alive, sx, 0).astype(np.int64), 0, w - 1)
                qy = np.clip(np.where(alive, sy, 0).astype(np.int64), 0, h - 1)
                q = geo0[qy, qx]
                sp = view_position(qx.astype(F32) + F32(0.5), qy.astype(F32) + F32(0.5), q[..., 0], p, size)
                delta = sp - pos
                length = np.sqrt(np.sum(delta * delta, axis=-1))
                cos_h = np.sum(delta * view, axis=-1) / np.maximum(length, F32(1e-30))
                fade = np.clip((radius - length) / (F32(GTAO_FADE) * radius), 0, 1)
                cos_h = F32(-1) + (cos_h + F32(1)) * fade
                use = alive & (q[..., 1] > 0) & (length > F32(1e-30))
                best = np.where(use, np.maximum(best, cos_h), best).astype(F32)
            horizon.append(best)
        d3 = np.stack([np.broadcast_to(dx, (h, w)), np.broadcast_to(dy, (h, w)), np.zeros((h, w), F32)], -1)
        ortho_dir = d3 - np.sum(d3 * view, axis=-1, keepdims=True) * view
        axis = safe_normalize(np.cross(d3, view), np.array([0, 0, 1], F32))
        proj_n = nrm - axis * np.sum(nrm * axis, axis=-1, keepdims=True)
        proj_len = np.sqrt(np.sum(proj_n * proj_n, axis=-1))
        sign_n = np.where(np.sum(ortho_dir * proj_n, axis=-1) >= 0, F32(1), F32(-1))
        cos_n = np.clip(np.sum(proj_n * view, axis=-1) / np.maximum(proj_len, F32(1e-30)), -1, 1)
        n_ang = sign_n * np.arccos(cos_n)
        h1 = n_ang + np.minimum(np.arccos(np.clip(horizon[0], -1, 1)) - n_ang, F32(np.pi / 2))
        h0 = n_ang + np.maximum(-np.arccos(np.clip(horizon[1], -1, 1)) - n_ang, F32(-np.pi / 2))
        sin_n = np.sin(n_ang)
        arc = (-np.cos(2 * h0 - n_ang) + cos_n + 2 * h0 * sin_n) + (-np.cos(2 * h1 - n_ang) + cos_n + 2 * h1 * sin_n)
        total += (proj_len * F32(0.25) * arc).astype(F32)
    vis = np.clip(total / F32(slices), 0, 1)
    return np.where(fg, np.power(vis, F32(p.strength)), 1).astype(F32)


def ssao(geo0: np.ndarray, proj: np.ndarray, p: AOParams) -> np.ndarray:
    """Crytek SSAO (twin of shaders/ssao_frag.glsl): sample points in a sphere of one
    radius R = ssao_radius * D around P, projected; the share that lies behind the visible
    surface is the occlusion, occluders much further than R in depth count R / gap."""
    h, w = geo0.shape[:2]
    pm = np.asarray(proj, np.float64).astype(F32)
    kernel = ssao_kernel(p.samples)
    yy, xx = np.mgrid[0:h, 0:w]
    z0 = geo0[..., 0]
    fg = geo0[..., 1] > 0
    pos = view_position(xx.astype(F32) + F32(0.5), yy.astype(F32) + F32(0.5), z0, replace(p, proj=proj), (w, h))
    vx, vy, vz = pos[..., 0], pos[..., 1], pos[..., 2]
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


# ---------------------------------------------------------------- anti-aliasing resolve


# filter widths (pixels) the resolve uses: narrower than half a pixel would leave the sub-pixels
# of an even factor out altogether; wider than 3 pixels costs taps and blurs what a figure shows
FILM_MIN_WIDTH, FILM_MAX_WIDTH = 0.5, 3.0


def film_width(filter_size: float) -> float:
    """The resolve's filter width for Blender's Film > Filter Size (pixels): 0 or less is the
    box over each pixel's own sub-pixels (returned as 0), else the size within
    [FILM_MIN_WIDTH, FILM_MAX_WIDTH]."""
    size = float(filter_size)
    return 0.0 if not size > 0.0 else min(max(size, FILM_MIN_WIDTH), FILM_MAX_WIDTH)


def film_weight(x, width: float):
    """Blender's pixel filter at ``x`` pixels from a pixel's centre, unnormalised: Cycles'
    Blackman-Harris window, whose support is (-width, width) for the user's filter width (its
    film.cpp doubles the width for this window); width 0: a box over the pixel itself. The GPU
    gets its values as constants (film_taps, passes.film_prefix)."""
    x = np.asarray(x, np.float64)
    if width <= 0.0:
        return (np.abs(x) < 0.5).astype(np.float64)
    v = 2.0 * np.pi * (x / (2.0 * width) + 0.5)
    bh = 0.35875 - 0.48829 * np.cos(v) + 0.14128 * np.cos(2 * v) - 0.01168 * np.cos(3 * v)
    return np.where(np.abs(x) < width, bh, 0.0)


def film_taps(factor: int, width: float) -> tuple[int, np.ndarray]:
    """(reach, weights) of the pixel filter along one axis, the same for every pixel: the
    weights of the sub-pixels from ``reach`` before a pixel's own ``factor`` to ``reach``
    after them (unnormalised; the GPU's resolve has them as constants, FILM_W)."""
    reach = 0 if width <= 0.0 else max(int(np.ceil(factor * (width - 0.5) - 1e-9)), 0)
    t = np.arange(-reach, factor + reach)
    return reach, film_weight((t + 0.5) / factor - 0.5, width)


def film_matrix(sub_pixels: int, factor: int, width: float) -> np.ndarray:
    """(pixels, sub_pixels): row p holds the normalised weights of the sub-pixels along one axis
    for pixel p; sub-pixels outside the image are left out (the rest renormalised)."""
    centres = (np.arange(sub_pixels) + 0.5) / factor
    pixels = np.arange(sub_pixels // factor) + 0.5
    m = film_weight(centres[None, :] - pixels[:, None], width)
    return m / m.sum(axis=1, keepdims=True)


def downsample_passes(passes: dict, factor: int, filter_size: float = 0.0) -> dict:
    """Passes of a supersampled render brought to the image size (row 0 = bottom; twin of
    resolve_frag.glsl, the GPU's anti-aliasing resolve in two passes): Combined and
    AO are filtered by Blender's pixel filter of ``filter_size`` pixels (film_width: a
    Blackman-Harris window reaching ``filter_size`` pixels from the pixel's centre, separable;
    0 is the mean of each pixel's own factor x factor sub-pixels) (background AO is 1, Combined
    is premultiplied, so silhouettes blend). Depth and Normal are never blended with the
    background nor filtered across pixels: a pixel at least half of whose own sub-pixels are
    covered has the nearest covered sub-pixel's depth and the renormalised mean of the covered
    normals, as the silhouette of Combined's alpha at 0.5; a pixel less than half covered is
    background (1e10, normal 0)."""
    if factor <= 1:
        return passes

    def blocks(arr):  # (h, factor, w, factor, channels...)
        h, w = arr.shape[0] // factor, arr.shape[1] // factor
        return arr[: h * factor, : w * factor].reshape((h, factor, w, factor) + arr.shape[2:])

    width = film_width(filter_size)
    out = {}
    covered = None
    if "Depth" in passes:
        d = blocks(passes["Depth"])
        fg = d < PASS_BACKGROUND_DEPTH
        covered = 2 * fg.sum(axis=(1, 3)) >= factor * factor
        nearest = np.where(fg, d, np.inf).min(axis=(1, 3))
        out["Depth"] = np.where(covered, nearest, PASS_BACKGROUND_DEPTH).astype(np.float32)
    for name, arr in passes.items():
        if name.startswith("_") or name == "Depth":
            continue
        if name == "Normal":
            s = blocks(arr).sum(axis=(1, 3), dtype=np.float64)
            n = np.linalg.norm(s, axis=-1, keepdims=True)
            keep = (n > 1e-12) if covered is None else (n > 1e-12) & covered[..., None]
            out[name] = np.where(keep, s / np.maximum(n, 1e-12), 0.0).astype(np.float32)
        else:
            h, w = arr.shape[0] // factor * factor, arr.shape[1] // factor * factor
            my, mx = film_matrix(h, factor, width), film_matrix(w, factor, width)
            a = np.moveaxis(arr[:h, :w].astype(np.float64), (0, 1), (-2, -1))  # (channels..., h, w)
            out[name] = np.moveaxis(my @ a @ mx.T, (-2, -1), (0, 1)).astype(np.float32)
    return out
