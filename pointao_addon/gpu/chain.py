"""The GPU pass chain: G-buffer -> pyramid -> AO (PointAO, GTAO or SSAO) -> blur -> shade.

Each stage is a pass object with one small surface (``name``, ``run(ctx)``, ``output``);
``build_chain`` assembles only the passes the settings call for, so a stage that is not
needed is not in the list at all and costs nothing (Phong has no pyramid and no AO pass;
the pyramid has exactly the levels the AO pass reads).

A ``Renderer`` owns every GPU object it creates and releases them in ``free()``. Use it
inside a GPU context (RenderEngine.render with bl_use_gpu_context, or view_draw).
"""

from __future__ import annotations

import dataclasses
import time

import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from ..core import contact, contract
from ..core import reference as ref
from ..core.frame import ChainConfig, FrameInput
from . import shader_lib

POINT_TEX_WIDTH = 4096


def buffer_to_array(buf, shape) -> np.ndarray:
    """A gpu.types.Buffer as an array. Multi-dimensional Buffers export wrong strides
    through the buffer protocol (bpy 4.5), so flatten the Buffer first."""
    total = int(np.prod(shape))
    buf.dimensions = total
    return np.array(buf, dtype=np.float32, copy=True).reshape(shape)


_DUMMY = {}


def bind_sampler(shader, name: str, tex) -> None:
    """Bind ``tex`` to sampler ``name``, first through a 1x1 texture that outlives every
    renderer: Blender's GL state cache skips a bind that looks redundant, and a texture made
    after a Renderer.free() can take a freed one's place (the same hazard as in
    forget_bound_shader; measured there, guarded here too)."""
    if "tex" not in _DUMMY:
        _DUMMY["tex"] = gpu.types.GPUTexture((1, 1), format="RGBA32F", data=gpu.types.Buffer("FLOAT", 4, [0.0] * 4))
    shader.uniform_sampler(name, _DUMMY["tex"])
    shader.uniform_sampler(name, tex)


def forget_bound_shader() -> None:
    """Bind a built-in shader (it lives as long as Blender) so that the first shader of this
    render is really bound. A shader compiled after a Renderer.free() can be given the freed
    one's address; Blender's state cache then takes its bind() as redundant and GL keeps
    running the old program. Measured on a cycle of 10 configurations with a new Renderer each:
    without this, 2-3 of 40 renders drew no points (the study's numbers were hit too); with it,
    0 of 120."""
    gpu.shader.from_builtin("UNIFORM_COLOR").bind()


SPRITES = True  # draw points as point sprites where they fit (False: instanced quads only)
PROBE_WIDTH = 4096
_PROBE: dict = {}


def sprite_limit() -> float:
    """The largest point-sprite side in pixels this GPU draws (0: it ignores gl_PointSize),
    measured once per process: a point of side 2 * PROBE_WIDTH centred on the left edge of a
    PROBE_WIDTH x 1 target covers half its side. The probe's shader and target are kept (see
    forget_bound_shader for why a freed shader is a hazard)."""
    if "limit" not in _PROBE:
        sh = _PROBE["shader"] = shader_lib.build(
            "sprite_probe", "sprite_probe_vert.glsl", "sprite_probe_frag.glsl",
            vertex_in=(("VEC2", "pos"),), push=(("FLOAT", "probe_size"),),
        )  # fmt: skip
        t = _PROBE["target"] = Target((PROBE_WIDTH, 1), (("covered", "RGBA16F"),))
        batch = _PROBE["batch"] = batch_for_shader(sh, "POINTS", {"pos": [(-1.0, 0.0)]})
        with t.fb.bind():
            gpu.state.viewport_set(0, 0, PROBE_WIDTH, 1)
            t.fb.clear(color=(0.0, 0.0, 0.0, 0.0))
            gpu.state.depth_test_set("NONE")
            gpu.state.program_point_size_set(True)
            try:
                sh.bind()
                sh.uniform_float("probe_size", 2.0 * PROBE_WIDTH)
                batch.draw(sh)
            finally:
                gpu.state.program_point_size_set(False)
        covered = int(np.count_nonzero(t.read("covered", 4)[..., 0] > 0.5))
        # a little under what was drawn: the side is not known to the pixel
        _PROBE["limit"] = float(2 * covered - 4) if covered >= 8 else 0.0
    return _PROBE["limit"]


def float_buffer(arr: np.ndarray) -> gpu.types.Buffer:
    flat = np.ascontiguousarray(arr, dtype=np.float32).ravel()
    return gpu.types.Buffer("FLOAT", flat.size, flat)


def pack_frame(frame: FrameInput, config: ChainConfig, sizes) -> np.ndarray:
    """The FrameData block (core/contract.FRAME_LAYOUT) as float32."""
    p = frame.ao_params(config)
    w, h = frame.width, frame.height
    light = np.asarray(config.light_direction, np.float64)
    norm = np.linalg.norm(light)
    light = light / norm if np.isfinite(norm) and norm > 0 else np.array([0.0, 0.0, 1.0])
    bg = np.zeros(4) if config.transparent else np.append(np.asarray(config.background, np.float64)[:3], 1.0)
    out = np.zeros(contract.FRAME_FLOATS, np.float32)
    put = contract.put
    put(out, "view", frame.view_local())
    put(out, "proj", frame.proj)
    put(out, "size", (w, h, 1.0 / w, 1.0 / h))
    put(out, "clip", (frame.near, frame.far, 1.0 if frame.ortho else 0.0, p.ppu_coeff))
    put(out, "scene", (p.z_lo, p.diameter, 1.0 / p.diameter, ref.DEPTH_BIAS))
    put(out, "ao", (p.r0, p.reach_unit, p.strength, p.thickness))
    put(out, "ao2", (config.levels, config.samples, p.depth_scaling, config.ssao_radius * p.diameter))
    put(out, "light", (light[0], light[1], light[2], config.ssao_strength))
    put(out, "background", bg)
    put(out, "shade", (1.0 if config.ao_only else 0.0, 0.0, ref.BLUR_TOLERANCE * p.diameter, 0.0))
    level_sizes = np.zeros((contract.MAX_LEVELS, 4))
    for i, (lw, lh) in enumerate(sizes[: contract.MAX_LEVELS]):
        level_sizes[i, :2] = (lw, lh)
    put(out, "level_size", level_sizes)
    return out


def pack_kernel(config: ChainConfig) -> np.ndarray:
    """SSAO's sample offsets (PointAO and GTAO make their directions in the shader)."""
    out = np.zeros(contract.KERNEL_FLOATS, np.float32)
    if config.method == "SSAO":
        v = np.zeros((contract.MAX_LEVELS * contract.MAX_SAMPLES, 4))  # [level * MAX_SAMPLES + sample]
        v[: config.samples, :3] = ref.ssao_kernel(config.samples)
        contract.put(out, "v", v, contract.KERNEL_OFFSETS)
    return out


def half_rounded(arr: np.ndarray) -> np.ndarray:
    """float32 values rounded to float16 and back: what an RGBA16F texture held, so contact
    coefficients from a vertex buffer are those of the textures they replace (colours are
    taken as they are: the float16 rounding, ~3e-4, costs more time than it is worth)."""
    return np.ascontiguousarray(arr, np.float32).astype(np.float16).astype(np.float32)


