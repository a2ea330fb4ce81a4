"""Reading a finished frame back in Blender's conventions (row 0 at the bottom; Depth is the
view distance along the axis, PASS_BACKGROUND_DEPTH on background; Normal in world space),
after the anti-aliasing resolve when the frame was supersampled."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core import contract
from ..core.frame import FrameInput
from .passes import FILM_ROWS, RESOLVED, ShadePass, film_rows_spec, resolve_spec
from .targets import Target

if TYPE_CHECKING:
    from .chain import Renderer


def world_normals(geo: np.ndarray, view: np.ndarray) -> np.ndarray:
    """The Normal pass from G-buffer-style geometry (..., z, coverage, octahedral normal):
    world-space unit normals, 0 where nothing is covered. reference.oct_decode's maths in
    float32, in place and normalised after the rotation (the same to 2e-7, 3-4x faster on a
    1080p frame)."""
    h, w = geo.shape[:2]
    e = geo[..., 2:4]
    v = np.empty((h, w, 3), np.float32)
    z = v[..., 2]
    np.subtract(np.float32(1), np.abs(e[..., 0]), out=z)
    z -= np.abs(e[..., 1])
    t = np.maximum(-z, np.float32(0))
    for k in range(2):  # e + (e >= 0 ? -t : t); e = -0 only where t = 0
        np.subtract(e[..., k], np.copysign(t, e[..., k]), out=v[..., k])
    length = np.sqrt(np.einsum("...i,...i->...", v, v))
    zero = ~(length > 1e-12)
    v[zero] = (0.0, 0.0, 1.0)
    length[zero] = 1.0
    length[~(geo[..., 1] > 0)] = np.inf  # background: 0
    rot = view[:3, :3].astype(np.float32)  # world -> view; its transpose is view -> world (rigid)
    out = (v.reshape(-1, 3) @ rot).reshape(h, w, 3)
    out /= length[..., None]
    return out


def read_back(r: Renderer, factor: int = 1) -> set:
    """The (target, attachment) pairs read_passes (and its resolve, with ``factor`` > 1) may
    read after the last render: what a final render keeps when it frees the rest."""
    pairs = {ShadePass.output, ("gbuffer", "geo")} | ({("gbuffer", "thick")} if factor <= 1 else set())
    ao = r.ao_output()
    return pairs | ({ao} if ao is not None else set())


def read_passes(r: Renderer, frame: FrameInput, names=("Combined", "AO", "Depth", "Normal"), factor: int = 1) -> dict:
    """Passes as float32 arrays, row 0 = bottom (Blender's render-result order).

    Depth is the view-space distance along the view axis (Blender's Z convention,
    1e10 on background); Normal is the world-space unit normal (0 on background). With
    ``factor`` > 1 the frame was rendered with factor x factor sub-pixels per pixel: the
    resolve stage filters them down on the GPU (resolve_frag.glsl) and only the image's
    own size is read back."""
    out = {}
    w, h = r.full_size[0] // factor, r.full_size[1] // factor
    ao = r.ao_output()
    if factor > 1:
        use_ao = ao is not None and "AO" in names
        resolve(r, factor, ao if use_ao else None)
        combined, geo_src, ao_src, thick = ("resolve", "combined"), ("resolve", "geo"), None, None
        ao_src = ("resolve", "ao") if use_ao else None
    else:
        combined, geo_src, ao_src, thick = ShadePass.output, ("gbuffer", "geo"), ao, ("gbuffer", "thick")
    if "Combined" in names:
        out["Combined"] = r.targets[combined[0]].read(combined[1], 4)
    geo = None
    if "Depth" in names or "Normal" in names:
        geo = r.targets[geo_src[0]].read(geo_src[1], 4)
        if thick is not None:  # + thickness, contact: the twin's layout
            geo = np.concatenate([geo, r.targets[thick[0]].read(thick[1], 2)], axis=-1)
    if "AO" in names:
        out["AO"] = r.targets[ao_src[0]].read(ao_src[1], 2)[..., 0] if ao_src else np.ones((h, w), np.float32)
    if "Depth" in names:
        out["Depth"] = np.where(geo[..., 1] > 0, geo[..., 0], contract.PASS_BACKGROUND_DEPTH).astype(np.float32)
    if "Normal" in names:
        out["Normal"] = world_normals(geo, frame.view)
    if geo is not None and thick is not None:
        out["_geo"] = geo
    return out


def resolve(r: Renderer, factor: int, ao: tuple | None) -> Target:
    """The image-size target "resolve" of the last render's sub-pixels filtered down
    (RESOLVED: Combined, G-buffer-style geometry (nearest depth, coverage, mean normal),
    AO); ``ao`` is the (target, attachment) of the AO to filter, None for none. Combined and
    AO go through the scene's pixel filter (reference.film_taps of the frame's filter_size),
    first along x into "film_rows" (image columns, sub-pixel rows), then along y."""
    w, h = r.full_size[0] // factor, r.full_size[1] // factor
    size = r.config.filter_size
    rows = r.target("film_rows", (w, r.full_size[1]), FILM_ROWS)
    inputs = {"combined_tex": ShadePass.output}
    if ao is not None:
        inputs["ao_tex"] = ao
    r.draw_fullscreen(rows, r.shader(film_rows_spec(factor, size, ao is not None)), r.textures(inputs))
    if r.released:  # a final render's: the sub-pixel Combined is read (1080p at 3 x 3: 0.3 GB)
        r.drop_targets([ShadePass.output[0]])
    t = r.target("resolve", (w, h), RESOLVED)
    inputs = {"rows_combined": ("film_rows", "combined"), "rows_ao": ("film_rows", "ao"), "geo0": ("gbuffer", "geo")}
    r.draw_fullscreen(t, r.shader(resolve_spec(factor, size)), r.textures(inputs))
    r.targets.pop("film_rows")  # its 1 + 1/4 sub-pixel images are not needed again (1080p at 3 x 3: 125 MB)
    if r.released:  # and so are the G-buffer and the AO (0.36 GB)
        r.drop_targets([k for k in r.targets if k != "resolve"])
    return t
