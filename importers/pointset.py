"""The value every reader returns, and the one error type every reader raises."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


def srgb_to_linear(c) -> np.ndarray:
    """sRGB-encoded values in [0, 1] (clipped) to linear, the space Blender's colour
    attributes hold (IEC 61966-2-1)."""
    c = np.clip(np.asarray(c, np.float64), 0, 1)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


class ReaderError(ValueError):
    """A file could not be read; the message names the file and the problem."""

    def __init__(self, path, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{Path(path).name}: {problem}")


@dataclass
class PointSet:
    positions: np.ndarray  # (N, 3) float64, original coordinates
    radii: np.ndarray | None = None  # (N,) float32
    colors: np.ndarray | None = None  # (N, 4) float32, linear RGBA
    attributes: dict = field(default_factory=dict)  # name -> (N,) or (N, k) arrays
    metadata: dict = field(default_factory=dict)
    frame_count: int = 1
    # load_frame(i) -> PointSet of frame i, read from disk when asked (time series)
    load_frame: object = field(default=None, repr=False)

    def __post_init__(self):
        self.positions = np.asarray(self.positions, np.float64).reshape(-1, 3)
        n = len(self.positions)
        if self.radii is not None:
            self.radii = np.asarray(self.radii, np.float32).reshape(n)
        if self.colors is not None:
            self.colors = np.asarray(self.colors, np.float32).reshape(n, 4)

    @property
    def count(self) -> int:
        return len(self.positions)

    def bounds(self) -> np.ndarray:
        """[[xmin, ymin, zmin], [xmax, ymax, zmax]] over finite points."""
        p = self.positions[np.all(np.isfinite(self.positions), axis=1)]
        if len(p) == 0:
            return np.zeros((2, 3))
        return np.array([p.min(0), p.max(0)])