def vertex_buffer(attrs: dict) -> gpu.types.GPUVertBuf:
    """One vertex buffer of float32 vec4 attributes {name: (n, 4) array}."""
    fmt = gpu.types.GPUVertFormat()
    for name in attrs:
        fmt.attr_add(id=name, comp_type="F32", len=4, fetch_mode="FLOAT")
    n = len(next(iter(attrs.values())))
    vbo = gpu.types.GPUVertBuf(fmt, n)
    for name, arr in attrs.items():
        vbo.attr_fill(name, np.ascontiguousarray(arr, np.float32))
    return vbo


SHUFFLE_SEED = 15  # the point budget's shuffled order within each chunk
BUDGET_MAX_GROWTH = 4.0  # the point budget grows a thinned chunk's radii at most this much


def budget_counts(counts: np.ndarray, areas: np.ndarray, budget: int) -> np.ndarray:
    """How many points of each chunk to draw so that about ``budget`` are drawn in all at an
    even density on screen: min(n, ceil(d * area)) per chunk, the density d (points per pixel)
    found by bisection so the sum is the budget; a chunk of infinite area (it reaches the eye)
    is drawn whole. Chunks far away (many points on few pixels) are thinned most, near ones
    least; with no more points than the budget, every chunk whole."""
    counts = np.asarray(counts, np.int64)
    if counts.sum() <= budget:
        return counts.copy()
    areas = np.asarray(areas, np.float64)
    whole = ~np.isfinite(areas)
    n, a = counts[~whole].astype(np.float64), areas[~whole]
    rest = budget - int(counts[whole].sum())
    lo, hi = 0.0, float((n / np.maximum(a, 1e-30)).max(initial=0.0))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.minimum(n, np.ceil(mid * a)).sum() > rest:
            hi = mid
        else:
            lo = mid
    out = counts.copy()
    out[~whole] = np.minimum(n, np.ceil(lo * a)).astype(np.int64)
    return out


BOX_CORNERS = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], bool)  # corner k: hi where set
CHUNK_POINTS = 4096  # points per spatial chunk on average (the unit of frustum and occlusion culling; 32768
# before: 3.5M argon atoms at 1080p drew 113 of 117 chunks, now about 600 of 900, the G-buffer ~35 % faster)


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
        lo, hi = pts.min(0)[:3], pts.max(0)[:3]
        self.origin = np.round(0.5 * (lo + hi))
        self.width = min(n, POINT_TEX_WIDTH)
        local = np.empty((n, 4), np.float32)  # subtracted in float64, then rounded (one pass)
        np.subtract(pts, np.append(self.origin, 0.0), out=local, casting="unsafe")
        order, self.starts = grid_chunks(local, CHUNK_POINTS, lo - self.origin, hi - self.origin)
        self.order = order
        local = np.take(local, order, axis=0)  # (np.take: several times faster than local[order])
        first = self.starts[:-1]
        self.chunk_lo = np.minimum.reduceat(local[:, :3], first).astype(np.float64)
        self.chunk_hi = np.maximum.reduceat(local[:, :3], first).astype(np.float64)
        self.chunk_r = np.maximum.reduceat(local[:, 3], first).astype(np.float64)
        self._local = local
        self._colors = np.take(np.asarray(frame.colors[start:end], np.float32), order, axis=0)
        self._vbo = vertex_buffer({"pos_r": local, "col": self._colors})
        self._batches = {}
        self._textures = None
        self._pts = pts
        self._coef = None
        self._contact = None
        self._contact_vbo = None
        self._shuffled_ibo = None
        self._dims = None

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
            self._textures = (self.texture(self._local, "RGBA32F"), self.texture(self._colors, "RGBA16F"))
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

    def chunk_dimensions(self) -> np.ndarray:
        """Per chunk, how its points fill space, between 2 (a surface: a scan) and 3 (a volume),
        by box counting: the chunk's cube (its box's largest side) cut into k^3 cells,
        D = log2(cells holding points at k / at k/2), with k = 8, or 4 or 2 for chunks too
        sparse to fill 8^3 cells (at least 8 points a cell). Made once per batch, for the point
        budget's radius growth."""
        if self._dims is None:
            counts = np.diff(self.starts)
            n_chunks = len(counts)
            chunk = np.repeat(np.arange(n_chunks), counts)
            side = np.maximum((self.chunk_hi - self.chunk_lo).max(1), 1e-30)
            u = (self._local[:, :3] - self.chunk_lo[chunk]) / side[chunk, None]
            occupied = {}
            for k in (1, 2, 4, 8):
                cell = np.clip((u * k).astype(np.int64), 0, k - 1)
                key = ((chunk * k + cell[:, 0]) * k + cell[:, 1]) * k + cell[:, 2]
                occupied[k] = np.count_nonzero(np.bincount(key, minlength=n_chunks * k**3).reshape(n_chunks, -1), 1)
            k = np.where(counts >= 8 * 8**3, 8, np.where(counts >= 8 * 4**3, 4, 2))
            fine = np.choose(np.log2(k).astype(int) - 1, [occupied[2], occupied[4], occupied[8]])
            coarse = np.choose(np.log2(k).astype(int) - 1, [occupied[1], occupied[2], occupied[4]])
            self._dims = np.clip(np.log2(np.maximum(fine, 1) / np.maximum(coarse, 1)), 2.0, 3.0)
        return self._dims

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
        visible = ~(np.all(x > w, 1) | np.all(x < -w, 1) | np.all(y > w, 1) | np.all(y < -w, 1) | np.all(z < -w, 1)
                    | np.all(z > w, 1))  # fmt: skip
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


class Target:
    """Named colour textures of one size with their framebuffer (and optionally a depth
    texture): ``attachments`` is ((name, texture format), ...), in the order of the fragment
    shader's outputs."""

    def __init__(self, size, attachments, depth=False):
        self.size = size
        self.attachments = tuple(attachments)
        self.names = tuple(name for name, _ in self.attachments)
        self.textures = [gpu.types.GPUTexture(size, format=f) for _, f in self.attachments]
        self.depth = gpu.types.GPUTexture(size, format="DEPTH_COMPONENT32F") if depth else None
        if self.depth is not None:
            self.fb = gpu.types.GPUFrameBuffer(depth_slot=self.depth, color_slots=tuple(self.textures))
        else:
            self.fb = gpu.types.GPUFrameBuffer(color_slots=tuple(self.textures))

    def texture(self, name: str) -> gpu.types.GPUTexture:
        return self.textures[self.names.index(name)]

    def finish(self):
        """Wait for the GPU: a one-pixel read back cannot return before the target is drawn."""
        with self.fb.bind():
            self.fb.read_color(0, 0, 1, 1, 1, 0, "FLOAT")

    def read(self, name: str, channels: int) -> np.ndarray:
        w, h = self.size
        buf = gpu.types.Buffer("FLOAT", w * h * channels)
        with self.fb.bind():
            self.fb.read_color(0, 0, w, h, channels, self.names.index(name), "FLOAT", data=buf)
        return buffer_to_array(buf, (h, w, channels))


