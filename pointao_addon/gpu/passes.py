"""The stages of the chain. Each pass declares its shader variant (a ShaderSpec), the
settings its output depends on (params), its inputs as (target, attachment) and its output;
build_chain picks only the passes a frame's settings call for."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import gpu
import numpy as np

from ..core import contact, contract
from ..core.budget import budget_counts, budget_floor, budget_growth
from ..core.frame import ChainConfig, FrameInput, ao_is_visible, occupancy_used
from ..core.reference import film_taps, film_width
from . import shader_lib
from .shader_lib import ShaderSpec, bind_sampler
from .targets import attachments, shader_outputs

if TYPE_CHECKING:
    from .chain import Renderer

# The G-buffer's attachments (gbuffer_*_frag.glsl outputs, in order): linear colour; view
# depth z, coverage, octahedral normal; thickness (sphere diameter, SURFACE_MARK on faces)
# and contact visibility.
# (attachment, texture format, GLSL output type, GLSL output variable)
GBUFFER_LAYOUT = (
    ("color", "RGBA16F", "VEC4", "out_color"),
    ("geo", "RGBA32F", "VEC4", "out_geo"),
    ("thick", "RG32F", "VEC2", "out_thick"),
)


GBUFFER = attachments(GBUFFER_LAYOUT)


GBUFFER_OUTPUTS = shader_outputs(GBUFFER_LAYOUT)


def impostor_spec(sprite: bool, with_contact: bool) -> ShaderSpec:
    """The G-buffer's sphere impostors: point sprites (attributes from the vertex buffer) or
    instanced quads (from textures by gl_InstanceID); the same fragment shader."""
    flat = (("VEC4", "v_sphere"), ("VEC3", "v_color"))
    contact_in = (("VEC4", "contact_a"), ("VEC4", "contact_b")) if with_contact else ()
    if with_contact:
        flat += (("VEC4", "v_contact_a"), ("VEC4", "v_contact_b"))
    kind = "sprites" if sprite else "points"
    if sprite:
        stage = dict(
            vertex_in=(("VEC4", "pos_r"), ("VEC4", "col")) + contact_in,
            flat=flat + (("VEC4", "v_pixel"),),
            samplers=(("FLOAT_2D", "hiz_tex"),),  # the depth tiles per-sphere culling reads (cull_tiles)
            push=(
                ("VEC3", "batch_offset"),
                ("FLOAT", "sprite_limit"),
                ("FLOAT", "radius_scale"),
                ("INT", "cull_tiles"),
            ),
        )
    else:
        samplers = (("FLOAT_2D", "points_tex"), ("FLOAT_2D", "colors_tex"))
        stage = dict(
            vertex_in=(("VEC2", "corner"),),
            smooth=(("VEC3", "v_q"),),
            flat=flat,
            samplers=samplers + tuple(("FLOAT_2D", name) for _, name in contact_in),
            push=(("INT", "tex_width"), ("INT", "first_point"), ("VEC3", "batch_offset"), ("FLOAT", "sprite_limit")),
        )
    return ShaderSpec(
        f"{kind}_contact" if with_contact else kind,
        "gbuffer_points_frag.glsl",
        vertex=f"gbuffer_{kind}_vert.glsl",
        outputs=GBUFFER_OUTPUTS,
        defines=(SPRITE_CULL_DEFINES if sprite else ()) + ((("CONTACT", "1"),) if with_contact else ()),
        depth_write=True,
        **stage,
    )


SURFACE_SPEC = ShaderSpec(
    "surface",
    "gbuffer_surface_frag.glsl",
    vertex="gbuffer_surface_vert.glsl",
    vertex_in=(("VEC3", "pos"), ("VEC3", "nor"), ("VEC4", "col")),
    smooth=(("VEC3", "v_pos"), ("VEC3", "v_nor"), ("VEC4", "v_color")),
    outputs=GBUFFER_OUTPUTS,
    depth_write=True,
)


def fullscreen_spec(name: str, fragment: str, inputs, outputs=(("VEC4", "out_ao"),), defines=(), frag_prefix=""):
    """A stage that shades every pixel of a target from the textures ``inputs`` names."""
    return ShaderSpec(
        name,
        fragment,
        samplers=tuple(("FLOAT_2D", s) for s in inputs),
        outputs=tuple(outputs),
        defines=tuple(defines),
        frag_prefix=frag_prefix,
    )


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

    def reads(self) -> set:
        """The (target, attachment) pairs this pass samples."""
        return set()

    def run(self, ctx: Renderer):
        raise NotImplementedError


class FullscreenPass(Pass):
    """A stage that draws one full-screen triangle into one RGBA32F texture. Subclasses
    declare the fragment stage, ``inputs()`` (sampler name -> (target, attachment)) and
    ``output``; the shader variant follows from them (``spec``)."""

    fragment = ""
    out_var = "out_ao"
    out_format = "RGBA32F"

    def inputs(self) -> dict:
        raise NotImplementedError

    def reads(self) -> set:
        return set(self.inputs().values())

    def variant(self) -> tuple:
        """(name suffix, defines, fragment prefix) of this pass's shader variant."""
        return "", (), ""

    def spec(self) -> ShaderSpec:
        suffix, defines, prefix = self.variant()
        return fullscreen_spec(
            self.name + suffix, self.fragment, self.inputs(), (("VEC4", self.out_var),), defines, prefix
        )

    def size(self, ctx) -> tuple:
        return ctx.full_size

    def run(self, ctx):
        key, attachment = self.output
        t = ctx.target(key, self.size(ctx), ((attachment, self.out_format),))
        ctx.draw_fullscreen(t, ctx.shader(self.spec()), ctx.textures(self.inputs()))


