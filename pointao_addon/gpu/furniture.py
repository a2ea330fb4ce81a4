"""Figure furniture drawn into the Combined pass: a scale bar and a colour-map legend.

Both are drawn with Blender's gpu and blf modules after shading, in linear colour (so they
survive the view transform like the picture itself). Only present in the chain when asked for."""

from __future__ import annotations

import math

import blf
import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader
from mathutils import Matrix

from ..core import colormaps


def nice_length(target: float) -> float:
    """The 1-2-5 number closest below ``target`` (scene units)."""
    if not (target > 0 and math.isfinite(target)):
        return 0.0
    e = math.floor(math.log10(target))
    for m in (5, 2, 1):
        if m * 10**e <= target:
            return m * 10**e
    return 10**e


def scale_bar_length(frame) -> tuple[float, float]:
    """(length in scene units, length in pixels) of a bar about a fifth of the image wide,
    measured at the depth of the scene's centre."""
    centre, _ = frame.bounds()
    z = -(frame.view @ np.append(centre, 1.0))[2]
    ppu = frame.pixels_per_unit_coeff() / (1.0 if frame.ortho else max(z, 1e-30))
    length = nice_length(0.2 * frame.width / max(ppu, 1e-30))
    return length, length * ppu


def _label(value: float) -> str:
    return f"{value:.3g}"


def draw(target, frame, config):
    """Draw the furniture the config asks for into ``target`` (the Combined target)."""
    w, h = frame.width, frame.height
    ink = tuple(config.furniture_color) + (1.0,)
    px = max(1, round(h / 270))  # line and text sizes follow the image height
    with target.fb.bind():
        gpu.state.viewport_set(0, 0, w, h)
        gpu.state.blend_set("ALPHA")
        gpu.matrix.push()
        gpu.matrix.push_projection()
        m = Matrix.Identity(4)
        m[0][0], m[1][1], m[0][3], m[1][3] = 2.0 / w, 2.0 / h, -1.0, -1.0
        gpu.matrix.load_identity()
        gpu.matrix.load_projection_matrix(m)
        try:
            flat = gpu.shader.from_builtin("UNIFORM_COLOR")
            font = 0
            blf.size(font, 11 * px)
            blf.color(font, *ink)
            if config.scale_bar:
                length, bar_px = scale_bar_length(frame)
                if bar_px >= 1:
                    x0, y0, t = 12 * px, 12 * px, 3 * px
                    quad = [
                        (x0, y0),
                        (x0 + bar_px, y0),
                        (x0 + bar_px, y0 + t),
                        (x0, y0),
                        (x0 + bar_px, y0 + t),
                        (x0, y0 + t),
                    ]
                    flat.bind()
                    flat.uniform_float("color", ink)
                    batch_for_shader(flat, "TRIS", {"pos": quad}).draw(flat)
                    blf.position(font, x0, y0 + t + 4 * px, 0)
                    blf.draw(font, f"{_label(length)}{config.units}")
            if config.legend:
                name, vmin, vmax, title = config.legend
                steps = 64
                x1, bw, y0, bh = w - 14 * px, 8 * px, 24 * px, min(h * 0.5, 140 * px)
                cols = colormaps.apply(np.linspace(0, 1, steps + 1), name, 0.0, 1.0)
                pos, col = [], []
                for i in range(steps):
                    ya, yb = y0 + bh * i / steps, y0 + bh * (i + 1) / steps
                    for (x, y), c in zip(
                        [(x1 - bw, ya), (x1, ya), (x1, yb), (x1 - bw, ya), (x1, yb), (x1 - bw, yb)],
                        [i, i, i + 1, i, i + 1, i + 1],
                        strict=True,
                    ):
                        pos.append((x, y))
                        col.append(tuple(cols[c]))
                smooth = gpu.shader.from_builtin("SMOOTH_COLOR")
                batch_for_shader(smooth, "TRIS", {"pos": pos, "color": col}).draw(smooth)
                for value, y in ((vmin, y0), (vmax, y0 + bh - 8 * px)):
                    text = _label(value)
                    tw = blf.dimensions(font, text)[0]
                    blf.position(font, x1 - bw - tw - 4 * px, y, 0)
                    blf.draw(font, text)
                if title:
                    tw = blf.dimensions(font, title)[0]
                    blf.position(font, x1 - tw, y0 + bh + 6 * px, 0)
                    blf.draw(font, title)
        finally:
            gpu.matrix.pop_projection()
            gpu.matrix.pop()
            gpu.state.blend_set("NONE")
