"""What one frame needs, as plain NumPy (no bpy): points, surfaces, camera, settings.

``FrameInput`` is filled from a Blender depsgraph (scene_data.py), from a viewport's
matrices, or directly by tests and benchmarks, and then handed to the GPU chain.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, make_dataclass, replace
from functools import cached_property

import numpy as np

from ...importers.pointset import column_bounds
from . import reference as ref
from .settings import (
    METHOD_NAMES,
    PRESETS,
    PREVIEW_POINT_BUDGET,
    SETTINGS,
    TWIN_FIELDS,
    chain_fields,
    clamped_value,
)
from .settings import preview_limits as _preview_limits

_SERIAL = itertools.count()
# (levels, samples) the viewport draws at most while the view moves (settings.PREVIEW_PRESET)
PREVIEW_LIMITS = _preview_limits()


class ChainConfig(make_dataclass("_ChainFields", chain_fields())):
    """The shading settings one frame is rendered with. Its fields and defaults are
    core/settings.py's: every setting marked ``chain`` (method, levels, samples, r0,
    radius_scale, strength, thickness, depth_scaling, blur, half_res_outer, contact,
    antialias, ssao_radius, ssao_strength, light_direction) and the fields the scene gives
    (settings.SCENE_FIELDS: ao_only, scale_bar, legend, units, furniture_color, transparent,
    background). ``antialias`` is read by chain.render_passes only (the Renderer draws the
    size it is given)."""

    @classmethod
    def from_preset(cls, preset: str, **kw) -> ChainConfig:
        levels, samples = PRESETS[preset.upper()]
        return cls(levels=levels, samples=samples, **kw)

    def clamped(self) -> ChainConfig:
        """The same settings brought into the ranges the shaders are built for."""
        c = replace(self)
        c.method = c.method.upper()
        if c.method not in METHOD_NAMES:
            raise ValueError(f"unknown method {self.method!r}; choose one of {', '.join(METHOD_NAMES)}")
        for s in SETTINGS:
            if s.chain:
                setattr(c, s.name, clamped_value(s, getattr(c, s.name)))
        c.point_budget = max(0, int(c.point_budget))
        return c


def ao_is_visible(config: ChainConfig) -> bool:
    """False when the AO term is 1 everywhere by construction (Phong, strength 0, radius 0)."""
    if config.method in ("POINTAO", "GTAO"):
        return config.strength > 0 and config.radius_scale > 0
    if config.method == "SSAO":
        return config.ssao_strength > 0 and config.ssao_radius > 0
    return False


def occupancy_used(config: ChainConfig, frame: FrameInput | None) -> bool:
    """Whether PointAO's far shells read the occupancy grid: PointAO with visible AO, far
    shells (levels > 1), the setting on, and points to build it from."""
    return (
        config.method == "POINTAO"
        and ao_is_visible(config)
        and config.levels > 1
        and config.occupancy
        and (frame is None or frame.point_count > 0)
    )


# While the viewport navigates, at most this many points per pixel of the (half-size) image it
# draws: more points than that only add G-buffer work (on llvmpipe its cost is mostly per point)
# for spheres of a pixel or two. At 1280 x 720 (a 640 x 360 navigating frame) 28,800 points. In
# Blender 4.3.2 on autzen_trim.laz (110,000 points), G-buffer finished: 27 ms without the cap,
# 17 ms at 0.25, 9 ms at 0.125 (docs/benchmarks/viewport.md). The picture, the lidar demo at
# 110,000 points and the vortex demo at 640 x 360 against every point: 8 x 8 pixel means of Combined
# 0.0025 and 0.0040 apart, of AO 0.007 and 0.009; AO mean 0.741 against 0.744, 0.743 against 0.717.
PREVIEW_POINTS_PER_PIXEL = 0.125


# but never fewer than the points thinned 16 times, up to 150,000 of them: below that the G-buffer
# costs little (at 640 x 360 on llvmpipe about 25 ms for 150,000), and a cloud of a few million
# points thinned to the per-pixel cap alone (the lidar demo at 2,000,000: 28,800) shows its spheres
# grown 7x (a terrain of balls) where 16x fewer points grow them 4x.
PREVIEW_LEAST_THINNING = 16
PREVIEW_LEAST_POINTS = 150_000


def preview_budget(
    point_budget: int, width: int, height: int, point_count: int = 0, per_pixel: float | None = None
) -> int:
    """The point budget of a navigating frame of ``width`` x ``height`` pixels with
    ``point_count`` points: the user's (*Navigation Point Budget*), and at most ``per_pixel``
    (PREVIEW_POINTS_PER_PIXEL) points per pixel, or point_count / PREVIEW_LEAST_THINNING up to
    PREVIEW_LEAST_POINTS where that is more. The G-buffer may draw more: it thins no chunk
    beyond core.budget.budget_floor (a surface 256 times, a line not at all). 0 (every point)
    stays 0; a cap of 0 leaves the user's budget."""
    per_pixel = PREVIEW_POINTS_PER_PIXEL if per_pixel is None else per_pixel
    budget = max(0, int(point_budget))
    if budget and per_pixel > 0:
        least = min(-(-max(0, int(point_count)) // PREVIEW_LEAST_THINNING), PREVIEW_LEAST_POINTS)
        budget = min(budget, max(1, int(per_pixel * max(1, width) * max(1, height)), least))
    return budget


# A still view fills in over a few frames (core.frame.refine_budget): the first draws at most this
# many points per pixel of the full-size image, each next one REFINE_STEP times as many, and the
# last every point. At 1280 x 720, 14.6 million points: 115,200, 921,600, then all of them (the
# whole frame takes 2.3 s there; the first 0.3 s), so the view answers between the frames.
REFINE_POINTS_PER_PIXEL = 0.125
REFINE_STEP = 8


def refine_budget(step: int, width: int, height: int, point_count: int) -> int:
    """The point budget of the ``step``-th frame (0, 1, ...) of a still view of ``width`` x
    ``height`` pixels: 0 (every point) once it would draw at least half of the points."""
    budget = max(1, int(REFINE_POINTS_PER_PIXEL * max(1, width) * max(1, height))) * REFINE_STEP ** max(0, int(step))
    return 0 if 2 * budget >= int(point_count) else int(budget)


def preview_config(config: ChainConfig, point_budget: int = PREVIEW_POINT_BUDGET) -> ChainConfig:
    """The cheaper settings drawn while the viewport navigates (at half resolution): the Draft
    preset and a point budget (gpu.passes.GBufferPass.draw_budget: a subsample of even density on
    screen, its spheres grown where thinned; 0 draws every point; the viewport passes
    preview_budget's, which is at most PREVIEW_POINTS_PER_PIXEL per pixel). The AO settings and reach
    are not changed by the budget: the reach comes from the whole frame's bounds and camera,
    not from the points drawn; the still view and final renders draw every point."""
    c = replace(config)
    c.levels = min(c.levels, PREVIEW_LIMITS[0])
    c.samples = min(c.samples, PREVIEW_LIMITS[1])
    c.contact = False  # computed per point set on the CPU: the refined picture has it
    c.point_budget = max(0, int(point_budget))
    return c


@dataclass
class FrameInput:
    width: int
    height: int
    view: np.ndarray  # 4x4 world -> view (float64)
    proj: np.ndarray  # 4x4 view -> clip (float64)
    near: float
    far: float
    ortho: bool
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float64))  # world xyz + r
    colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    tri_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float64))
    tri_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    tri_colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    skipped: int = 0  # points dropped for a non-finite position or a radius that is not > 0
    # identifies the geometry for the GPU upload cache: a new FrameInput is new geometry
    # unless the caller (the viewport, from depsgraph updates) says it is the same
    geometry_key: object = None
    # points grouped for the upload cache: [(key, count)] in input order (before filtering);
    # a batch whose key is unchanged is not uploaded again. Default: one batch.
    point_batches: list | None = None

    def __post_init__(self):
        if self.geometry_key is None:
            self.geometry_key = ("frame", next(_SERIAL))
        self.width = int(self.width)
        self.height = int(self.height)
        if self.width < 1 or self.height < 1:
            raise ValueError(f"image size must be at least 1 x 1, got {self.width} x {self.height}")
        self.view = np.asarray(self.view, np.float64)
        self.proj = np.asarray(self.proj, np.float64)
        pts = np.asarray(self.points, np.float64).reshape(-1, 4)
        # finite rows: their sum is finite (a sum that overflows is checked row by row)
        with np.errstate(over="ignore", invalid="ignore"):
            ok = np.isfinite(pts.sum(axis=1))
        if not ok.all():
            ok = np.all(np.isfinite(pts), axis=1)
        ok &= pts[:, 3] > 0
        self.skipped += int(np.count_nonzero(~ok))
        self.points = pts if ok.all() else pts[ok]  # no copy when every point is kept
        batches = self.point_batches or [(("points", self.geometry_key), len(pts))]
        if sum(n for _, n in batches) != len(pts):
            raise ValueError("point_batches counts do not add up to the number of points")
        kept = np.concatenate([[0], np.cumsum(ok)])
        ends = np.cumsum([n for _, n in batches])
        starts = ends - np.array([n for _, n in batches], dtype=ends.dtype)
        # (key, start, end) into the filtered points
        self.batch_ranges = [
            (k, int(kept[s]), int(kept[e])) for (k, _), s, e in zip(batches, starts, ends, strict=True)
        ]
        cols = np.asarray(self.colors, np.float32).reshape(-1, 4)
        if len(cols) == len(ok) and len(cols) != len(self.points):
            cols = cols[ok]
        if len(cols) != len(self.points):
            cols = np.broadcast_to(np.array([0.8, 0.8, 0.8, 1.0], np.float32), (len(self.points), 4))
        with np.errstate(over="ignore", invalid="ignore"):
            finite = np.isfinite(cols.sum())
        if not finite:
            cols = np.nan_to_num(cols)
        self.colors = np.ascontiguousarray(cols, dtype=np.float32)
        tri = np.asarray(self.tri_positions, np.float64).reshape(-1, 3)
        self.tri_positions = tri[: len(tri) - len(tri) % 3]
        n_tri = len(self.tri_positions)
        self.tri_normals = np.asarray(self.tri_normals, np.float32).reshape(-1, 3)[:n_tri]
        self.tri_colors = np.asarray(self.tri_colors, np.float32).reshape(-1, 4)[:n_tri]
        self.near = float(self.near)
        self.far = float(self.far)
        if not (0 < self.near < self.far) and not self.ortho:
            raise ValueError(f"clip range must satisfy 0 < near < far, got [{self.near}, {self.far}]")

    def with_camera(self, width, height, view, proj, near, far, ortho) -> FrameInput:
        """This frame's geometry (the same arrays, key and cached bounds: nothing is filtered or
        copied again) seen by another camera: what a viewport redraw of unchanged geometry
        needs (3.5 million points: 0.7 s less per redraw)."""
        out = FrameInput.__new__(FrameInput)
        out.__dict__.update(self.__dict__)
        out.width, out.height, out.ortho = int(width), int(height), bool(ortho)
        out.view, out.proj = np.asarray(view, np.float64), np.asarray(proj, np.float64)
        out.near, out.far = float(near), float(far)
        if out.width < 1 or out.height < 1:
            raise ValueError(f"image size must be at least 1 x 1, got {out.width} x {out.height}")
        if not (0 < out.near < out.far) and not out.ortho:
            raise ValueError(f"clip range must satisfy 0 < near < far, got [{out.near}, {out.far}]")
        return out

    @cached_property
    def min_radius(self) -> float:
        """The smallest point radius (0 without points); computed once per geometry."""
        return float(self.points[:, 3].min()) if len(self.points) else 0.0

    # --- derived quantities -------------------------------------------------------------
    def view_key(self) -> tuple:
        """Everything about the view a G-buffer depends on."""
        return (self.width, self.height, self.view.tobytes(), self.proj.tobytes(), self.near, self.far, self.ortho)

    @property
    def point_count(self) -> int:
        return len(self.points)

    @cached_property
    def extent(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Bounding box (lo, hi) of everything drawn, point radii included (world, float64),
        or None for an empty frame. Computed once: bounds, box, origin and the depth slab
        all derive from it, several times per rendered frame."""
        parts = []
        if len(self.points):
            p = self.points
            r = p[:, 3].max()
            lo, hi = column_bounds(p)
            lo, hi = lo - r, hi + r
            parts.append(np.concatenate([lo, hi]))
        if len(self.tri_positions):
            t = self.tri_positions
            t = t[np.all(np.isfinite(t), axis=1)]
            if len(t):
                parts.append(np.concatenate([t.min(0), t.max(0)]))
        if not parts:
            return None
        box = np.array(parts)
        return box[:, :3].min(0), box[:, 3:].max(0)

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box (lo, hi) of everything drawn (the bounding sphere's box when empty)."""
        if self.extent is None:
            centre, radius = self.bounds()
            return centre - radius, centre + radius
        return self.extent

    def bounds(self) -> tuple[np.ndarray, float]:
        """Centre and radius of a sphere around everything drawn (world, float64)."""
        if self.extent is None:
            return np.zeros(3), 1.0
        lo, hi = self.extent
        centre = 0.5 * (lo + hi)
        radius = 0.5 * float(np.linalg.norm(hi - lo))
        return centre, max(radius, 1e-12 * max(1.0, float(np.abs(centre).max())), 1e-30)

    def origin(self) -> np.ndarray:
        """Local origin subtracted in float64 before anything becomes float32."""
        centre, _ = self.bounds()
        return np.round(centre)

    def view_local(self) -> np.ndarray:
        t = np.eye(4)
        t[:3, 3] = self.origin()
        return self.view @ t

    def depth_slab(self) -> tuple[float, float]:
        """(z_lo, D): the front of the bounding sphere in view depth, and its diameter."""
        centre, radius = self.bounds()
        zc = -(self.view @ np.append(centre, 1.0))[2]
        return max(zc - radius, self.near if not self.ortho else zc - radius), 2.0 * radius

    def pixels_per_unit_coeff(self) -> float:
        """(H/2) * P[1][1]: pixels per scene unit at depth 1 (perspective) or anywhere (ortho)."""
        return 0.5 * self.height * float(self.proj[1, 1])

    def ao_params(self, config: ChainConfig) -> ref.AOParams:
        """The twin's parameters; with the occupancy grid when PointAO reads it
        (occupancy_used), which the chain's uniform block and texture take too."""
        z_lo, diameter = self.depth_slab()
        grid = None
        if occupancy_used(config, self):
            from . import occupancy

            g, lay = occupancy.cached_grid(self.geometry_key, self.points)
            grid = (g, lay.view_to_voxel(self.view_local(), self.origin()), 1.0 / lay.h)
        return ref.AOParams(
            occupancy=grid,
            **{name: getattr(config, name) for name in TWIN_FIELDS},
            z_lo=z_lo,
            diameter=diameter,
            ppu_coeff=self.pixels_per_unit_coeff(),
            ortho=bool(self.ortho),
            proj=self.proj,
            near=self.near,
        )


# ---------------------------------------------------------------- camera maths (pure)
def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World -> view matrix of a camera at ``eye`` looking at ``target`` (Blender: -Z forward)."""
    eye = np.asarray(eye, np.float64)
    f = np.asarray(target, np.float64) - eye
    f /= np.linalg.norm(f)
    up = np.asarray(up, np.float64)
    if abs(np.dot(f, up)) > 0.999:
        up = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    t = 1.0 / np.tan(0.5 * fov_y)
    m = np.zeros((4, 4))
    m[0, 0] = t / aspect
    m[1, 1] = t
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2.0 * far * near / (far - near)
    m[3, 2] = -1.0
    return m


def orthographic(height: float, aspect: float, near: float, far: float) -> np.ndarray:
    m = np.eye(4)
    m[0, 0] = 2.0 / (height * aspect)
    m[1, 1] = 2.0 / height
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


THREE_QUARTER = (-50.0, 28.0)  # (azimuth, elevation) in degrees of the default view of new scenes


def three_quarter_view(
    lo, hi, fov_y, aspect, azimuth_deg=THREE_QUARTER[0], elevation_deg=THREE_QUARTER[1], margin=1.04
):
    """Camera pose framing a box [lo, hi] from a readable three-quarter view: the camera
    looks at the box centre from the given azimuth and elevation, as close as the eight
    corners allow. Returns (eye, view matrix, near, far)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    centre = 0.5 * (lo + hi)
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    direction = np.array([np.cos(el) * np.sin(az), -np.cos(el) * np.cos(az), np.sin(el)])
    rot = look_at(direction, np.zeros(3))[:3, :3]  # world -> camera axes
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - centre
    cam = corners @ rot.T  # x right, y up, z towards the camera
    tan_y = np.tan(0.5 * fov_y)
    tan_x = tan_y * aspect
    # a corner is inside when |x| <= tan_x * (dist - z) and |y| <= tan_y * (dist - z)
    dist = float(
        np.max(
            np.concatenate([np.abs(cam[:, 0]) * margin / tan_x, np.abs(cam[:, 1]) * margin / tan_y])
            + np.concatenate([cam[:, 2], cam[:, 2]])
        )
    )
    extent = float(np.linalg.norm(hi - lo))
    dist = max(dist, 1e-6 * max(extent, 1e-30), float(cam[:, 2].max()) + 1e-6 * max(extent, 1.0))
    eye = centre + dist * direction
    depth = dist - cam[:, 2]
    near = max(float(depth.min()) * 0.5, dist * 1e-4)
    far = float(depth.max()) * 1.5
    return eye, look_at(eye, centre), near, far


def clip_from_projection(proj: np.ndarray, ortho: bool) -> tuple[float, float]:
    """Clip start and end of an OpenGL-style projection matrix (a viewport's window matrix)."""
    a, b = proj[2, 2], proj[2, 3]
    if ortho:
        return (b + 1.0) / a, (b - 1.0) / a
    return b / (a - 1.0), b / (a + 1.0)
