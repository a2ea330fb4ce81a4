"""The occupancy grid (core/occupancy.py) as a 3-D texture, for PointAO's far shells.

Kept by the renderer for the frame's geometry: built and uploaded when the geometry changes,
released with the renderer (Renderer.free). Only the PointAO passes that read far shells ask
for it (chain.OccupancyReader), so other methods never build one.
"""

from __future__ import annotations

import time

import gpu
import numpy as np

from ..core import occupancy
from ..core.frame import FrameInput


def packed_grid(grid: np.ndarray) -> np.ndarray:
    """The grid (nz, ny, nx) as the texture matter_at in pointao_frag.glsl reads: (nz + 2,
    ny + 1, nx + 1, 4), texel (k, j, i) holding the 2 x 2 voxels (x, y) to (x + 1, y + 1) of
    layer z = k - 1 with x = i - 1, y = j - 1, and zeros outside the grid. A trilinear lookup is
    then 2 texel fetches (layers z and z + 1) instead of 8 and no bounds test per voxel (3.5M
    argon atoms, 1920 x 1080: the outer levels took 1.4 s, 0.5 s of them without the grid)."""
    nz, ny, nx = grid.shape
    pad = np.zeros((nz + 2, ny + 2, nx + 2), np.float32)
    pad[1:-1, 1:-1, 1:-1] = grid
    out = np.empty((nz + 2, ny + 1, nx + 1, 4), np.float32)
    out[..., 0] = pad[:, :-1, :-1]
    out[..., 1] = pad[:, :-1, 1:]
    out[..., 2] = pad[:, 1:, :-1]
    out[..., 3] = pad[:, 1:, 1:]
    return out


class GridTexture:
    """The grid of one geometry: ``texture`` (packed_grid's RGBA32F, (nx + 1) x (ny + 1) x
    (nz + 2)), its layout, and what the last build cost (``build_ms``: NumPy grid plus upload)."""

    def __init__(self):
        self.key = None
        self.texture = None
        self.layout = None
        self.build_ms = 0.0
        self.builds = 0

    def get(self, frame: FrameInput) -> gpu.types.GPUTexture:
        if self.key != frame.geometry_key or self.texture is None:
            t0 = time.perf_counter()
            grid, self.layout = occupancy.cached_grid(frame.geometry_key, frame.points)
            tex = packed_grid(np.asarray(grid, np.float32))
            flat = tex.ravel()
            self.texture = gpu.types.GPUTexture(
                tex.shape[2::-1], format="RGBA32F", data=gpu.types.Buffer("FLOAT", flat.size, flat)
            )
            self.key = frame.geometry_key
            self.build_ms = (time.perf_counter() - t0) * 1e3
            self.builds += 1
        return self.texture

    def free(self):
        self.texture = None
        self.key = None