OCCLUSION = True  # occlusion culling of chunks (Renderer.occlusion)


CULL_SPRITES = True  # and of each sprite in the later rounds, on the GPU (Renderer.cull_sprites)


OCCLUSION_ROUNDS = 10  # groups of chunks, nearest first, with a depth read back between them (3.5M argon atoms


# at 1080p in 900 chunks, 8 px tiles: 5 rounds drew 645, 8 rounds 565, 12 rounds 525)
OCCLUSION_MIN_POINTS = 16 * 32768  # fewer points in view: seldom much hidden, and the read backs cost (measured


# with 32768-point chunks: 8 chunks of 100,000 points, none hidden, 3-6 % slower with the read backs)
OCCLUSION_TILE = 8  # pixels a side of the read-back depth's tiles (their farthest depth; 16 before: 669 chunks


# drawn of 900 against 645 at 5 rounds, fewer where a chunk's rectangle reaches the background)
OCCLUSION_EPS = 1e-5  # relative to depth: float32 rounding of a fragment's depth, with room


CULL_SPAN = 4  # depth tiles a side a sprite's box may touch to be tested on its own (larger ones are drawn)


SPRITE_CULL_DEFINES = (
    ("SPRITE", "1"),
    ("OCCLUSION_TILE", str(OCCLUSION_TILE)),
    ("OCCLUSION_EPS", repr(OCCLUSION_EPS)),
    ("CULL_SPAN", str(CULL_SPAN)),
)


