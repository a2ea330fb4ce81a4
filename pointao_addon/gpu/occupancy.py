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


class GridTexture:
    """The grid of one geometry: ``texture`` (R32F, nx x ny x nz), its layout, and what the
    last build cost (``build_ms``: NumPy grid plus upload)."""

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
            flat = np.ascontiguousarray(grid, np.float32).ravel()
            self.texture = gpu.types.GPUTexture(
                self.layout.dims, format="R32F", data=gpu.types.Buffer("FLOAT", flat.size, flat)
            )
            self.key = frame.geometry_key
            self.build_ms = (time.perf_counter() - t0) * 1e3
            self.builds += 1
        return self.texture

    def free(self):
        self.texture = None
        self.key = None
