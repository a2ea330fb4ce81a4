"""The scene on the GPU: points in spatial chunks (vertex buffers for point sprites, textures
for instanced quads, the contact coefficients), the point budget while the view moves, and the
faces; SceneGeometry keeps what a frame uploaded and uploads only batches that changed."""

from __future__ import annotations

import sys

import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from ...importers.pointset import column_bounds
from ..core import contact
from ..core.frame import FrameInput
from . import shader_lib
from .targets import float_buffer

POINT_TEX_WIDTH = 4096


def half_rounded(arr: np.ndarray) -> np.ndarray:
    """float32 values rounded to float16 and back: what an RGBA16F texture held, so contact
    coefficients from a vertex buffer are those of the textures they replace (colours are
    taken as they are: the float16 rounding, ~3e-4, costs more time than it is worth)."""
    return np.ascontiguousarray(arr, np.float32).astype(np.float16).astype(np.float32)


def vertex_buffer(attrs: dict, unit: tuple = ()) -> gpu.types.GPUVertBuf:
    """One vertex buffer of vec4 attributes {name: (n, 4) array}: float32, or for the names in
    ``unit`` (values in [0, 1], such as colours) 16-bit unsigned normalised integers, read as
    floats (steps of 1/65535: 8 bytes a point instead of 16)."""
    fmt = gpu.types.GPUVertFormat()
    for name in attrs:
        if name in unit:
            fmt.attr_add(id=name, comp_type="U16", len=4, fetch_mode="INT_TO_FLOAT_UNIT")
        else:
            fmt.attr_add(id=name, comp_type="F32", len=4, fetch_mode="FLOAT")
    n = len(next(iter(attrs.values())))
    vbo = gpu.types.GPUVertBuf(fmt, n)
    for name, arr in attrs.items():
        if name in unit:
            vbo.attr_fill(name, unit_u16(arr))
        else:
            vbo.attr_fill(name, np.ascontiguousarray(arr, np.float32))
    return vbo


def unit_u16(arr: np.ndarray) -> np.ndarray:
    """Values in [0, 1] (clamped) as 16-bit unsigned normalised integers, rounded to nearest
    (even on ties). Adding 2^23 to a float32 in [0, 65535] leaves the rounded integer in the low
    16 bits of its mantissa: taking those is about 3x faster than a cast (0.15 s against 0.5 s
    at 14.6 million colours)."""
    x = np.multiply(arr, np.float32(65535.0), dtype=np.float32)
    np.minimum(x, np.float32(65535.0), out=x)
    np.maximum(x, np.float32(0.0), out=x)
    x += np.float32(2**23)
    low = x.view(np.uint16)[..., 0::2] if sys.byteorder == "little" else x.view(np.uint16)[..., 1::2]
    return np.ascontiguousarray(low)


SHUFFLE_SEED = 15  # the point budget's shuffled order within each chunk


BOX_CORNERS = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], bool)  # corner k: hi where set


CHUNK_POINTS = 4096  # points per spatial chunk on average (the unit of frustum and occlusion culling; 32768