OCCLUSION_SPEC = fullscreen_spec(
    "occlusion_tiles",
    "occlusion_tiles_frag.glsl",
    ("geo",),
    (("VEC4", "out_tile"),),
    (("OCCLUSION_TILE", str(OCCLUSION_TILE)),),
)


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
        self.hiz = None  # the depth tiles of what is drawn so far, for the sprites' own test (or None)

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
        none of its fragments could pass the depth test. With ``ctx.cull_sprites`` the sprites
        of those later groups are tested the same way one by one, on the GPU, against the
        depth tiles bound as ``hiz`` (gbuffer_sprites_vert.glsl)."""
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
        if self.budget and in_view > self.budget and limit > 0:  # (quads only: every point, as before)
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
        self.hiz = None
        while todo:
            group, todo = todo[:group_size], todo[group_size:]
            masks = [np.zeros(len(v), bool) for _, _, v, _ in plans]
            for _, k, c in group:
                masks[k][c] = True
            self.draw_chunks(
                ctx, [(b, tuple(o), m, q & m) for (b, o, _, q), m in zip(plans, masks, strict=True)], limit
            )
            if todo:
                tiles = depth_tiles(ctx)
                self.hiz = ctx.texture("occlusion_tiles", "tile") if ctx.cull_sprites else None
                kept = []
                for item in todo:
                    x0, y0, x1, y1 = screens[item[1]][item[2]] // OCCLUSION_TILE
                    if not tiles[y0 : y1 + 1, x0 : x1 + 1].max() < item[0] * (1 - OCCLUSION_EPS):
                        kept.append(item)
                ctx.chunks_drawn -= len(todo) - len(kept)
                todo = kept
        self.hiz = None

    def draw_chunks(self, ctx, plans, limit):
        """Sprites for the chunks of each (batch, offset, sprite mask, quad mask), then quads."""
        sprite_runs = [
            (b.batch(self.contact), o, [(f, n, 1.0) for f, n in b.runs(m)])
            for b, o, m, _ in plans
            if limit > 0 and m.any()
        ]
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
        sh.uniform_int("cull_tiles", 0 if self.hiz is None else 1)
        bind_sampler(sh, "hiz_tex", self.hiz if self.hiz is not None else shader_lib.dummy_texture())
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
        budget_growth so that they cover what all of its points covered ((n / k)^(1/D), D the
        chunk's dimension: 3 for a volume, 2 for a surface such as a LIDaR scan, 1 for a line;
        PointBatch.chunk_shape); no chunk thinned beyond its budget_floor (a line of touching
        spheres not at all). Chunks that may hold spheres too large for a sprite (near the eye),
        or whose grown sprites would be, are drawn whole as in a full frame. No occlusion culling
        (the budget bounds the cost). The AO reach is the frame's, whatever is drawn."""
        counts = [np.diff(b.starts)[v] for b, _, v, _ in plans]
        # chunks that may hold spheres too large for a sprite are drawn whole (area inf)
        areas = [np.where(q[v], np.inf, b.chunk_areas(ctx.frame, o)[v]) for b, o, v, q in plans]
        shapes = [tuple(x[v] for x in b.chunk_shape()) for b, _, v, _ in plans]
        floors = [budget_floor(c, *shape) for c, shape in zip(counts, shapes, strict=True)]
        keep = np.split(
            budget_counts(np.concatenate(counts), np.concatenate(areas), self.budget, np.concatenate(floors)),
            np.cumsum([len(c) for c in counts])[:-1],
        )
        sprite_runs, whole = [], []
        drawn = 0
        for (b, offset, visible, quads), n, k, shape in zip(plans, counts, keep, shapes, strict=True):
            chunks = np.flatnonzero(visible)
            grow = budget_growth(n, k, *shape)
            if limit > 0:  # a grown sprite must stay within the limit, else its chunk is drawn whole
                bound = b.chunk_views(ctx.frame, offset)[1][chunks]
                fits = bound * grow <= 0.9 * limit
                k, grow = np.where(fits, k, n), np.where(fits, grow, 1.0)
            thinned = np.zeros(len(visible), bool)
            thinned[chunks[k < n]] = True
            whole.append((b, tuple(offset), visible & ~thinned, quads & visible))
            runs = [
                (int(b.starts[c]), int(m), float(g))
                for c, m, g, t in zip(chunks, k, grow, k < n, strict=True)
                if t and m > 0
            ]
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
        return fullscreen_spec(
            "pyramid", "pyramid_frag.glsl", inputs, (("VEC4", "out_geo"),), (("FROM_GBUFFER", "1"),) if first else ()
        )

    def reads(self):
        return {("gbuffer", "geo"), ("gbuffer", "thick")}

    def run(self, ctx):
        inputs = {"src": ("gbuffer", "geo"), "src_thick": ("gbuffer", "thick")}
        for lvl in range(1, self.levels):
            t = ctx.target(f"level{lvl}", ctx.sizes[lvl], (("geo", "RGBA32F"),))
            ctx.draw_fullscreen(t, ctx.shader(self.spec(lvl == 1)), ctx.textures(inputs))
            inputs = {"src": (f"level{lvl}", "geo")}


def level_inputs(levels) -> dict:
    return {f"lvl{i}": (f"level{i}", "geo") for i in range(1, levels)}


def pointao_params(config: ChainConfig) -> tuple:
    return (
        config.levels,
        config.samples,
        config.r0,
        config.radius_scale,
        config.strength,
        config.thickness,
        config.depth_scaling,
        config.half_res_outer,
        config.occupancy,
    )


class OccupancyReader:
    """A PointAO pass that reads the far shells: with ``grid`` set, its shader variant has the
    occupancy grid (OCCUPANCY, a FLOAT_3D sampler) and it binds the renderer's grid texture."""

    grid = False

    def spec(self) -> ShaderSpec:
        base = super().spec()
        if not self.grid:
            return base
        return dataclasses.replace(
            base,
            name=base.name + "_occ",
            samplers=base.samplers + (("FLOAT_3D", "occupancy_tex"),),
            defines=base.defines + (("OCCUPANCY", "1"),),
        )

    def run(self, ctx):
        if not self.grid:
            return super().run(ctx)
        key, attachment = self.output
        t = ctx.target(key, self.size(ctx), ((attachment, "RGBA32F"),))
        samplers = ctx.textures(self.inputs())
        samplers["occupancy_tex"] = ctx.grid.get(ctx.frame)
        ctx.draw_fullscreen(t, ctx.shader(self.spec()), samplers)


class OuterLevelsPass(OccupancyReader, FullscreenPass):
    """PointAO's far shells (levels 1..L-1) at half resolution, on the level-1 grid; see
    reference.outer_levels."""

    name = "pointao_outer"
    fragment = "pointao_frag.glsl"
    output = ("ao_outer", "ao")

    def __init__(self, levels, grid=False):
        self.levels = levels
        self.grid = grid

    def params(self, config):
        return pointao_params(config)

    def inputs(self):
        return {"lvl0": ("gbuffer", "geo"), "thick0": ("gbuffer", "thick"), **level_inputs(self.levels)}

    def variant(self):
        return "", (("OUTER_LEVELS", "1"),), shader_lib.far_shells_source(range(1, self.levels))

    def size(self, ctx):
        return ctx.sizes[1]


