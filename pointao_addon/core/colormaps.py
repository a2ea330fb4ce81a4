"""Colour maps in NumPy (no matplotlib): perceptually ordered maps for continuous values and
a colour-blind-safe categorical map for classes and species. Anchors are the published sRGB
values of each map at evenly spaced positions; between them we interpolate in sRGB and return
linear RGB, which is what Blender's colour attributes hold."""

from __future__ import annotations

import numpy as np

from ...importers.pointset import srgb_to_linear

ANCHORS = {  # sRGB hex at evenly spaced positions 0..1
    "viridis": ["440154", "46327e", "365c8d", "277f8e", "1fa187", "4ac16d", "a0da39", "fde725"],
    "cividis": ["00204d", "233e6c", "4c556c", "6c6e72", "8d8b77", "b1a770", "d7c55d", "ffea46"],
    "magma": ["000004", "1c1044", "4f127b", "812581", "b5367a", "e55964", "fb8761", "fec287", "fcfdbf"],
    "coolwarm": ["3b4cc0", "6282ea", "8db0fe", "b8d0f9", "dddddd", "f5c4ad", "f49a7b", "de604d", "b40426"],
}
CATEGORICAL = ["0072b2", "e69f00", "009e73", "cc79a7", "56b4e9", "d55e00", "f0e442", "999999", "000000"]  # Okabe-Ito
NAMES = tuple(ANCHORS) + ("categorical",)


def _srgb(hexes) -> np.ndarray:
    return np.array([[int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4)] for h in hexes])


def apply(values, name: str = "viridis", vmin=None, vmax=None) -> np.ndarray:
    """Values (N,) -> linear RGBA (N, 4) float32. Non-finite values are grey. For
    'categorical' the values are class labels (any numbers), coloured in order of first value."""
    v = np.asarray(values, np.float64).ravel()
    out = np.empty((len(v), 4), np.float32)
    out[:, 3] = 1.0
    finite = np.isfinite(v)
    if name == "categorical":
        labels, idx = np.unique(np.where(finite, v, np.inf), return_inverse=True)
        table = srgb_to_linear(_srgb(CATEGORICAL))
        out[:, :3] = table[idx % len(table)]
    else:
        if name not in ANCHORS:
            raise ValueError(f"unknown colour map {name!r}; choose one of {', '.join(NAMES)}")
        lo = np.nanmin(v[finite]) if vmin is None and finite.any() else (vmin or 0.0)
        hi = np.nanmax(v[finite]) if vmax is None and finite.any() else (vmax if vmax is not None else 1.0)
        t = np.clip((v - lo) / (hi - lo), 0, 1) if hi > lo else np.full(len(v), 0.5)
        t = np.where(finite, t, 0.5)
        anchors = _srgb(ANCHORS[name])
        x = np.linspace(0, 1, len(anchors))
        srgb = np.column_stack([np.interp(t, x, anchors[:, i]) for i in range(3)])
        out[:, :3] = srgb_to_linear(srgb)
    out[~finite, :3] = 0.2
    return out
