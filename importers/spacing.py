"""Point spacing from nearest neighbours (NumPy only), for the automatic radius.

The radius an import gives points without one is ``RADIUS_PER_SPACING`` times the median
distance from a random sample of points to their nearest other point. Distances are 3-D, so
they follow the data's own dimension: along the ground and the canopy of a LIDaR tile (2.5-D),
along the surface of a scanned model, through the volume of a particle box. (The bounding-box
estimate this replaces divided the box volume among the points, which on a surface counts the
empty height above it as volume and gave radii 3-5x the spacing.) Exact duplicates (distance 0)
are skipped: scans often hold the same point twice.

The search is a uniform grid: every point gets a cell of edge ``h``; a query looks at its own
and the 26 surrounding cells, which hold every point closer than ``h``, so a nearest distance
found below ``h`` is exact. A query that finds nothing closer than ``h`` retries with ``2h``;
one whose cells hold too many points retries with ``h/2`` (unless ``h/2`` already missed).
The first ``h`` comes from the two largest box extents when the box is flat (2.5-D) and from the
volume otherwise."""

from __future__ import annotations

import numpy as np

RADIUS_PER_SPACING = 0.7  # spheres overlap a little: a scanned surface shows no holes
SAMPLE = 2000
MAX_CANDIDATES = 4096  # points examined per query before its cells are made smaller
_CHUNK = 1 << 20
NEIGHBOUR_CELLS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], np.int64)


def expand_runs(start, count, group=1, chunk=4_000_000):
    """Yield (owner, index) arrays that list every index of the runs [start, start + count),
    owner = run // ``group`` (each owner has ``group`` consecutive runs), in chunks of about
    ``chunk`` indices that never split an owner: the candidate arrays of a grid search stay
    bounded."""
    cum = np.cumsum(count.reshape(-1, group).sum(1))
    owners = len(cum)
    first = 0
    while first < owners:
        last = max(first + 1, int(np.searchsorted(cum, (cum[first - 1] if first else 0) + chunk, "right")))
        cnt = count[first * group : last * group]
        total = int(cnt.sum())
        if total:
            owner = np.repeat(np.repeat(np.arange(first, last), group), cnt)
            run_start = np.repeat(np.cumsum(cnt) - cnt, cnt)
            yield owner, np.repeat(start[first * group : last * group], cnt) + (np.arange(total) - run_start)
        first = last


def _cells(points, lo, h):
    """Integer cell coordinates (N, 3) of ``points`` for cells of edge ``h`` from ``lo``,
    computed in chunks (float32 input is not copied to float64 as a whole)."""
    out = np.empty((len(points), 3), np.int64)
    for s in range(0, len(points), _CHUNK):
        part = np.asarray(points[s : s + _CHUNK], np.float64)
        out[s : s + _CHUNK] = np.floor((part - lo) / h)
    return out


def _key(cells, dims):
    return (cells[..., 0] * dims[1] + cells[..., 1]) * dims[2] + cells[..., 2]


def _search(points, finite_lo, ext, queries, q_index, h, may_shrink):
    """Nearest-neighbour squared distance (skipping the query itself and duplicates) and the
    candidate count of each query, searching cells of edge ``h``. Queries that ``may_shrink``
    and have more than MAX_CANDIDATES candidates are only counted (they retry smaller)."""
    dims = np.floor(ext / h).astype(np.int64) + 3
    lo = finite_lo - h  # cell coordinates from 1, so the -1 neighbours stay >= 0
    qcells = _cells(queries, lo, h)
    nkeys = _key(qcells[:, None, :] + NEIGHBOUR_CELLS[None, :, :], dims)  # (m, 27)
    wanted = np.unique(nkeys)
    keys = _key(_cells(points, lo, h), dims)
    near = np.flatnonzero(np.isin(keys, wanted))
    order = np.argsort(keys[near], kind="stable")
    near, skeys = near[order], keys[near][order]
    starts = np.searchsorted(skeys, nkeys, "left").ravel()
    counts = np.searchsorted(skeys, nkeys, "right").ravel() - starts
    per_query = counts.reshape(-1, 27).sum(1)
    skip = may_shrink & (per_query > MAX_CANDIDATES)
    counts = np.where(np.repeat(skip, 27), 0, counts)
    best = np.full(len(queries), np.inf)
    for owner, at in expand_runs(starts, counts, group=len(NEIGHBOUR_CELLS)):
        cand = near[at]
        d2 = (np.asarray(points[cand], np.float64) - queries[owner]) ** 2
        d2 = d2.sum(1)
        d2[(d2 == 0) | (cand == q_index[owner])] = np.inf
        group = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])  # owner is sorted
        best[owner[group]] = np.minimum.reduceat(d2, group)
    return best, per_query


def nearest_distances(points, sample=SAMPLE, seed=0) -> np.ndarray:
    """Distances from up to ``sample`` random finite points to their nearest other point
    (exact duplicates skipped); empty when there are fewer than two distinct points."""
    pts = np.asarray(points)
    finite = np.all(np.isfinite(pts), axis=1)
    idx_finite = None if finite.all() else np.flatnonzero(finite)
    if idx_finite is not None:
        pts = pts[idx_finite]
    n = len(pts)
    if n < 2:
        return np.empty(0)
    lo = np.asarray(pts.min(0), np.float64)
    ext = np.asarray(pts.max(0), np.float64) - lo
    if not np.any(ext > 0):
        return np.empty(0)
    rng = np.random.default_rng(seed)
    q_index = np.sort(rng.choice(n, size=min(sample, n), replace=False))
    queries = np.asarray(pts[q_index], np.float64)
    big = np.sort(ext)[::-1]
    if big[2] < 0.1 * big[1] or big[2] == 0:  # flat: ground-like (2.5-D) or a plane
        h0 = np.sqrt(big[0] * max(big[1], big[0] * 1e-6) / n)
    else:
        h0 = (np.prod(big) / n) ** (1 / 3)
    h0 = max(float(h0), float(big[0]) * 1e-9)
    level = np.zeros(len(queries), np.int64)  # h = h0 * 2**level per query
    floor = np.full(len(queries), -64, np.int64)  # a level that missed: never go below it + 1
    result = np.full(len(queries), np.nan)
    pending = np.ones(len(queries), bool)
    top = int(np.ceil(np.log2(max(np.linalg.norm(ext) / h0, 1.0)))) + 1  # a cell this big holds the box
    for _ in range(200):
        if not pending.any():
            break
        for lv in np.unique(level[pending]):
            sel = np.flatnonzero(pending & (level == lv))
            h = h0 * 2.0**lv
            d2, cand = _search(pts, lo, ext, queries[sel], q_index[sel], h, lv - 1 > floor[sel])
            d = np.sqrt(d2)
            found = d <= h
            crowded = (cand > MAX_CANDIDATES) & (lv - 1 > floor[sel])
            done = found & ~crowded
            result[sel[done]] = d[done]
            pending[sel[done]] = False
            down = sel[crowded]
            level[down] -= 1
            miss = sel[~found & ~crowded]
            if lv >= top:  # the whole box was searched: no other distinct point
                pending[miss] = False
            floor[miss] = lv
            level[miss] += 1
    return result[np.isfinite(result)]


def automatic_radius(points, sample=SAMPLE, seed=0):
    """``RADIUS_PER_SPACING`` x the median nearest-neighbour distance, or None when the
    points have no spacing (fewer than two distinct points)."""
    d = nearest_distances(points, sample, seed)
    if len(d) == 0:
        return None
    return float(RADIUS_PER_SPACING * np.median(d))