# The AO stages and the blur write the AO alone (.x: what the blur, shade, the resolve and the AO
# pass read; depth and normal come from the G-buffer): one float32 channel, not four (12 bytes a
# sub-pixel less each: 0.22 GB at 5760 x 3240)
AO_FORMAT = "R32F"


class PointAOPass(OccupancyReader, FullscreenPass):
    """PointAO at full resolution: every level, or (split) level 0 plus the upsampled outer
    levels."""

    name = "pointao"
    fragment = "pointao_frag.glsl"
    output = ("ao", "ao")
    ao = True
    out_format = AO_FORMAT

    def __init__(self, levels, split=False, grid=False):
        self.levels = levels
        self.split = split and levels > 1
        self.grid = grid and levels > 1  # split too: the near shell dims the stretches hidden behind fronts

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


class GeometryAOPass(FullscreenPass):
    """An AO method at full resolution that reads only the G-buffer's geometry."""

    output = ("ao", "ao")
    ao = True
    out_format = AO_FORMAT

    def inputs(self):
        return {"geo0": ("gbuffer", "geo")}


class GTAOPass(GeometryAOPass):
    """Horizon-based GTAO (reference.gtao), with PointAO's AO distance."""

    name = "gtao"
    fragment = "gtao_frag.glsl"

    def params(self, config):
        return pointao_params(config)


class SSAOPass(GeometryAOPass):
    """Crytek SSAO: one radius, a sphere kernel (reference.ssao)."""

    name = "ssao"
    fragment = "ssao_frag.glsl"

    def params(self, config):
        return (config.samples, config.ssao_radius, config.ssao_strength)


class BlurPass(FullscreenPass):
    """Depth- and normal-aware blur of the AO of ``source`` (reference.blur)."""

    name = "blur"
    fragment = "blur_frag.glsl"
    output = ("ao_blur", "ao")
    ao = True
    out_format = AO_FORMAT

    def __init__(self, source: Pass):
        self.source = source

    def inputs(self):
        return {"ao_tex": self.source.output, "geo0": ("gbuffer", "geo"), "thick0": ("gbuffer", "thick")}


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

    def reads(self):
        return {self.output}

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
# the pixel filter's first half (rows of sub-pixels filtered along x): Combined, AO
FILM_ROWS_LAYOUT = (
    ("combined", "RGBA32F", "VEC4", "out_combined"),
    ("ao", "R32F", "VEC4", "out_ao"),
)


RESOLVED = attachments(RESOLVE_LAYOUT)
FILM_ROWS = attachments(FILM_ROWS_LAYOUT)


def film_prefix(factor: int, filter_size: float) -> str:
    """The pixel filter's taps as GLSL constants (reference.film_taps of the Filter Size):
    FILM_REACH, FILM_TAPS and the weights FILM_W."""
    reach, w = film_taps(factor, film_width(filter_size))
    values = ", ".join(repr(float(v)) for v in w)
    head = f"#define FILM_REACH {reach}\n#define FILM_TAPS {len(w)}\n"
    return head + f"const float FILM_W[{len(w)}] = float[{len(w)}]({values});\n"


def film_rows_spec(factor: int, filter_size: float, use_ao: bool) -> ShaderSpec:
    """The pixel filter along x (resolve_frag.glsl with FILM_ROWS): sub-pixel columns to image
    columns."""
    inputs = ("combined_tex",) + (("ao_tex",) if use_ao else ())
    return fullscreen_spec(
        f"film_rows{factor}",
        "resolve_frag.glsl",
        inputs,
        shader_outputs(FILM_ROWS_LAYOUT),
        (("AA_FACTOR", str(int(factor))), ("FILM_ROWS", "1"), ("FILM_COLOR", "combined_tex"))
        + ((("FILM_AO", "ao_tex"),) if use_ao else ()),
        film_prefix(factor, filter_size),
    )


def resolve_spec(factor: int, filter_size: float) -> ShaderSpec:
    """The anti-aliasing resolve (resolve_frag.glsl): the pixel filter along y over the
    filtered rows, and each pixel's own factor x factor sub-pixels' depth and normal."""
    return fullscreen_spec(
        f"resolve{factor}",
        "resolve_frag.glsl",
        ("rows_combined", "rows_ao", "geo0"),
        shader_outputs(RESOLVE_LAYOUT),
        (("AA_FACTOR", str(int(factor))), ("FILM_COLOR", "rows_combined"), ("FILM_AO", "rows_ao")),
        film_prefix(factor, filter_size),
    )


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
        grid = occupancy_used(config, frame)
        ao = PointAOPass(config.levels, split=config.half_res_outer, grid=grid)
        if ao.split:
            chain.append(OuterLevelsPass(config.levels, grid=grid))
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
