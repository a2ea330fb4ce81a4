"""A coarse object-space occupancy grid of the points, for PointAO's far shells (no bpy, no gpu).

A depth buffer cannot tell a thin sheet from a solid clump: behind the front surface it sees
nothing. The far shells therefore let an occluder span ``thickness`` x the shell's width behind
its front, which darkens whatever lies behind a sheet (the vortex demo's seed plane, sheets
behind sheets). The grid holds, per cubic voxel of side h, how much of a ray crossing it is
blocked by the points' spheres:

    c = min(1, sum_i pi r_i^2 / h^2)

the spheres' cross-sections over the voxel's face (a sheet of touching spheres through a voxel
gives about 1, a clump saturates at 1, empty space 0). Each sphere's cross-section is splatted
by its centre with trilinear weights over the 8 nearest voxel centres; the grid is sampled
trilinearly (occupancy_at). The box is that of the points grown by their largest radius and
GRID_PAD voxels, so the border voxels are empty and a lookup outside reads 0; it holds about
GRID_CELLS^3 voxels (a flat LIDaR tile gets finer voxels than a cube), at most GRID_MAX_SIDE
along a side. Faces are not in the grid (they are solid in the far shells anyway).

c / h is the spheres' cross-section per volume, so a ray that runs a length t through matter
of grid value c is blocked with probability 1 - exp(-c t / h) (spheres spread evenly). The far
shells use that for what lies behind an occluder's spheres (reference.coarse_occlusion): a ray
point behind a texel's front occludes by 1 - exp(-GRID_GAIN c t / h), t its last segment, c
the grid half way along it; the gain (contract.GRID_GAIN) is tuned across the study's scenes.

Built once per point set (the renderer keeps it by geometry), only for PointAO with far shells.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from ...importers.pointset import column_bounds
from .contract import GRID_CELLS, GRID_MAX_SIDE, GRID_PAD

F32 = np.float32


@dataclass(frozen=True)
class GridLayout:
    """Where the grid lies: voxel (i, j, k) has its centre at lo + (i + 0.5, j + 0.5, k + 0.5) h
    (world coordinates, float64); dims = (nx, ny, nz)."""

    lo: tuple
    h: float
    dims: tuple

    def view_to_voxel(self, view_local: np.ndarray, origin: np.ndarray) -> np.ndarray:
        """4x4 matrix from view space (of ``view_local``: local-origin world -> view, the
        local origin ``origin``) to continuous voxel coordinates (voxel centres at integers)."""
        to_local = np.linalg.inv(np.asarray(view_local, np.float64))
        m = np.eye(4)
        m[:3, :3] /= self.h
        m[:3, 3] = (np.asarray(origin, np.float64) - np.asarray(self.lo, np.float64)) / self.h - 0.5
        return m @ to_local


def layout(points: np.ndarray, cells: int = GRID_CELLS, max_side: int = GRID_MAX_SIDE) -> GridLayout | None:
    """The grid's box for points (N x 4: world xyz + radius); None without points."""
    pts = np.asarray(points, np.float64)
    if not len(pts):
        return None
    r = float(pts[:, 3].max())
    lo, hi = column_bounds(pts)
    lo, hi = lo - r, hi + r
    ext = np.maximum(hi - lo, 1e-12 * max(1.0, float(np.abs(lo).max()), float(np.max(hi - lo))))
    h = max(float(np.prod(ext)) ** (1 / 3) / (cells - 2 * GRID_PAD), float(np.max(ext)) / (max_side - 2 * GRID_PAD))
    dims = tuple(int(d) for d in np.ceil((hi - lo) / h - 1e-9).astype(np.int64) + 2 * GRID_PAD)
    dims = tuple(max(1 + 2 * GRID_PAD, d) for d in dims)
    return GridLayout(tuple(float(v) for v in lo - GRID_PAD * h), h, dims)


