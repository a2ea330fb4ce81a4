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

from ..core import contract
from ..core import reference as ref
from ..core.frame import ChainConfig, FrameInput
from . import readback
from .geometry import SceneGeometry
from .occupancy import GridTexture
from .passes import CULL_SPRITES, OCCLUSION, SURFACE_SPEC, Pass, build_chain, impostor_spec
from .shader_lib import SPRITES, ShaderCache, ShaderSpec, bind_sampler, forget_bound_shader, sprite_limit
from .targets import Target, TargetPool, float_buffer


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
    grid, grid_size = np.zeros((4, 4)), (0.0, 0.0, 0.0, 0.0)  # read only by the OCCUPANCY variants
    if p.occupancy is not None:  # (grid (nz, ny, nx), view -> voxel, 1 / voxel size) of ao_params' build
        cells, view_to_voxel, inv_h = p.occupancy
        grid, grid_size = view_to_voxel, tuple(float(n) for n in cells.shape[::-1]) + (inv_h,)
    put(out, "grid", grid)
    put(out, "grid_size", grid_size)
    return out


def pack_kernel(config: ChainConfig) -> np.ndarray:
    """SSAO's sample offsets (PointAO and GTAO make their directions in the shader)."""
    out = np.zeros(contract.KERNEL_FLOATS, np.float32)
    if config.method == "SSAO":
        v = np.zeros((contract.MAX_LEVELS * contract.MAX_SAMPLES, 4))  # [level * MAX_SAMPLES + sample]
        v[: config.samples, :3] = ref.ssao_kernel(config.samples)
        contract.put(out, "v", v, contract.KERNEL_OFFSETS)
    return out