def grid_chunks(xyz: np.ndarray, target: int, lo=None, hi=None) -> tuple[np.ndarray, np.ndarray]:
    """Points sorted into the cells of a grid over their box [lo, hi] (computed when not given)
    with about ``target`` points a cell on average: (order, starts), order a stable permutation
    (points of one cell keep their order, so duplicates stay in one chunk in their order),
    starts the first index of each non-empty cell in that order and len(xyz) at the end."""
    n = len(xyz)
    cells_wanted = max(1, n // max(target, 1))
    if cells_wanted == 1:
        return np.arange(n), np.array([0, n])
    lo = xyz.min(0) if lo is None else np.asarray(lo)
    hi = xyz.max(0) if hi is None else np.asarray(hi)
    ext = np.maximum(hi - lo, 1e-6 * max(float(np.max(hi - lo)), 1e-30))
    side = float(np.prod(ext) / cells_wanted) ** (1 / 3)
    for _ in range(40):  # a flat axis holds one cell: grow the cells there, shrink the others
        dims = np.maximum(1, np.ceil(ext / side)).astype(np.int64)
        ratio = float(np.prod(dims)) / cells_wanted
        if 0.5 < ratio < 2:
            break
        side *= ratio ** (1 / 3)
    small = np.prod(dims) <= 1 << 16  # NumPy's stable sort of 16-bit integers is a radix sort
    cell = np.zeros(n, np.int64)
    for axis in range(3):
        scale = np.float32(dims[axis] / ext[axis])
        i = ((xyz[:, axis] - np.float32(lo[axis])) * scale).astype(np.int64)
        np.clip(i, 0, dims[axis] - 1, out=i)
        cell = cell * dims[axis] + i
    if small:
        cell = cell.astype(np.uint16)
    order = np.argsort(cell, kind="stable")
    counts = np.bincount(cell, minlength=int(np.prod(dims)))
    counts = counts[counts > 0]
    return order, np.concatenate([[0], np.cumsum(counts)])


class PointBatch:
    """One group of points on the GPU, stored relative to a local origin and sorted into
    spatial chunks (grid_chunks) with their bounds: a vertex buffer of xyz + radius and colour
    for the point sprites; the textures of the instanced quads and the contact coefficients
    are made on first use."""

    def __init__(self, frame: FrameInput, start: int, end: int):
        pts = frame.points[start:end]
        self.count = n = len(pts)
        lo, hi = column_bounds(pts)
        self.origin = np.round(0.5 * (lo + hi))
        self.width = min(n, POINT_TEX_WIDTH)
        local = np.empty((n, 4), np.float32)  # subtracted in float64, then rounded (one pass)
        np.subtract(pts, np.append(self.origin, 0.0), out=local, casting="unsafe")
        order, self.starts = grid_chunks(local, CHUNK_POINTS, lo - self.origin, hi - self.origin)
        self.order = order.astype(np.int32) if n < 2**31 else order
        local = np.take(local, self.order, axis=0)  # (np.take: several times faster than local[order])
        first = self.starts[:-1]
        self.chunk_lo = np.minimum.reduceat(local[:, :3], first).astype(np.float64)
        self.chunk_hi = np.maximum.reduceat(local[:, :3], first).astype(np.float64)
        self.chunk_r = np.maximum.reduceat(local[:, 3], first).astype(np.float64)
        self._pts = pts
        self._cols = frame.colors[start:end]
        # the vertex buffer holds the sorted points and colours; the quads' textures and the
        # point budget's dimensions sort them again when first used (sorted_points,
        # sorted_colors) instead of keeping 32 bytes a point more (0.47 GB at 14.6 M points)
        self._vbo = vertex_buffer({"pos_r": local, "col": np.take(self._cols, self.order, axis=0)}, unit=("col",))
        del local
        self._batches = {}
        self._textures = None
        self._coef = None
        self._contact = None
        self._contact_vbo = None
        self._shuffled_ibo = None
        self._dims = self._extents = None

    def sorted_points(self) -> np.ndarray:
        """(n, 4) float32 local xyz + radius in chunk order: what the vertex buffer holds."""
        local = np.empty((self.count, 4), np.float32)
        np.subtract(self._pts, np.append(self.origin, 0.0), out=local, casting="unsafe")
        return np.take(local, self.order, axis=0)

    def sorted_colors(self) -> np.ndarray:
        return np.take(np.asarray(self._cols, np.float32), self.order, axis=0)

    def texture(self, arr: np.ndarray, fmt: str) -> gpu.types.GPUTexture:
        """(n, 4) per-point values as a POINT_TEX_WIDTH-wide texture (texel i = point i)."""
        n, width = self.count, self.width
        rows = -(-n // width)
        data = np.zeros((rows * width, 4), np.float32)
        data[:n] = arr
        return gpu.types.GPUTexture((width, rows), format=fmt, data=float_buffer(data))

    def textures(self):
        """Position + radius and colour textures, read by the instanced quads (by gl_InstanceID)."""
        if self._textures is None:
            self._textures = (
                self.texture(self.sorted_points(), "RGBA32F"),
                self.texture(self.sorted_colors(), "RGBA16F"),
            )
        return self._textures

    def contact_coefficients(self) -> np.ndarray:
        """(n, 8) float32 in chunk order: the points' contact visibility (contact.coefficients),
        rounded as the RGBA16F textures held them; with too many points to compute at render
        time, visibility 1. Computed on first use: only PointAO reads them."""
        if self._coef is None:
            if self.count <= contact.MAX_POINTS:
                coef = np.take(contact.cached_coefficients(self._pts), self.order, axis=0)
            else:
                coef = np.zeros((self.count, 8), np.float32)
            self._coef = half_rounded(coef)
        return self._coef

    def contact(self):
        """The two textures of the contact coefficients, for the instanced quads."""
        if self._contact is None:
            coef = self.contact_coefficients()
            self._contact = (self.texture(coef[:, :4], "RGBA16F"), self.texture(coef[:, 4:], "RGBA16F"))
        return self._contact

    def batch(self, with_contact: bool) -> gpu.types.GPUBatch:
        """The points as POINTS; with the contact coefficients as two more attributes (a
        second vertex buffer)."""
        b = self._batches.get(with_contact)
        if b is None:
            b = self._batches[with_contact] = gpu.types.GPUBatch(type="POINTS", buf=self._vbo)
            if with_contact:
                b.vertbuf_add(self.contact_vertex_buffer())
        return b

    def contact_vertex_buffer(self) -> gpu.types.GPUVertBuf:
        if self._contact_vbo is None:
            coef = self.contact_coefficients()
            self._contact_vbo = vertex_buffer({"contact_a": coef[:, :4], "contact_b": coef[:, 4:]})
        return self._contact_vbo

    def shuffled_batch(self, with_contact: bool) -> gpu.types.GPUBatch:
        """The points as POINTS through an index buffer that visits each chunk's points in a
        random order (seeded, so the same every time): the first k indices from a chunk's start
        are a uniform random subsample of it, which the point budget draws. Made on first use
        (the viewport while it moves); the plain batch keeps the order every full frame draws."""
        key = ("shuffled", with_contact)
        b = self._batches.get(key)
        if b is None:
            if self._shuffled_ibo is None:
                counts = np.diff(self.starts)
                chunk = np.repeat(np.arange(len(counts), dtype=np.float64), counts)
                jitter = np.random.default_rng(SHUFFLE_SEED).random(self.count)
                perm = np.argsort(chunk + 0.5 * jitter).astype(np.int32)  # chunk by chunk, shuffled in each
                self._shuffled_ibo = gpu.types.GPUIndexBuf(type="POINTS", seq=perm)
            b = self._batches[key] = gpu.types.GPUBatch(type="POINTS", buf=self._vbo, elem=self._shuffled_ibo)
            if with_contact:
                b.vertbuf_add(self.contact_vertex_buffer())
        return b

    def chunk_shape(self) -> tuple[np.ndarray, np.ndarray]:
        """Per chunk, how its points fill space and its extent, for the point budget's thinning
        limit and radius growth (budget_floor, budget_growth). The dimension: between 1 (a line:
        a cable, a tracer's path), 2 (a surface: a scan) and 3 (a volume), by box counting: the
        chunk's cube (its box's largest side) cut into k^3 cells, D = log2(cells holding points
        at k / at k/2), with k = 8, or 4 or 2 for chunks too sparse to fill 8^3 cells (at least
        8 points a cell). The extent: that side in mean sphere diameters. Made once per batch."""
        if self._dims is None:
            counts = np.diff(self.starts)
            n_chunks = len(counts)
            chunk = np.repeat(np.arange(n_chunks), counts)
            side = np.maximum((self.chunk_hi - self.chunk_lo).max(1), 1e-30)
            pts = self.sorted_points()
            diameter = 2.0 * np.add.reduceat(pts[:, 3].astype(np.float64), self.starts[:-1]) / np.maximum(counts, 1)
            u = (pts[:, :3] - self.chunk_lo[chunk]) / side[chunk, None]
            del pts
            occupied = {}
            for k in (1, 2, 4, 8):
                cell = np.clip((u * k).astype(np.int64), 0, k - 1)
                key = ((chunk * k + cell[:, 0]) * k + cell[:, 1]) * k + cell[:, 2]
                occupied[k] = np.count_nonzero(np.bincount(key, minlength=n_chunks * k**3).reshape(n_chunks, -1), 1)
            k = np.where(counts >= 8 * 8**3, 8, np.where(counts >= 8 * 4**3, 4, 2))
            fine = np.choose(np.log2(k).astype(int) - 1, [occupied[2], occupied[4], occupied[8]])
            coarse = np.choose(np.log2(k).astype(int) - 1, [occupied[1], occupied[2], occupied[4]])
            self._dims = np.clip(np.log2(np.maximum(fine, 1) / np.maximum(coarse, 1)), 1.0, 3.0)
            self._extents = side / np.maximum(diameter, 1e-30)
        return self._dims, self._extents

    def chunk_areas(self, frame: FrameInput, offset) -> np.ndarray:
        """Pixels each chunk covers on screen, about: the disc of the sphere around its box
        grown by its largest radius (inf when that sphere reaches the eye)."""
        lo, hi = self.chunk_lo + offset, self.chunk_hi + offset
        radius = 0.5 * np.linalg.norm(hi - lo, axis=1) + self.chunk_r
        view = frame.view_local()
        depth = -(0.5 * (lo + hi) @ view[2, :3] + view[2, 3])
        ppu = abs(frame.pixels_per_unit_coeff())
        if frame.ortho:
            px = radius * ppu
        else:  # the sphere's angular radius: sin = R / depth, so tan = R / sqrt(depth^2 - R^2)
            den = depth * depth - radius * radius
            ok = (depth > 0) & (den > 1e-6 * depth * depth)
            px = np.where(ok, radius * ppu / np.sqrt(np.where(ok, den, 1.0)), np.inf)
        return np.pi * px * px

    def chunk_views(self, frame: FrameInput, offset) -> tuple[np.ndarray, np.ndarray]:
        """(visible, sprite_bound) per chunk in ``frame``. visible: some corner of the chunk's
        box grown by its largest radius is inside every clip plane's half-space (a convex box
        outside one plane holds no visible sphere; the fragment shader discards outside
        [near, far] anyway). sprite_bound: an upper bound of the sprite side (pixels,
        sprite_side in common.glsl) of its points, inf when a sphere may reach the plane of the
        eye: depth is least and distance greatest at a corner of the box of centres."""
        lo, hi, r = self.chunk_lo + offset, self.chunk_hi + offset, self.chunk_r
        pick = BOX_CORNERS
        centres = np.where(pick[None], hi[:, None], lo[:, None])  # (chunks, 8, 3)
        grown = np.where(pick[None], (hi + r[:, None])[:, None], (lo - r[:, None])[:, None])
        view = frame.view_local()
        clip = np.concatenate([grown, np.ones(grown.shape[:2] + (1,))], axis=-1) @ (frame.proj @ view).T
        x, y, z, w = np.moveaxis(clip, -1, 0)
        visible = ~(
            np.all(x > w, 1)
            | np.all(x < -w, 1)
            | np.all(y > w, 1)
            | np.all(y < -w, 1)
            | np.all(z < -w, 1)
            | np.all(z > w, 1)
        )
        cv = centres @ view[:3, :3].T + view[:3, 3]
        px = max(abs(frame.proj[0, 0]) * frame.width, abs(frame.proj[1, 1]) * frame.height) / 2
        if frame.ortho:
            extent = 2 * r * px
        else:
            b_min = np.min(-cv[..., 2], axis=1)
            den = b_min * b_min - r * r
            far_l = np.linalg.norm(cv, axis=-1).max(1)
            ok = (b_min > 0) & (den > 1e-6 * b_min * b_min)
            extent = np.where(ok, 2 * r * far_l / np.where(ok, den, 1.0) * px, np.inf)
        # the centre moved into the image at most doubles the side
        return visible, 2 * extent * (1 + 1e-4) + shader_lib.SPRITE_MARGIN

    def chunk_screen(self, frame: FrameInput, offset) -> tuple[np.ndarray, np.ndarray]:
        """(nearest, rect) per chunk: the least view depth z any of its spheres can have, and the
        pixel rectangle (x0, y0, x1, y1, inclusive,
        clamped to the image) its spheres can cover, from the corners of its box grown by its
        largest radius (depth is linear in the box, and the box's image is the hull of its
        corners'). A chunk reaching the plane of the eye gets nearest -inf and the whole image."""
        grow = self.chunk_r[:, None]
        lo, hi = self.chunk_lo + offset - grow, self.chunk_hi + offset + grow
        pick = BOX_CORNERS
        corners = np.where(pick[None], hi[:, None], lo[:, None])
        h = np.concatenate([corners, np.ones(corners.shape[:2] + (1,))], axis=-1)
        view = h @ frame.view_local().T
        clip = view @ frame.proj.T
        depth = -view[..., 2]
        nearest = depth.min(1)
        w = clip[..., 3]
        ok = np.all(w > 1e-9 * np.abs(clip[..., :3]).max(-1), axis=1) & (nearest > 0)
        size = np.array([frame.width, frame.height], np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            px = (clip[..., :2] / np.where(ok[:, None], w, 1.0)[..., None] * 0.5 + 0.5) * size
        rect = np.concatenate([np.floor(px.min(1)) - 1, np.ceil(px.max(1)) + 1], axis=1)
        rect = np.clip(np.nan_to_num(rect), 0, np.tile(size - 1, 2)).astype(np.int64)
        rect[~ok] = (0, 0, frame.width - 1, frame.height - 1)
        return np.where(ok, nearest, -np.inf), rect

    def runs(self, mask: np.ndarray):
        """(first point, count) of each run of consecutive chunks where ``mask`` is set."""
        m = np.concatenate([[False], mask, [False]])
        edges = np.flatnonzero(m[1:] != m[:-1])
        return [
            (int(self.starts[a]), int(self.starts[b] - self.starts[a]))
            for a, b in zip(edges[::2], edges[1::2], strict=True)
        ]


class SceneGeometry:
    """What a renderer has uploaded: point batches (each stored relative to its own rounded
    origin, subtracted in float64, and drawn with its offset to the frame's origin, so a
    batch whose key did not change is kept as it is even when other batches move the bounds)
    and the faces."""

    def __init__(self):
        self.point_batches: dict[object, PointBatch] = {}
        self.origin = np.zeros(3)
        self.point_count = 0
        self.surface_batch = None

    def upload(self, frame: FrameInput, surface_shader) -> None:
        self.origin = frame.origin()
        keep = {}
        for key, start, end in frame.batch_ranges:
            if end == start:
                continue
            old = self.point_batches.get(key)
            keep[key] = old if old is not None and old.count == end - start else PointBatch(frame, start, end)
        self.point_batches = keep  # batches no longer in the frame are released here
        self.point_count = sum(b.count for b in keep.values())
        self.surface_batch = None
        if len(frame.tri_positions):
            verts = {
                "pos": np.ascontiguousarray(frame.tri_positions - self.origin, np.float32),
                "nor": np.ascontiguousarray(frame.tri_normals, np.float32),
                "col": np.ascontiguousarray(frame.tri_colors, np.float32),
            }
            self.surface_batch = batch_for_shader(surface_shader, "TRIS", verts)

    def contact_pending(self) -> int:
        """Points whose contact coefficients prepare_contact would compute (a batch of more than
        contact.MAX_POINTS gets zeros, no work)."""
        return sum(b.count for b in self.point_batches.values() if b._coef is None and b.count <= contact.MAX_POINTS)

    def prepare_contact(self) -> None:
        """Compute the contact coefficients every batch lacks (the CPU work of the contact term,
        once per point set: about 30 us a point; contact_pending says how many points)."""
        for b in self.point_batches.values():
            b.contact_coefficients()

    def free(self):
        self.point_batches = {}
        self.point_count = 0
        self.surface_batch = None