# The G-buffer's attachments (gbuffer_*_frag.glsl outputs, in order): linear colour; view
# depth z, coverage, octahedral normal; thickness (sphere diameter, SURFACE_MARK on faces)
# and contact visibility.
# (attachment, texture format, GLSL output type, GLSL output variable)
GBUFFER_LAYOUT = (
    ("color", "RGBA16F", "VEC4", "out_color"),
    ("geo", "RGBA32F", "VEC4", "out_geo"),
    ("thick", "RG32F", "VEC2", "out_thick"),
)


def attachments(layout) -> tuple:
    return tuple((name, fmt) for name, fmt, _, _ in layout)


def shader_outputs(layout) -> tuple:
    return tuple((typ, var) for _, _, typ, var in layout)


GBUFFER = attachments(GBUFFER_LAYOUT)
GBUFFER_OUTPUTS = shader_outputs(GBUFFER_LAYOUT)


# ------------------------------------------------------------------------------- shaders
@dataclasses.dataclass(frozen=True)
class ShaderSpec:
    """One shader variant, as shader_lib.build makes it; hashable, so it is also the key of
    the renderer's shader cache. A pass says which variant it needs by making its spec."""

    name: str
    fragment: str
    vertex: str = "fullscreen_vert.glsl"
    vertex_in: tuple = (("VEC2", "pos"),)
    smooth: tuple = ()
    flat: tuple = ()
    samplers: tuple = ()
    outputs: tuple = (("VEC4", "out_ao"),)
    push: tuple = ()
    defines: tuple = ()
    frag_prefix: str = ""
    depth_write: bool = False

    def build(self) -> gpu.types.GPUShader:
        kw = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return shader_lib.build(kw.pop("name"), kw.pop("vertex"), kw.pop("fragment"), **kw)


def impostor_spec(sprite: bool, with_contact: bool) -> ShaderSpec:
    """The G-buffer's sphere impostors: point sprites (attributes from the vertex buffer) or
    instanced quads (from textures by gl_InstanceID); the same fragment shader."""
    flat = (("VEC4", "v_sphere"), ("VEC3", "v_color"))
    contact_in = (("VEC4", "contact_a"), ("VEC4", "contact_b")) if with_contact else ()
    if with_contact:
        flat += (("VEC4", "v_contact_a"), ("VEC4", "v_contact_b"))
    kind = "sprites" if sprite else "points"
    if sprite:
        stage = dict(vertex_in=(("VEC4", "pos_r"), ("VEC4", "col")) + contact_in, flat=flat + (("VEC4", "v_pixel"),),
                     push=(("VEC3", "batch_offset"), ("FLOAT", "sprite_limit"), ("FLOAT", "radius_scale")))  # fmt: skip
    else:
        samplers = (("FLOAT_2D", "points_tex"), ("FLOAT_2D", "colors_tex"))
        stage = dict(vertex_in=(("VEC2", "corner"),), smooth=(("VEC3", "v_q"),), flat=flat,
                     samplers=samplers + tuple(("FLOAT_2D", name) for _, name in contact_in),
                     push=(("INT", "tex_width"), ("INT", "first_point"), ("VEC3", "batch_offset"),
                           ("FLOAT", "sprite_limit")))  # fmt: skip
    return ShaderSpec(
        f"{kind}_contact" if with_contact else kind,
        "gbuffer_points_frag.glsl",
        vertex=f"gbuffer_{kind}_vert.glsl",
        outputs=GBUFFER_OUTPUTS,
        defines=((("SPRITE", "1"),) if sprite else ()) + ((("CONTACT", "1"),) if with_contact else ()),
        depth_write=True,
        **stage,
    )


SURFACE_SPEC = ShaderSpec(
    "surface", "gbuffer_surface_frag.glsl", vertex="gbuffer_surface_vert.glsl",
    vertex_in=(("VEC3", "pos"), ("VEC3", "nor"), ("VEC4", "col")),
    smooth=(("VEC3", "v_pos"), ("VEC3", "v_nor"), ("VEC4", "v_color")), outputs=GBUFFER_OUTPUTS, depth_write=True,
)  # fmt: skip


def fullscreen_spec(name: str, fragment: str, inputs, outputs=(("VEC4", "out_ao"),), defines=(), frag_prefix=""):
    """A stage that shades every pixel of a target from the textures ``inputs`` names."""
    return ShaderSpec(name, fragment, samplers=tuple(("FLOAT_2D", s) for s in inputs), outputs=tuple(outputs),
                      defines=tuple(defines), frag_prefix=frag_prefix)  # fmt: skip


# ------------------------------------------------------------------------------- passes
class Pass:
    """One stage of the chain. ``name`` is its stage name (timings, the reuse cache);
    ``params(config)`` the settings its output depends on besides its inputs; ``run`` draws
    it; ``output`` is the (target, attachment) it leaves its result in; ``ao`` marks a pass
    whose output is the AO pass."""

    name = "pass"
    output = ("", "")
    ao = False

    def params(self, config: ChainConfig) -> tuple:
        return ()

    def run(self, ctx: Renderer):
        raise NotImplementedError


class FullscreenPass(Pass):
    """A stage that draws one full-screen triangle into one RGBA32F texture. Subclasses
    declare the fragment stage, ``inputs()`` (sampler name -> (target, attachment)) and
    ``output``; the shader variant follows from them (``spec``)."""

    fragment = ""
    out_var = "out_ao"

    def inputs(self) -> dict:
        raise NotImplementedError

    def variant(self) -> tuple:
        """(name suffix, defines, fragment prefix) of this pass's shader variant."""
        return "", (), ""

    def spec(self) -> ShaderSpec:
        suffix, defines, prefix = self.variant()
        return fullscreen_spec(self.name + suffix, self.fragment, self.inputs(), (("VEC4", self.out_var),), defines,
                               prefix)  # fmt: skip

    def size(self, ctx) -> tuple:
        return ctx.full_size

    def run(self, ctx):
        key, attachment = self.output
        t = ctx.target(key, self.size(ctx), ((attachment, "RGBA32F"),))
        ctx.draw_fullscreen(t, ctx.shader(self.spec()), ctx.textures(self.inputs()))


OCCLUSION = True  # occlusion culling of chunks (Renderer.occlusion)
OCCLUSION_ROUNDS = 10  # groups of chunks, nearest first, with a depth read back between them (3.5M argon atoms
# at 1080p in 900 chunks, 8 px tiles: 5 rounds drew 645, 8 rounds 565, 12 rounds 525)
OCCLUSION_MIN_POINTS = 16 * 32768  # fewer points in view: seldom much hidden, and the read backs cost (measured
# with 32768-point chunks: 8 chunks of 100,000 points, none hidden, 3-6 % slower with the read backs)
OCCLUSION_TILE = 8  # pixels a side of the read-back depth's tiles (their farthest depth; 16 before: 669 chunks
# drawn of 900 against 645 at 5 rounds, fewer where a chunk's rectangle reaches the background)
OCCLUSION_EPS = 1e-5  # relative to depth: float32 rounding of a fragment's depth, with room
OCCLUSION_SPEC = fullscreen_spec("occlusion_tiles", "occlusion_tiles_frag.glsl", ("geo",), (("VEC4", "out_tile"),),
                                 (("OCCLUSION_TILE", str(OCCLUSION_TILE)),))  # fmt: skip