# ----------------------------------------------------------------------------- renderer
class Renderer:
    """Runs the chain for a FrameInput and reads passes back. Call ``free()`` when done."""

    def __init__(self):
        self.targets = TargetPool()
        self.shaders = ShaderCache()
        self.geometry = SceneGeometry()
        self.notify = None  # callable(text) told of slow CPU work before it starts (the render engine's status)
        self._quad = None
        self._tri = None
        self._unbind = None
        self.frame_ubo = None
        self.kernel_ubo = None
        self.chain: list[Pass] = []
        self.ran: list[str] = []  # the stages the last render() ran (the others were reused)
        self.stage_keys: dict[str, object] = {}
        self.geometry_key = None
        self.draw_calls = 0
        self.use_sprites = SPRITES
        self.occlusion = OCCLUSION
        self.cull_sprites = CULL_SPRITES  # with occlusion culling, each sprite against the depth tiles too
        self.chunks_drawn = self.chunks_total = 0  # spatial chunks in view / in all, last G-buffer
        self.points_drawn = 0  # points of the chunks in view (before occlusion culling) or the budget's, last G-buffer
        self.sprite_limit = 0.0  # side limit of the point sprites this render (0: quads only)
        self.full_size = (1, 1)
        self.sizes = [(1, 1)]
        self.tiles = 0  # tiles of the last render_passes (0: one pass)
        self.released = False  # the last render freed its targets as it went (render(release=...))
        self.grid = GridTexture()  # PointAO's occupancy grid, built on first use per geometry

    # -- what the passes reach through ctx -------------------------------------------
    def target(self, key, size, attachments, depth=False) -> Target:
        return self.targets.get_target(key, size, attachments, depth)

    def shader(self, spec: ShaderSpec) -> gpu.types.GPUShader:
        return self.shaders.shader(spec)

    def texture(self, key: str, attachment: str) -> gpu.types.GPUTexture:
        return self.targets.texture(key, attachment)

    def textures(self, inputs: dict) -> dict:
        return self.targets.textures(inputs)

    @property
    def point_batches(self) -> dict:
        return self.geometry.point_batches

    @property
    def point_count(self) -> int:
        return self.geometry.point_count

    @property
    def surface_batch(self):
        return self.geometry.surface_batch

    @property
    def origin(self) -> np.ndarray:
        return self.geometry.origin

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

    def upload(self, frame: FrameInput):
        """Scene data to the GPU (SceneGeometry.upload)."""
        self.geometry.upload(frame, self.shader(SURFACE_SPEC))

    # -- one frame -------------------------------------------------------------------
    def render(
        self,
        frame: FrameInput,
        config: ChainConfig,
        timing: bool = False,
        upload: bool = True,
        reuse: bool = True,
        release: int = 0,
    ):
        """Run the chain; returns [(stage name, milliseconds)] for the stages that ran (GPU
        finished per stage when ``timing``).

        With ``release`` (final renders, one frame at a time: the anti-aliasing factor of the
        read_passes that follows) a target or attachment is freed as soon as no later stage
        reads it and that read back does not (release_targets), so the stages' targets are not
        all held at once; the stages whose output was freed, or partly, run again in a later
        render.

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
        if self.chain and getattr(self.chain[0], "contact", False):
            # the contact term's CPU work, once per point set, as a stage of its own (not the G-buffer's)
            pending = self.geometry.contact_pending()
            if pending:
                if self.notify is not None:
                    self.notify(f"sphere contact of {pending:,} points (once per point set, about 30 us a point)")
                t0 = time.perf_counter()
                self.geometry.prepare_contact()
                stages.append(("contact", (time.perf_counter() - t0) * 1e3))
        self.frame, self.config = frame, config
        self.released = bool(release)  # the resolve frees the sub-pixel targets once it has read them
        self.ran = []
        key: object = (self.geometry_key, frame.view_key(), self.sprite_limit)
        fresh = False
        for i, p in enumerate(self.chain):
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
            if release:
                self.release_targets(self.chain[i + 1 :], readback.read_back(self, release))
        return stages

    def release_targets(self, later, keep) -> None:
        """Free the targets, and the attachments of a target (the G-buffer's depth once drawn,
        its thickness after the blur, ...), that neither the passes ``later`` read nor the read
        back (``keep``: (target, attachment) pairs); the stages whose output is freed, or
        partly, no longer count as done."""
        needed = set(keep)
        for p in later:
            needed |= p.reads()
        freed = False
        for key, t in list(self.targets.items()):
            used = {a for k, a in needed if k == key}
            if not used:
                del self.targets[key]
                freed = True
            else:
                unused = [a for a in t.names if a not in used and t.texture(a) is not None]
                unused += ["depth"] if t.depth is not None else []  # only the G-buffer's drawing tests depth
                t.drop(unused)
                freed |= bool(unused)
        if freed:
            self.unbind_textures()
        self.forget_freed_stages()

    def drop_targets(self, keys) -> None:
        """Free these targets now (the resolve of a released final render, once it has read
        them); the stages that made them no longer count as done."""
        freed = False
        for key in list(keys):
            freed |= self.targets.pop(key, None) is not None
        if freed:
            self.unbind_textures()
            self.forget_freed_stages()

    def forget_freed_stages(self) -> None:
        done = {p.name for p in self.chain if p.output[0] in self.targets and not self.targets[p.output[0]].partial}
        for name in [n for n in self.stage_keys if n not in done]:
            del self.stage_keys[name]

    def unbind_textures(self) -> None:
        """One draw without textures into a 1 x 1 target: the driver holds on to the textures
        the last draw sampled until another draw binds others, so a freed target's memory
        would come back only after the next stage had made its own (measured: 0.28 GB above the
        targets' peak at 5760 x 3240)."""
        sh = gpu.shader.from_builtin("UNIFORM_COLOR")
        if self._unbind is None:
            tri = [(-1.0, -1.0, 0.0), (3.0, -1.0, 0.0), (-1.0, 3.0, 0.0)]
            self._unbind = (Target((1, 1), (("x", "RGBA16F"),)), batch_for_shader(sh, "TRIS", {"pos": tri}))
        target, batch = self._unbind
        with target.fb.bind():
            gpu.state.viewport_set(0, 0, 1, 1)
            sh.bind()
            sh.uniform_float("color", (0.0, 0.0, 0.0, 0.0))
            batch.draw(sh)

    def ao_output(self) -> tuple | None:
        """(target, attachment) of the AO pass of the last render, None without AO."""
        for p in reversed(self.chain):
            if p.ao:
                return p.output
        return None

    def read_passes(self, frame: FrameInput, names=("Combined", "AO", "Depth", "Normal"), factor: int = 1) -> dict:
        """The last frame's passes in Blender's conventions (readback.read_passes)."""
        return readback.read_passes(self, frame, names, factor)

    def free(self):
        """Release every GPU object this renderer made (call inside the GPU context)."""
        self.targets.clear()
        self.shaders.clear()
        self.stage_keys.clear()
        self.geometry_key = None
        self.geometry.free()
        self._quad = self._tri = self._unbind = None
        self.frame_ubo = self.kernel_ubo = None
        self.grid.free()
        self.chain = []


# ----------------------------------------------------------------------------- tiles
TILE_ALIGN = 128  # tile origins on multiples of this: the 4x4 rotation tile and every pyramid level line up


def frame_like(frame: FrameInput, width: int, height: int, proj: np.ndarray) -> FrameInput:
    """``frame`` with another image size and projection, sharing its geometry (and geometry
    key, so the upload cache holds) without filtering the points again (FrameInput.with_camera)."""
    return frame.with_camera(width, height, frame.view, proj, frame.near, frame.far, frame.ortho)


def tile_frame(frame: FrameInput, x0: int, y0: int, x1: int, y1: int) -> FrameInput:
    """The sub-frame of pixels [x0, x1) x [y0, y1) (row 0 = bottom): the same camera with the
    projection narrowed to that rectangle. Pixels per scene unit, hence z(P), stay those of
    the whole image, so AO reach does not change with the tiling."""
    w, h = frame.width, frame.height
    sx, sy = (x1 - x0) / w, (y1 - y0) / h
    cx, cy = (x0 + x1) / w - 1.0, (y0 + y1) / h - 1.0
    m = np.array([[1 / sx, 0, 0, -cx / sx], [0, 1 / sy, 0, -cy / sy], [0, 0, 1, 0], [0, 0, 0, 1]])
    return frame_like(frame, x1 - x0, y1 - y0, m @ frame.proj)


def render_tiled(
    renderer: Renderer,
    frame: FrameInput,
    config: ChainConfig,
    names,
    limit: int,
    margin: int = 256,
    factor: int = 1,
    timing: bool = False,
    stages: list | None = None,
):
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
            ran = renderer.render(sub, config, timing=timing, reuse=False, release=factor)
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
                out[name][y // f : ye // f, x // f : xe // f] = arr[
                    (y - ey0) // f : (ye - ey0) // f, (x - ex0) // f : (xe - ex0) // f
                ]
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


def render_passes(
    renderer: Renderer, frame: FrameInput, config: ChainConfig, names, limit: int, timing: bool = False
) -> tuple[dict, list]:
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
        passes = render_tiled(
            renderer,
            big,
            run_config,
            names,
            tile,
            margin=TILE_MARGIN * factor,
            factor=factor,
            timing=timing,
            stages=stages,
        )
    else:
        stages = renderer.render(big, run_config, timing=timing, reuse=False, release=factor)
        t0 = time.perf_counter()
        passes = renderer.read_passes(big, names, factor)  # resolved on the GPU when factor > 1
        stages.append(("readback", (time.perf_counter() - t0) * 1e3))
    if furnish:
        t0 = time.perf_counter()
        passes["Combined"] = overlay_furniture(frame, config, passes["Combined"])
        stages.append(("furniture", (time.perf_counter() - t0) * 1e3))
    return passes, stages