def build(points: np.ndarray, lay: GridLayout) -> np.ndarray:
    """The occupancy grid (nz, ny, nx) float32 of points (N x 4) on ``lay`` (module doc).

    Axis by axis: each point's fraction past its lower voxel and the flat index of its lower
    corner; then the 8 corners as that index plus a constant offset, weighted by
    ((w_x w_y) w_z) area (w = 1 - f or f), summed corner after corner: the same sums, in the
    same order, as splatting the corners of an (N, 3) array (14.6 M points: 13.8 s -> 1.5-2.7
    s, and 5 float64 arrays of N held at once instead of about 11)."""
    pts = np.asarray(points, np.float64)
    nx, ny, nz = lay.dims
    n = len(pts)
    flat = np.zeros(n, np.int64)
    frac, outside = [], []  # per axis: f, and (lower, upper) voxel in range where some is not
    for axis, (dim, stride) in enumerate(((nx, 1), (ny, nx), (nz, nx * ny))):
        g = (pts[:, axis] - lay.lo[axis]) / lay.h - 0.5  # continuous voxel coordinate
        base = np.floor(g)
        g -= base  # f
        frac.append(g)
        base = base.astype(np.int64)
        flat += base * stride
        lo, hi = (int(base.min()), int(base.max())) if n else (0, -1)
        # the box's GRID_PAD border keeps every corner inside: the masks only for a foreign layout
        inside = lo >= 0 and hi + 1 < dim
        outside.append(None if inside else ((base >= 0) & (base < dim), (base + 1 >= 0) & (base + 1 < dim)))
        del base
    area = np.pi * pts[:, 3] ** 2 / (lay.h * lay.h)
    acc = np.zeros(nx * ny * nz, np.float64)
    for corner in range(8):
        o = (corner & 1, corner >> 1 & 1, corner >> 2 & 1)
        w = frac[0] if o[0] else 1 - frac[0]
        w = w * (frac[1] if o[1] else 1 - frac[1])
        w *= frac[2] if o[2] else 1 - frac[2]
        w *= area
        idx = flat + (o[0] + o[1] * nx + o[2] * nx * ny)
        masks = [m[o[a]] for a, m in enumerate(outside) if m is not None]
        if masks:
            ok = np.logical_and.reduce(masks)
            idx, w = idx[ok], w[ok]
        acc += np.bincount(idx, weights=w, minlength=acc.size)
        del w, idx
    return np.minimum(acc, 1.0).astype(F32).reshape(nz, ny, nx)


def occupancy_at(grid: np.ndarray, voxel: np.ndarray) -> np.ndarray:
    """Trilinear lookup of ``grid`` at continuous voxel coordinates (..., 3) (x, y, z), 0
    outside. Twin of occupancy_at in pointao_frag.glsl (8 texel fetches, float32)."""
    nz, ny, nx = grid.shape
    v = np.asarray(voxel, F32)
    base = np.floor(v)
    f = (v - base).astype(F32)
    b = base.astype(np.int64)
    out = np.zeros(v.shape[:-1], F32)
    for corner in range(8):
        o = (corner & 1, corner >> 1 & 1, corner >> 2 & 1)
        ix, iy, iz = b[..., 0] + o[0], b[..., 1] + o[1], b[..., 2] + o[2]
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny) & (iz >= 0) & (iz < nz)
        val = grid[np.clip(iz, 0, nz - 1), np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1)]
        w = np.ones(v.shape[:-1], F32)
        for axis in range(3):
            w = w * (f[..., axis] if o[axis] else F32(1) - f[..., axis])
        out += np.where(inside, w * val, F32(0)).astype(F32)
    return out


_GRIDS: dict = {}


def cached_grid(key, points: np.ndarray) -> tuple[np.ndarray, GridLayout]:
    """(build(points, layout), layout) of a point set, kept for the last 4: the chain's texture
    and the twin's parameters share one build. The points array's identity is part of the key:
    a geometry key alone does not change between the frames of a time series in a final render
    (the same object, new points), and a new frame has a new array, while the viewport's
    redraws of unchanged geometry reuse theirs."""
    k = (key, id(points))
    hit = _GRIDS.get(k)
    if hit is not None and hit[0]() is points:
        return hit[1]
    while len(_GRIDS) >= 4:
        _GRIDS.pop(next(iter(_GRIDS)))
    lay = layout(points)
    value = build(points, lay), lay
    _GRIDS[k] = (weakref.ref(points), value)
    return value
