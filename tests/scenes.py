"""Small FrameInputs for tests, built from plain matrices (no bpy)."""

from __future__ import annotations

import numpy as np

from pointao.pointao_addon.core.frame import FrameInput, look_at, orthographic, perspective


def camera(
    width,
    height,
    eye=(0.0, -6.0, 0.0),
    target=(0.0, 0.0, 0.0),
    ortho=False,
    fov=0.8,
    ortho_height=4.0,
    near=0.1,
    far=100.0,
):
    view = look_at(eye, target)
    aspect = width / height
    proj = orthographic(ortho_height, aspect, near, far) if ortho else perspective(fov, aspect, near, far)
    return dict(width=width, height=height, view=view, proj=proj, near=near, far=far, ortho=ortho)


def frame(points, width=64, height=48, colors=None, **cam):
    pts = np.asarray(points, np.float64).reshape(-1, 4)
    return FrameInput(
        **camera(width, height, **cam),
        points=pts,
        colors=colors if colors is not None else np.tile([0.8, 0.8, 0.8, 1.0], (len(pts), 1)),
    )


def analytic_depth(fr: FrameInput):
    """Ray-cast the frame's spheres in float64: (view depth, coverage, view normal) per pixel,
    row 0 = bottom, the same pixel centres as the GPU."""
    w, h = fr.width, fr.height
    inv = np.linalg.inv(fr.proj)
    ys, xs = np.mgrid[0:h, 0:w]
    ndc = np.stack([(xs + 0.5) / w * 2 - 1, (ys + 0.5) / h * 2 - 1], axis=-1).reshape(-1, 2)
    a = np.column_stack([ndc, -np.ones(len(ndc)), np.ones(len(ndc))]) @ inv.T
    b = np.column_stack([ndc, np.ones(len(ndc)), np.ones(len(ndc))]) @ inv.T
    o = a[:, :3] / a[:, 3:]
    d = b[:, :3] / b[:, 3:] - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    centres = (np.column_stack([fr.points[:, :3], np.ones(len(fr.points))]) @ fr.view.T)[:, :3]
    best = np.full(len(o), np.inf)
    normal = np.zeros((len(o), 3))
    for c, r in zip(centres, fr.points[:, 3], strict=True):
        oc = o - c
        bq = np.sum(oc * d, axis=1)
        cq = np.sum(oc * oc, axis=1) - r * r
        disc = bq * bq - cq
        ok = disc >= 0
        t = -bq - np.sqrt(np.where(ok, disc, 0))
        hit = o + t[:, None] * d
        z = -hit[:, 2]
        ok &= (t > 0) & (z >= fr.near) & (z <= fr.far) & (cq > 0)
        better = ok & (z < best)
        best = np.where(better, z, best)
        normal[better] = (hit[better] - c) / r
    cov = np.isfinite(best)
    return np.where(cov, best, 0).reshape(h, w), cov.reshape(h, w), normal.reshape(h, w, 3)
