"""The viewport's point budget, the NumPy part: how many points of each spatial chunk a
navigating frame draws and how much their spheres grow (gpu.passes.GBufferPass.draw_budget
draws them)."""

from __future__ import annotations

import numpy as np

# The point budget keeps how much of the screen a thinned chunk covers: k of its n spheres grown
# by (n / k)^(1/D) (D its dimension, PointBatch.chunk_shape: 1 a line, 2 a surface, 3 a volume)
# cover as much as all n did. It thins a chunk at most T = BUDGET_MAX_THINNING^min(D - 1, 1)
# times beyond what it needs to cover itself: a surface or a volume 256 times (radii x 16 and
# x 6.3), a line not at all, since its spheres would grow as much across it (thicker cables) as
# they spread along it. A chunk needs BUDGET_COVER sphere diameters^D per extent^D
# (cover_need): more than that (a line of overlapping spheres) it may shed without growing.
BUDGET_MAX_THINNING = 256.0
BUDGET_COVER = 4.0  # random spheres that many diameters^D per extent^D leave about 4 % of a plane open


def cover_need(counts, dims, extents) -> np.ndarray:
    """The spheres of their own size a chunk needs to cover what its ``counts`` points cover
    (``extents``: its box's largest side in mean sphere diameters): all of them, or BUDGET_COVER
    per diameter^D where they cover it more."""
    return np.minimum(np.asarray(counts, np.float64), BUDGET_COVER * np.asarray(extents, np.float64) ** dims)


def budget_growth(counts, kept, dims, extents) -> np.ndarray:
    """How much the point budget grows the radii of a chunk of ``counts`` points drawn with
    ``kept`` of them so that they cover it as cover_need's spheres do; at least 1."""
    dims = np.asarray(dims, np.float64)
    need = cover_need(counts, dims, extents)
    return np.maximum(need / np.maximum(np.asarray(kept, np.float64), 1.0), 1.0) ** (1.0 / dims)


def budget_floor(counts, dims, extents) -> np.ndarray:
    """The fewest points of each chunk the budget may keep (at least 1 of a chunk with
    points): those that budget_growth grows by T^(1/D) (see BUDGET_MAX_THINNING)."""
    dims = np.asarray(dims, np.float64)
    least = cover_need(counts, dims, extents) / BUDGET_MAX_THINNING ** np.clip(dims - 1.0, 0.0, 1.0)
    return np.minimum(np.ceil(np.maximum(least, 1.0)), np.asarray(counts, np.float64)).astype(np.int64)


def budget_counts(counts: np.ndarray, areas: np.ndarray, budget: int, floor=None) -> np.ndarray:
    """How many points of each chunk to draw so that about ``budget`` are drawn in all at an
    even density on screen: min(n, max(floor, ceil(d * area))) per chunk, the density d (points
    per pixel) found by bisection so the sum is the budget; a chunk of infinite area (it reaches
    the eye) is drawn whole. Chunks far away (many points on few pixels) are thinned most, near
    ones least; with no more points than the budget, every chunk whole. ``floor`` (per chunk,
    budget_floor) is kept even when that exceeds the budget."""
    counts = np.asarray(counts, np.int64)
    if counts.sum() <= budget:
        return counts.copy()
    areas = np.asarray(areas, np.float64)
    whole = ~np.isfinite(areas)
    n, a = counts[~whole].astype(np.float64), areas[~whole]
    least = np.zeros_like(n) if floor is None else np.minimum(n, np.asarray(floor, np.float64)[~whole])
    rest = budget - int(counts[whole].sum())

    def kept(d):
        return np.minimum(n, np.maximum(least, np.ceil(d * a)))

    lo, hi = 0.0, float((n / np.maximum(a, 1e-30)).max(initial=0.0))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if kept(mid).sum() > rest:
            hi = mid
        else:
            lo = mid
    out = counts.copy()
    out[~whole] = kept(lo).astype(np.int64)
    return out
