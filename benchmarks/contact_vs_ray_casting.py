"""The object-space contact term (pointao_addon/core/contact.py) against ray casting, on the
point sets of the accuracy study (no bpy, no GPU).

    .venv/bin/python benchmarks/contact_vs_ray_casting.py [--points 150] [--normals 256]

For sample points of each set and a Fibonacci set of normals, the exact value of what the
term stands for: the cosine-weighted share of rays from p = c_i + r_i n that no neighbour
blocks whose near side lies within CONTACT_RADII r_i of p (the union of all of them, by
--rays stratified rays). Compared on the exposed normals (p not buried, the straight ray
along n free of every sphere for 12 radii: what a camera outside the set can see) and on
every unburied normal: the fitted coefficients with the union exponent k_i, and with k_i = 1
(independent occluders, the product alone). Prints RMSE / bias per set.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT.parent))
sys.path.insert(0, str(ROOT / "benchmarks"))

from pointao.pointao_addon.core import contact  # noqa: E402

SETS = ("cluster", "cavity", "argon", "autzen", "vortex")


def point_set(name):
    """Centres and radii of one of the study's scenes, as the study builds them."""
    if name == "autzen":
        from pointao.importers import read
        from pointao.pointao_addon.core import points

        ps = read(ROOT / "tests" / "data" / "laspy" / "autzen_trim.laz")
        idx, _ = points.select(ps)
        pos, radii, *_ = points.point_values(ps, idx, points.Options(), "autzen")
    elif name in ("cavity", "cluster"):
        import accuracy_vs_time

        pos, radii, *_ = accuracy_vs_time.synthetic({"cavity": "cavity on floor", "cluster": "cluster + sphere"}[name])
    else:
        from pointao.pointao_addon.core import demos

        d = demos.make(name, 30_000 if name == "argon" else None)
        pos, radii = d.positions, d.radii
    return np.asarray(pos, np.float64), np.asarray(radii, np.float64)


def cosine_rays(count):
    k = np.arange(count) + 0.5
    cos_t = np.sqrt(1 - k / count)
    sin_t = np.sqrt(1 - cos_t * cos_t)
    phi = np.pi * (1 + 5**0.5) * k
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], -1)


def exact_visibility(pos, rad, i, normals, rays):
    """(visibility, exposed) of sphere i at each normal; visibility NaN where p is buried."""
    c, r = pos[i], rad[i]
    dist = np.linalg.norm(pos - c, axis=1)
    reach = contact.CONTACT_RADII * r
    around = np.flatnonzero((dist < 13 * r + rad) & (dist > 1e-6 * r))
    cj, rj = pos[around], rad[around]
    vis = np.full(len(normals), np.nan)
    out = np.zeros(len(normals), bool)
    for k, n in enumerate(normals):
        o = cj - (c + r * n)  # from p to the centres
        o2 = (o * o).sum(1)
        if np.any(o2 <= rj * rj):
            continue
        b = o @ n
        disc = b * b - o2 + rj * rj
        out[k] = not np.any((disc > 0) & (b + np.sqrt(np.maximum(disc, 0)) > 0) & (b < 12 * r))
        near = np.sqrt(o2) - rj < reach  # the term's neighbours: near side within the reach
        if not near.any():
            vis[k] = 1.0
            continue
        t = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        t /= np.linalg.norm(t)
        w = rays @ np.stack([t, np.cross(n, t), n])
        bb = w @ o[near].T
        hit = (bb > 0) & (bb * bb > o2[near] - rj[near] ** 2)
        vis[k] = 1 - hit.any(1).mean()
    return vis, out


def compare(name, args):
    pos, rad = point_set(name)
    rng = np.random.default_rng(0)
    chosen = rng.choice(len(pos), min(args.points, len(pos)), replace=False)
    normals = contact.fibonacci_sphere(args.normals)
    rays = cosine_rays(args.rays)
    exact = np.zeros((len(chosen), len(normals)))
    seen = np.zeros(exact.shape, bool)
    for a, i in enumerate(chosen):
        exact[a], seen[a] = exact_visibility(pos, rad, i, normals, rays)
    pts = np.column_stack([pos, rad])
    fits = {"with k": contact.coefficients(pts)}
    union_exponent = contact.union_exponent
    contact.union_exponent = lambda union: np.ones(len(union[1]))
    try:
        fits["product"] = contact.coefficients(pts)
    finally:
        contact.union_exponent = union_exponent
    unburied = np.isfinite(exact)
    row = {}
    for label, coef in fits.items():
        v = contact.visibility(coef[chosen][:, None, :], normals[None])
        for where, m in (("exposed", seen), ("unburied", unburied)):
            e = (v - exact)[m]
            row[(label, where)] = (float(np.sqrt(np.mean(e * e))), float(e.mean()))
    return row, int(seen.sum()), len(pos)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=150)
    ap.add_argument("--normals", type=int, default=256)
    ap.add_argument("--rays", type=int, default=1024)
    ap.add_argument("--sets", default=",".join(SETS))
    args = ap.parse_args(argv)
    print(
        "| set | points | exposed normals | exposed: product alone | exposed: with k | unburied: product alone | "
        "unburied: with k |\n|---|---:|---:|---:|---:|---:|---:|"
    )
    for name in args.sets.split(","):
        row, count, n = compare(name, args)
        cells = " | ".join(
            f"{row[(label, where)][0]:.3f} / {row[(label, where)][1]:+.3f}"
            for where in ("exposed", "unburied")
            for label in ("product", "with k")
        )
        print(f"| {name} | {n:,} | {count} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