def depth_tiles(ctx) -> np.ndarray:
    """The farthest view depth in each OCCLUSION_TILE square of the G-buffer drawn so far
    (shaders/occlusion_tiles_frag.glsl; 3e38 where background shows), read back: a small
    image, rows from the bottom. Leaves the G-buffer's framebuffer bound with its viewport."""
    w, h = ctx.full_size
    t = ctx.target("occlusion_tiles", (-(-w // OCCLUSION_TILE), -(-h // OCCLUSION_TILE)), (("tile", "R32F"),))
    ctx.draw_fullscreen(t, ctx.shader(OCCLUSION_SPEC), {"geo": ctx.texture("gbuffer", "geo")})
    tiles = t.read("tile", 1)[..., 0]
    gpu.state.viewport_set(0, 0, w, h)
    return tiles


class GBufferPass(Pass):
    """Colour, (z, coverage, normal) and (thickness, contact visibility) of every pixel
    (GBUFFER); the contact term (core/contact.py) is evaluated only when ``contact``
    (PointAO), else it is 1."""

    name = "gbuffer"
    output = ("gbuffer", "geo")

    def __init__(self, contact=False, budget=0):
        self.contact = contact
        self.budget = budget  # points to draw at most (0: every point): draw_budget

    def params(self, config):
        return (self.contact, self.budget)

    def run(self, ctx):
        t = ctx.target("gbuffer", ctx.full_size, GBUFFER, depth=True)
        with t.fb.bind():
            gpu.state.viewport_set(0, 0, *ctx.full_size)
            t.fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
            gpu.state.depth_test_set("LESS_EQUAL")
            gpu.state.depth_mask_set(True)
            gpu.state.face_culling_set("NONE")
            gpu.state.blend_set("NONE")
            try:
                if ctx.point_count:
                    self.draw_points(ctx)
                if ctx.surface_batch is not None:
                    sh = ctx.shader(SURFACE_SPEC)
                    sh.bind()
                    ctx.bind_blocks(sh)
                    ctx.surface_batch.draw(sh)
                    ctx.draw_calls += 1
            finally:
                gpu.state.depth_test_set("NONE")
                gpu.state.depth_mask_set(False)

    def draw_points(self, ctx):
        """Point sprites for the chunks in view (spheres whose sprite would exceed the GPU's
        point size are skipped there), then instanced quads for the chunks in view that may
        hold such spheres, drawing only those; with sprites off (limit 0), quads for every
        chunk in view. With ``ctx.occlusion``, chunks go nearest first in OCCLUSION_ROUNDS
        groups; before each later group the depth is read back and every chunk whose nearest
        possible depth lies behind everything already drawn over its rectangle is dropped:
        none of its fragments could pass the depth test."""
        limit = ctx.sprite_limit
        plans = []
        for b in ctx.point_batches.values():
            offset = b.origin - ctx.origin
            visible, bound = b.chunk_views(ctx.frame, offset)
            quads = visible & (bound > 0.9 * limit) if limit > 0 else visible
            plans.append((b, offset, visible, quads))
        ctx.chunks_total = sum(len(v) for _, _, v, _ in plans)
        ctx.chunks_drawn = sum(int(v.sum()) for _, _, v, _ in plans)
        ctx.points_drawn = in_view = sum(int(np.diff(b.starts)[v].sum()) for b, _, v, _ in plans)
        if self.budget and in_view > self.budget:
            self.draw_budget(ctx, plans, limit)
            return
        if not (ctx.occlusion and in_view >= OCCLUSION_MIN_POINTS):
            self.draw_chunks(ctx, [(b, tuple(o), v, q & v) for b, o, v, q in plans], limit)
            return
        todo = []  # (nearest, plan, chunk) of every chunk in view
        screens = []
        for k, (b, offset, visible, _) in enumerate(plans):
            nearest, rect = b.chunk_screen(ctx.frame, offset)
            screens.append(rect)
            todo += [(float(nearest[c]), k, int(c)) for c in np.flatnonzero(visible)]
        todo.sort()
        group_size = -(-len(todo) // OCCLUSION_ROUNDS)
        while todo:
            group, todo = todo[:group_size], todo[group_size:]
            masks = [np.zeros(len(v), bool) for _, _, v, _ in plans]
            for _, k, c in group:
                masks[k][c] = True
            self.draw_chunks(ctx, [(b, tuple(o), m, q & m) for (b, o, _, q), m in zip(plans, masks, strict=True)],
                             limit)  # fmt: skip
            if todo:
                tiles = depth_tiles(ctx)
                kept = []
                for item in todo:
                    x0, y0, x1, y1 = screens[item[1]][item[2]] // OCCLUSION_TILE
                    if not tiles[y0 : y1 + 1, x0 : x1 + 1].max() < item[0] * (1 - OCCLUSION_EPS):
                        kept.append(item)
                ctx.chunks_drawn -= len(todo) - len(kept)
                todo = kept

    def draw_chunks(self, ctx, plans, limit):
        """Sprites for the chunks of each (batch, offset, sprite mask, quad mask), then quads."""
        sprite_runs = [(b.batch(self.contact), o, [(f, n, 1.0) for f, n in b.runs(m)]) for b, o, m, _ in plans
                       if limit > 0 and m.any()]  # fmt: skip
        quad_runs = [(b, o, b.runs(q)) for b, o, _, q in plans if q.any()]
        self.draw_sprites(ctx, sprite_runs, limit)
        if not quad_runs:
            return
        sh = self.bind_impostors(ctx, False, limit)
        for b, offset, runs in quad_runs:
            points_tex, colors_tex = b.textures()
            bind_sampler(sh, "points_tex", points_tex)
            bind_sampler(sh, "colors_tex", colors_tex)
            if self.contact:
                ca, cb = b.contact()
                bind_sampler(sh, "contact_a", ca)
                bind_sampler(sh, "contact_b", cb)
            sh.uniform_int("tex_width", b.width)
            sh.uniform_float("batch_offset", offset)
            for first, count in runs:
                sh.uniform_int("first_point", first)
                ctx.quad_batch.draw_instanced(sh, instance_start=0, instance_count=count)
                ctx.draw_calls += 1

    def bind_impostors(self, ctx, sprite: bool, limit):
        """The sprite or quad shader of this G-buffer, bound with its blocks and sprite limit."""
        sh = ctx.shader(impostor_spec(sprite, self.contact))
        sh.bind()
        ctx.bind_blocks(sh)
        sh.uniform_float("sprite_limit", limit)
        return sh

    def draw_sprites(self, ctx, sprite_runs, limit):
        """Point sprites of each (GPU batch, offset, [(first element, count, radius scale)])."""
        if not sprite_runs:
            return
        sh = self.bind_impostors(ctx, True, limit)
        gpu.state.program_point_size_set(True)
        try:
            for batch, offset, runs in sprite_runs:
                sh.uniform_float("batch_offset", offset)
                for first, count, scale in runs:
                    sh.uniform_float("radius_scale", scale)
                    batch.draw_range(sh, elem_start=first, elem_count=count)
                    ctx.draw_calls += 1
        finally:
            gpu.state.program_point_size_set(False)

    def draw_budget(self, ctx, plans, limit):
        """About ``self.budget`` points, for the viewport while it moves: of each chunk in view
        the first points of its shuffled order (PointBatch.shuffled_batch), as many as
        budget_counts gives it for an even density on screen, their radii grown by
        (n / k)^(1/D) (D the chunk's dimension, 3 for a volume, 2 for a surface such as a LIDaR
        scan: PointBatch.chunk_dimensions) so the thinned spheres still close the surface they
        sample; at most BUDGET_MAX_GROWTH. Chunks that may hold spheres too large for a sprite
        (near the eye), or whose grown sprites would be, are drawn whole as in a full frame. No
        occlusion culling (the budget bounds the cost). The AO reach is the frame's, whatever
        is drawn."""
        counts = [np.diff(b.starts)[v] for b, _, v, _ in plans]
        # chunks that may hold spheres too large for a sprite are drawn whole (area inf)
        areas = [np.where(q[v], np.inf, b.chunk_areas(ctx.frame, o)[v]) for b, o, v, q in plans]
        keep = np.split(budget_counts(np.concatenate(counts), np.concatenate(areas), self.budget),
                        np.cumsum([len(c) for c in counts])[:-1])  # fmt: skip
        sprite_runs, whole = [], []
        drawn = 0
        for (b, offset, visible, quads), n, k in zip(plans, counts, keep, strict=True):
            chunks = np.flatnonzero(visible)
            grow = np.ones(len(chunks))
            part = (k < n) & (k > 0)
            grow[part] = np.minimum(
                (n[part] / k[part]) ** (1.0 / b.chunk_dimensions()[chunks[part]]), BUDGET_MAX_GROWTH
            )
            if limit > 0:  # a grown sprite must stay within the limit, else its chunk is drawn whole
                bound = b.chunk_views(ctx.frame, offset)[1][chunks]
                fits = bound * grow <= 0.9 * limit
                k, grow = np.where(fits, k, n), np.where(fits, grow, 1.0)
            thinned = np.zeros(len(visible), bool)
            thinned[chunks[k < n]] = True
            whole.append((b, tuple(offset), visible & ~thinned, quads & visible))
            runs = [(int(b.starts[c]), int(m), float(g)) for c, m, g, t in zip(chunks, k, grow, k < n, strict=True)
                    if t and m > 0]  # fmt: skip
            if limit > 0 and runs:
                sprite_runs.append((b.shuffled_batch(self.contact), tuple(offset), runs))
            drawn += int(k.sum())
        ctx.points_drawn = drawn
        self.draw_sprites(ctx, sprite_runs, limit)
        self.draw_chunks(ctx, whole, limit)  # the chunks drawn whole, and the quads, as in a full frame


class PyramidPass(Pass):
    """Levels 1..L-1 of the depth/thickness pyramid (level 0 is the G-buffer itself); level
    i is target f"level{i}", attachment "geo"."""

    name = "pyramid"

    def __init__(self, levels):
        self.levels = levels
        self.output = (f"level{levels - 1}", "geo")

    def params(self, config):
        # hidden taps count as coverage within thickness x the level's shell width, and the
        # shell widths follow r0, the reach and depth scaling (pyramid_frag.glsl, reference.downsample)
        return (self.levels, config.r0, config.radius_scale, config.thickness, config.depth_scaling)

    @staticmethod
    def spec(first: bool) -> ShaderSpec:
        inputs = ("src", "src_thick") if first else ("src",)
        return fullscreen_spec("pyramid", "pyramid_frag.glsl", inputs, (("VEC4", "out_geo"),),
                               (("FROM_GBUFFER", "1"),) if first else ())  # fmt: skip

    def run(self, ctx):
        inputs = {"src": ("gbuffer", "geo"), "src_thick": ("gbuffer", "thick")}
        for lvl in range(1, self.levels):
            t = ctx.target(f"level{lvl}", ctx.sizes[lvl], (("geo", "RGBA32F"),))
            ctx.draw_fullscreen(t, ctx.shader(self.spec(lvl == 1)), ctx.textures(inputs))
            inputs = {"src": (f"level{lvl}", "geo")}


def level_inputs(levels) -> dict:
    return {f"lvl{i}": (f"level{i}", "geo") for i in range(1, levels)}


def pointao_params(config: ChainConfig) -> tuple:
    return (config.levels, config.samples, config.r0, config.radius_scale, config.strength, config.thickness,
            config.depth_scaling, config.half_res_outer)  # fmt: skip


class OuterLevelsPass(FullscreenPass):
    """PointAO's far shells (levels 1..L-1) at half resolution, on the level-1 grid; see
    reference.outer_levels."""

    name = "pointao_outer"
    fragment = "pointao_frag.glsl"
    output = ("ao_outer", "ao")

    def __init__(self, levels):
        self.levels = levels

    def params(self, config):
        return pointao_params(config)

    def inputs(self):
        return {"lvl0": ("gbuffer", "geo"), "thick0": ("gbuffer", "thick"), **level_inputs(self.levels)}

    def variant(self):
        return "", (("OUTER_LEVELS", "1"),), shader_lib.far_shells_source(range(1, self.levels))

    def size(self, ctx):
        return ctx.sizes[1]


class PointAOPass(FullscreenPass):
    """PointAO at full resolution: every level, or (split) level 0 plus the upsampled outer
    levels."""

    name = "pointao"
    fragment = "pointao_frag.glsl"
    output = ("ao", "ao")
    ao = True

    def __init__(self, levels, split=False):
        self.levels = levels
        self.split = split and levels > 1

    def params(self, config):
        return pointao_params(config)

    def inputs(self):
        tex = {"lvl0": ("gbuffer", "geo"), "thick0": ("gbuffer", "thick")}
        if self.split:
            tex["outer_tex"] = OuterLevelsPass.output
        else:
            tex.update(level_inputs(self.levels))
        return tex

    def variant(self):
        if self.split:
            return "", (("SPLIT", "1"),), ""
        return "", (), shader_lib.far_shells_source(range(1, self.levels))


class GTAOPass(FullscreenPass):
    """Horizon-based GTAO at full resolution on the G-buffer (reference.gtao)."""

    name = "gtao"
    fragment = "gtao_frag.glsl"
    output = ("ao", "ao")
    ao = True

    def params(self, config):
        return pointao_params(config)

    def inputs(self):
        return {"geo0": ("gbuffer", "geo")}


class SSAOPass(FullscreenPass):
    """Crytek SSAO: one radius, a sphere kernel (reference.ssao)."""

    name = "ssao"
    fragment = "ssao_frag.glsl"
    output = ("ao", "ao")
    ao = True

    def params(self, config):
        return (config.samples, config.ssao_radius, config.ssao_strength)

    def inputs(self):
        return {"geo0": ("gbuffer", "geo")}


class BlurPass(FullscreenPass):
    """Depth- and normal-aware blur of the AO of ``source`` (reference.blur)."""

    name = "blur"
    fragment = "blur_frag.glsl"
    output = ("ao_blur", "ao")
    ao = True

    def __init__(self, source: Pass):
        self.source = source

    def inputs(self):
        return {"ao_tex": self.source.output, "thick0": ("gbuffer", "thick")}


class ShadePass(FullscreenPass):
    """Blinn-Phong shading of the G-buffer's colour, times the AO when there is one."""

    name = "shade"
    fragment = "shade_frag.glsl"
    out_var = "out_combined"
    output = ("combined", "combined")

    def __init__(self, ao_source: Pass | None):
        self.ao_source = ao_source

    def params(self, config):
        return (tuple(config.light_direction), config.ao_only, config.transparent, tuple(config.background))

    def inputs(self):
        tex = {"geo0": ("gbuffer", "geo"), "color_tex": ("gbuffer", "color")}
        if self.ao_source is not None:
            tex["ao_tex"] = self.ao_source.output
        return tex

    def variant(self):
        return ("_ao", (("USE_AO", "1"),), "") if self.ao_source is not None else ("", (), "")


class FurniturePass(Pass):
    """Scale bar and colour-map legend, drawn over the shaded image (furniture.py)."""

    name = "furniture"
    output = ShadePass.output

    def params(self, config):
        return (config.scale_bar, config.legend, config.units, tuple(config.furniture_color))

    def run(self, ctx):
        from . import furniture

        furniture.draw(ctx.targets["combined"], ctx.frame, ctx.config)
        ctx.draw_calls += 1


# the resolve's outputs: Combined, G-buffer-style geometry, AO
RESOLVE_LAYOUT = (
    ("combined", "RGBA32F", "VEC4", "out_combined"),
    ("geo", "RGBA32F", "VEC4", "out_geo"),
    ("ao", "RGBA32F", "VEC4", "out_ao"),
)
RESOLVED = attachments(RESOLVE_LAYOUT)


def resolve_spec(factor: int, use_ao: bool) -> ShaderSpec:
    """The anti-aliasing resolve (resolve_frag.glsl): factor x factor sub-pixels to one pixel."""
    inputs = ("combined_tex", "geo0") + (("ao_tex",) if use_ao else ())
    return fullscreen_spec(f"resolve{factor}", "resolve_frag.glsl", inputs, shader_outputs(RESOLVE_LAYOUT),
                           (("AA_FACTOR", str(int(factor))),) + ((("USE_AO", "1"),) if use_ao else ()))  # fmt: skip


def ao_is_visible(config: ChainConfig) -> bool:
    """False when the AO term is 1 everywhere by construction (Phong, strength 0, radius 0)."""
    if config.method in ("POINTAO", "GTAO"):
        return config.strength > 0 and config.radius_scale > 0
    if config.method == "SSAO":
        return config.ssao_strength > 0 and config.ssao_radius > 0
    return False


def contact_needed(frame: FrameInput) -> bool:
    """Whether some sphere may be drawn smaller than CONTACT_PX_HI px in radius (the only
    case where PointAO reads the contact term): the smallest radius at the far side of the
    bounding box, a bound that costs one pass over the radii per frame. False too when every
    batch has more than contact.MAX_POINTS points: their coefficients are 0, V = 1 exactly, so
    the contact variant of the G-buffer would only cost time (two attributes more per point)."""
    if not frame.point_count:
        return False
    if all(end - start > contact.MAX_POINTS for _, start, end in frame.batch_ranges if end > start):
        return False
    r_min = frame.min_radius
    coeff = frame.pixels_per_unit_coeff()
    if frame.ortho:
        return r_min * coeff < contract.CONTACT_PX_HI
    lo, hi = frame.box()
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    z_far = float(np.max(-(corners @ frame.view.T)[:, 2]))
    return z_far <= 0 or r_min * coeff / z_far < contract.CONTACT_PX_HI


def build_chain(config: ChainConfig, frame: FrameInput | None = None) -> list[Pass]:
    """Only the stages the settings call for: no AO stages when the AO term is 1 anyway,
    a pyramid with exactly the levels PointAO reads, the blur only when enabled."""
    pointao = config.method == "POINTAO" and ao_is_visible(config)
    use_contact = pointao and config.contact and (frame is None or contact_needed(frame))
    chain: list[Pass] = [GBufferPass(contact=use_contact, budget=config.point_budget)]
    ao: Pass | None = None
    if not ao_is_visible(config):
        pass
    elif config.method == "POINTAO":
        if config.levels > 1:
            chain.append(PyramidPass(config.levels))
        ao = PointAOPass(config.levels, split=config.half_res_outer)
        if ao.split:
            chain.append(OuterLevelsPass(config.levels))
    elif config.method == "GTAO":
        ao = GTAOPass()
    elif config.method == "SSAO":
        ao = SSAOPass()
    if ao is not None:
        chain.append(ao)
        if config.blur:
            ao = BlurPass(ao)
            chain.append(ao)
    chain.append(ShadePass(ao))
    if config.scale_bar or config.legend:
        chain.append(FurniturePass())
    return chain


# ----------------------------------------------------------------------------- renderer
class Renderer:
    """Runs the chain for a FrameInput and reads passes back. Call ``free()`` when done."""

    def __init__(self):
        self.targets: dict[str, Target] = {}
        self.shaders: dict[ShaderSpec, gpu.types.GPUShader] = {}
        self.point_batches: dict[object, PointBatch] = {}
        self.origin = np.zeros(3)
        self.point_count = 0
        self.surface_batch = None
        self._quad = None
        self._tri = None
        self.frame_ubo = None
        self.kernel_ubo = None
        self.chain: list[Pass] = []
        self.ran: list[str] = []  # the stages the last render() ran (the others were reused)
        self.stage_keys: dict[str, object] = {}
        self.geometry_key = None
        self.draw_calls = 0
        self.use_sprites = SPRITES
        self.occlusion = OCCLUSION
        self.chunks_drawn = self.chunks_total = 0  # spatial chunks in view / in all, last G-buffer
        self.points_drawn = 0  # points of the chunks in view (before occlusion culling) or the budget's, last G-buffer
        self.sprite_limit = 0.0  # side limit of the point sprites this render (0: quads only)
        self.full_size = (1, 1)
        self.sizes = [(1, 1)]
        self.tiles = 0  # tiles of the last render_passes (0: one pass)

    # -- resources -------------------------------------------------------------------
    def target(self, key, size, attachments, depth=False) -> Target:
        """The pooled target ``key``, made anew when its size or attachments change."""
        t = self.targets.get(key)
        if t is None or t.size != tuple(size) or t.attachments != tuple(attachments):
            t = Target(tuple(size), attachments, depth)
            self.targets[key] = t
        return t

    def shader(self, spec: ShaderSpec) -> gpu.types.GPUShader:
        """The shader of ``spec``, built the first time it is asked for."""
        sh = self.shaders.get(spec)
        if sh is None:
            sh = self.shaders[spec] = spec.build()
        return sh

    def texture(self, key: str, attachment: str) -> gpu.types.GPUTexture:
        return self.targets[key].texture(attachment)

    def textures(self, inputs: dict) -> dict:
        """Sampler name -> texture, for a pass's inputs (sampler name -> (target, attachment))."""
        return {name: self.texture(*src) for name, src in inputs.items()}

    @property
    def quad_batch(self):
        if self._quad is None:
            corners = np.array([(-1, -1), (1, -1), (-1, 1), (1, 1)], np.float32)
            self._quad = batch_for_shader(self.shader(impostor_spec(False, False)), "TRI_STRIP", {"corner": corners})
        return self._quad

    def draw_fullscreen(self, target: Target, shader, samplers: dict):
        """One full-screen triangle into ``target`` with ``samplers`` bound."""
        with target.fb.bind():
            gpu.state.viewport_set(0, 0, *target.size)
            shader.bind()
            self.bind_blocks(shader)
            for name, tex in samplers.items():
                bind_sampler(shader, name, tex)
            self.fullscreen(shader)

    def fullscreen(self, shader):
        if self._tri is None:
            pos = np.array([(-1, -1), (3, -1), (-1, 3)], np.float32)
            self._tri = batch_for_shader(shader, "TRIS", {"pos": pos})
        self._tri.draw(shader)
        self.draw_calls += 1

    def bind_blocks(self, shader):
        shader.uniform_block("frame", self.frame_ubo)
        shader.uniform_block("kernel", self.kernel_ubo)

    # -- upload ----------------------------------------------------------------------
    def upload(self, frame: FrameInput):
        """Scene data to the GPU. Each point batch is stored relative to its own rounded
        origin (subtracted in float64), drawn with its offset to the frame's origin, so a batch
        whose key did not change is kept as it is even when other batches move the bounds."""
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
            self.surface_batch = batch_for_shader(self.shader(SURFACE_SPEC), "TRIS", verts)

    # -- one frame -------------------------------------------------------------------
    def render(self, frame: FrameInput, config: ChainConfig, timing: bool = False, upload: bool = True,
               reuse: bool = True):  # fmt: skip
        """Run the chain; returns [(stage name, milliseconds)] for the stages that ran (GPU
        finished per stage when ``timing``).

        Stages whose inputs did not change since the last call on this renderer are reused:
        each stage's key is its input's key plus the settings it reads, so a change of
        strength re-runs the AO stage and what follows it, a camera move re-runs everything
        from the G-buffer on, and an unchanged redraw runs nothing. Geometry is uploaded
        only when ``frame.geometry_key`` changes. With ``reuse=False`` every stage runs."""
        config = config.clamped()
        self.sprite_limit = sprite_limit() if self.use_sprites else 0.0
        forget_bound_shader()
        if not reuse:
            self.stage_keys.clear()
        stages = []
        t0 = time.perf_counter()
        self.full_size = (frame.width, frame.height)
        self.sizes = ref.level_sizes(frame.width, frame.height, max(config.levels, 1))
        data = pack_frame(frame, config, self.sizes)
        kern = pack_kernel(config)
        if self.frame_ubo is None:
            self.frame_ubo = gpu.types.GPUUniformBuf(float_buffer(data))
            self.kernel_ubo = gpu.types.GPUUniformBuf(float_buffer(kern))
        else:
            self.frame_ubo.update(float_buffer(data))
            self.kernel_ubo.update(float_buffer(kern))
        if upload and frame.geometry_key != self.geometry_key:
            self.upload(frame)
            self.geometry_key = frame.geometry_key
            stages.append(("upload", (time.perf_counter() - t0) * 1e3))
        self.chain = build_chain(config, frame)
        self.frame, self.config = frame, config
        self.ran = []
        key: object = (self.geometry_key, frame.view_key(), self.sprite_limit)
        fresh = False
        for p in self.chain:
            key = (key, p.name, p.params(config))
            if not fresh and self.stage_keys.get(p.name) == key:
                continue  # output still valid
            fresh = True  # everything after a stage that ran must run too
            t0 = time.perf_counter()
            p.run(self)
            if timing:
                self.targets[p.output[0]].finish()
            stages.append((p.name, (time.perf_counter() - t0) * 1e3))
            self.stage_keys[p.name] = key
            self.ran.append(p.name)
        return stages

    def ao_output(self) -> tuple | None:
        """(target, attachment) of the AO pass of the last render, None without AO."""
        for p in reversed(self.chain):
            if p.ao:
                return p.output
        return None

    def read_passes(self, frame: FrameInput, names=("Combined", "AO", "Depth", "Normal"), factor: int = 1) -> dict:
        """Passes as float32 arrays, row 0 = bottom (Blender's render-result order).

        Depth is the view-space distance along the view axis (Blender's Z convention,
        1e10 on background); Normal is the world-space unit normal (0 on background). With
        ``factor`` > 1 the frame was rendered with factor x factor sub-pixels per pixel: the
        resolve stage filters them down on the GPU (resolve_frag.glsl) and only the image's
        own size is read back."""
        out = {}
        w, h = self.full_size[0] // factor, self.full_size[1] // factor
        ao = self.ao_output()
        if factor > 1:
            use_ao = ao is not None and "AO" in names
            self.resolve(factor, ao if use_ao else None)
            combined, geo_src, ao_src, thick = ("resolve", "combined"), ("resolve", "geo"), None, None
            ao_src = ("resolve", "ao") if use_ao else None
        else:
            combined, geo_src, ao_src, thick = ShadePass.output, ("gbuffer", "geo"), ao, ("gbuffer", "thick")
        if "Combined" in names:
            out["Combined"] = self.targets[combined[0]].read(combined[1], 4)
        geo = None
        if "Depth" in names or "Normal" in names:
            geo = self.targets[geo_src[0]].read(geo_src[1], 4)
            if thick is not None:  # + thickness, contact: the twin's layout
                geo = np.concatenate([geo, self.targets[thick[0]].read(thick[1], 2)], axis=-1)
        if "AO" in names:
            out["AO"] = self.targets[ao_src[0]].read(ao_src[1], 2)[..., 0] if ao_src else np.ones((h, w), np.float32)
        if "Depth" in names:
            out["Depth"] = np.where(geo[..., 1] > 0, geo[..., 0], contract.PASS_BACKGROUND_DEPTH).astype(np.float32)
        if "Normal" in names:
            out["Normal"] = world_normals(geo, frame.view)
        if geo is not None and thick is not None:
            out["_geo"] = geo
        return out

    def resolve(self, factor: int, ao: tuple | None) -> Target:
        """The image-size target "resolve" of the last render's sub-pixels filtered down
        (RESOLVED: Combined, G-buffer-style geometry (nearest depth, coverage, mean normal),
        AO); ``ao`` is the (target, attachment) of the AO to filter, None for none."""
        w, h = self.full_size[0] // factor, self.full_size[1] // factor
        t = self.target("resolve", (w, h), RESOLVED)
        inputs = {"combined_tex": ShadePass.output, "geo0": ("gbuffer", "geo")}
        if ao is not None:
            inputs["ao_tex"] = ao
        self.draw_fullscreen(t, self.shader(resolve_spec(factor, ao is not None)), self.textures(inputs))
        return t

    def free(self):
        """Release every GPU object this renderer made (call inside the GPU context)."""
        self.targets.clear()
        self.shaders.clear()
        self.stage_keys.clear()
        self.geometry_key = None
        self.point_batches = {}
        self.point_count = 0
        self.surface_batch = self._quad = self._tri = None
        self.frame_ubo = self.kernel_ubo = None
        self.chain = []


# ----------------------------------------------------------------------------- tiles
TILE_ALIGN = 128  # tile origins on multiples of this: the 4x4 rotation tile and every pyramid level line up


def frame_like(frame: FrameInput, width: int, height: int, proj: np.ndarray) -> FrameInput:
    """``frame`` with another image size and projection, sharing its geometry (and geometry
    key, so the upload cache holds) without filtering the points again."""
    out = FrameInput.__new__(FrameInput)
    out.__dict__.update(frame.__dict__)
    out.width, out.height, out.proj = width, height, proj
    return out


def tile_frame(frame: FrameInput, x0: int, y0: int, x1: int, y1: int) -> FrameInput:
    """The sub-frame of pixels [x0, x1) x [y0, y1) (row 0 = bottom): the same camera with the
    projection narrowed to that rectangle. Pixels per scene unit, hence z(P), stay those of
    the whole image, so AO reach does not change with the tiling."""
    w, h = frame.width, frame.height
    sx, sy = (x1 - x0) / w, (y1 - y0) / h
    cx, cy = (x0 + x1) / w - 1.0, (y0 + y1) / h - 1.0
    m = np.array([[1 / sx, 0, 0, -cx / sx], [0, 1 / sy, 0, -cy / sy], [0, 0, 1, 0], [0, 0, 0, 1]])
    return frame_like(frame, x1 - x0, y1 - y0, m @ frame.proj)


def render_tiled(renderer: Renderer, frame: FrameInput, config: ChainConfig, names, limit: int, margin: int = 256,
                 factor: int = 1, timing: bool = False, stages: list | None = None):  # fmt: skip
    """Render an image larger than the GPU's largest texture in tiles of at most ``limit``
    pixels a side, each with ``margin`` extra pixels around it so AO samples near a tile's
    edge see the same neighbours as in one big image; the margins are cut away. ``frame`` may
    be a supersampled frame (``factor`` sub-pixels per image pixel side): each tile is then
    resolved on the GPU and only image pixels are read back; tile edges fall on whole pixels.
    Returns the passes at the image size (row 0 = bottom). ``stages``, when given, receives
    [(stage, ms)] summed over the tiles, read-back included (GPU finished per stage when
    ``timing``); ``renderer.tiles`` is how many tiles there were."""
    align = TILE_ALIGN * factor  # a multiple of the pyramid's alignment and of whole pixels
    limit = max(align, limit // align * align)  # a tile is whole aligned blocks: its margin,
    margin = -(-max(0, margin) // align) * align  # the step and the margin again
    margin = min(margin, (limit - align) // 2 // align * align)
    step = limit - 2 * margin
    w, h = frame.width, frame.height
    out: dict = {}
    spent: dict = {}
    tiles = 0
    for y in range(0, h, step):
        for x in range(0, w, step):
            ex0, ey0 = max(0, x - margin), max(0, y - margin)
            ex1, ey1 = min(w, x + step + margin), min(h, y + step + margin)
            sub = tile_frame(frame, ex0, ey0, ex1, ey1)
            ran = renderer.render(sub, config, timing=timing, reuse=False)
            t0 = time.perf_counter()
            part = renderer.read_passes(sub, names, factor)
            for name, ms in ran + [("readback", (time.perf_counter() - t0) * 1e3)]:
                spent[name] = spent.get(name, 0.0) + ms
            tiles += 1
            for name, arr in part.items():
                if name.startswith("_"):
                    continue
                if name not in out:
                    out[name] = np.zeros((h // factor, w // factor) + arr.shape[2:], np.float32)
                xe, ye = min(x + step, w), min(y + step, h)
                f = factor
                out[name][y // f : ye // f, x // f : xe // f] = arr[(y - ey0) // f : (ye - ey0) // f,
                                                                     (x - ex0) // f : (xe - ex0) // f]  # fmt: skip
    if stages is not None:
        stages.extend(spent.items())
    renderer.tiles = tiles
    return out


# ----------------------------------------------------------------------------- anti-aliasing
# a supersampled frame of more sub-pixels than this is rendered in tiles (bounded memory: about
# 2.7 GB for 1920 x 1080 at 3 x 3, 18.7 million sub-pixels, in one pass on llvmpipe)
AA_TILE_PIXELS = 6144 * 6144
TILE_MARGIN = 256  # image pixels around a tile (in sub-pixels: times the anti-aliasing factor)


def supersampled(frame: FrameInput, factor: int) -> FrameInput:
    """The same camera and geometry at ``factor`` times the width and height: each pixel
    becomes factor x factor sub-pixels. The projection is in NDC, so it is unchanged; the
    geometry key is kept, so the upload cache still holds."""
    if factor <= 1:
        return frame
    return frame_like(frame, frame.width * factor, frame.height * factor, frame.proj)


def overlay_furniture(frame: FrameInput, config: ChainConfig, combined: np.ndarray) -> np.ndarray:
    """The scale bar and legend drawn over a finished Combined pass (row 0 = bottom) at the
    image's own size: once, not per tile, and at the pixel size the image has, not the
    sub-pixels'."""
    from . import furniture

    h, w = combined.shape[:2]
    canvas = Target.__new__(Target)  # a target around a texture that holds the image already
    canvas.size, canvas.depth = (w, h), None
    canvas.attachments, canvas.names = (("combined", "RGBA32F"),), ("combined",)
    canvas.textures = [gpu.types.GPUTexture((w, h), format="RGBA32F", data=float_buffer(combined))]
    canvas.fb = gpu.types.GPUFrameBuffer(color_slots=tuple(canvas.textures))
    try:
        furniture.draw(canvas, frame, config)
        return canvas.read("combined", 4)
    finally:
        canvas.fb = canvas.textures = None


def render_passes(renderer: Renderer, frame: FrameInput, config: ChainConfig, names, limit: int,
                  timing: bool = False) -> tuple[dict, list]:  # fmt: skip
    """A final render's passes at the frame's size and its [(stage, ms)]: supersampled by
    ``config.antialias`` (sub-pixels per side) and resolved on the GPU, in tiles when the
    supersampled image is wider or taller than the GPU's largest texture ``limit`` or has more
    than AA_TILE_PIXELS sub-pixels; a tile's margin is TILE_MARGIN image pixels. The AO reach
    is in scene units, so it does not change with the sub-pixel size. Figure furniture is drawn
    last, on the image at its own size."""
    factor = config.clamped().antialias
    big = supersampled(frame, factor)
    tiled = max(big.width, big.height) > limit or big.width * big.height > AA_TILE_PIXELS
    # tiles of at most AA_TILE_PIXELS, square, as large as the GPU allows
    tile = min(limit, int(np.sqrt(AA_TILE_PIXELS)))
    furnish = (factor > 1 or tiled) and bool(config.scale_bar or config.legend) and "Combined" in names
    run_config = dataclasses.replace(config, point_budget=0)  # a final render draws every point
    if furnish:
        run_config = dataclasses.replace(run_config, scale_bar=False, legend=None)
    t0 = time.perf_counter()
    renderer.tiles = 0  # one pass; render_tiled sets how many tiles
    if tiled:  # [(stage, ms summed over the tiles)]
        stages = []
        passes = render_tiled(renderer, big, run_config, names, tile, margin=TILE_MARGIN * factor, factor=factor,
                              timing=timing, stages=stages)  # fmt: skip
    else:
        stages = renderer.render(big, run_config, timing=timing, reuse=False)
        t0 = time.perf_counter()
        passes = renderer.read_passes(big, names, factor)  # resolved on the GPU when factor > 1
        stages.append(("readback", (time.perf_counter() - t0) * 1e3))
    if furnish:
        t0 = time.perf_counter()
        passes["Combined"] = overlay_furniture(frame, config, passes["Combined"])
        stages.append(("furniture", (time.perf_counter() - t0) * 1e3))
    return passes, stages
