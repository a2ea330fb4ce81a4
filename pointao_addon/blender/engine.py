"""The PointAO render engine: final renders (F12, ``blender -b``, the bpy module) and the
viewport's Rendered mode, both through the same pass chain."""

from __future__ import annotations

import time
import weakref
from contextlib import contextmanager
from dataclasses import dataclass, replace

import bpy
import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from ..core.frame import (
    PREVIEW_POINTS_PER_PIXEL,
    ChainConfig,
    FrameInput,
    preview_budget,
    preview_config,
    refine_budget,
)
from ..core.settings import METHODS
from ..gpu.chain import Renderer, render_passes
from .scene_data import bump_versions, frame_from_scene, frame_from_view, render_size

ENGINE_ID = "POINTAO"
REFINE_DELAY = 0.1  # seconds the view must be still before the full-quality redraw
# PREVIEW_POINTS_PER_PIXEL (imported above): points per pixel of the navigating (half-size) frame at most,
# a global of this module too so that benchmarks/viewport.py --variants can set it (0: only the user's budget)
PASSES = (  # name, channels, channel ids, type, the view layer switch that asks for it
    ("AO", 1, "X", "VALUE", "use_pass_ambient_occlusion"),
    ("Depth", 1, "Z", "VALUE", "use_pass_z"),
    ("Normal", 3, "XYZ", "VECTOR", "use_pass_normal"),
)


def wanted_passes(view_layer) -> tuple[str, ...]:
    """Combined plus the passes the view layer has switched on: nobody reads the others,
    so they are neither registered nor read back."""
    return ("Combined",) + tuple(p[0] for p in PASSES if getattr(view_layer, p[4], False))


METHOD_LABELS = {name: label for name, label, _ in METHODS}  # for the stats line


@dataclass
class RenderReport:
    """What one final render produced, for the command line, benchmarks and tests."""

    passes: dict  # name -> float32 array, row 0 at the bottom (Blender's convention)
    frames: list  # per rendered frame: {"stages": [(name, ms)], "ms": total}
    sync_ms: float  # reading the scene into a FrameInput
    points: int
    skipped: int
    stages: list  # the chain's stages, in order
    draw_calls: int
    frame: FrameInput
    config: ChainConfig
    read: list  # the passes read back
    tiles: int = 0  # tiles the frame was rendered in (0: one pass)


class Capture:
    """The reports of the final renders run inside ``capture()``; ``last`` is the latest
    (only that one is kept, so a long animation does not hold every frame's passes)."""

    def __init__(self, repeat=0, timing=False, tile_limit=None):
        self.repeat = max(0, int(repeat))  # extra timed frames after the first
        self.timing = bool(timing)  # per-stage times (waits for the GPU after each stage)
        self.tile_limit = tile_limit  # tiles above this many pixels a side (tests)
        self.last: RenderReport | None = None
        self.renders = 0


_CAPTURE: Capture | None = None


@contextmanager
def capture(repeat=0, timing=False, tile_limit=None):
    """Report the final renders run in this block: ``with capture() as c: ...; c.last``.
    A render outside any block reports nothing and keeps nothing."""
    global _CAPTURE
    if _CAPTURE is not None:
        raise RuntimeError("a render capture is already active")
    _CAPTURE = Capture(repeat, timing, tile_limit)
    try:
        yield _CAPTURE
    finally:
        _CAPTURE = None


class PointAORenderEngine(bpy.types.RenderEngine):
    bl_idname = ENGINE_ID
    bl_label = "PointAO"
    bl_use_gpu_context = True
    bl_use_preview = False
    bl_use_eevee_viewport = False

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._viewport: dict[str, Renderer] = {}  # "full" and "preview" (half size, Draft)
        self._display_batch = None
        self._parts: dict = {}  # per-instance geometry read from Blender, see scene_data.collect
        self._versions: dict = {}  # per-object geometry edit counts from view_update
        self._last_view = None
        self._frame = None  # the last redraw's FrameInput (its arrays serve while the geometry is unchanged)
        self._moved_at = -1e9
        self._refine_pending = False
        self._fill_step = 0  # the frames a still view has drawn so far (core.frame.refine_budget)

    def __del__(self):
        for renderer in getattr(self, "_viewport", {}).values():
            try:
                renderer.free()
            except Exception:  # GPU objects go with the context anyway
                pass

    # ------------------------------------------------------------------ passes
    def update_render_passes(self, scene=None, renderlayer=None):
        # Called on a throwaway engine by the compositor: keep it stateless.
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        for name, channels, chan_id, kind, switch in PASSES:
            if getattr(renderlayer, switch, False):
                self.register_pass(scene, renderlayer, name, channels, chan_id, kind)

    # ------------------------------------------------------------------ final render
    def render(self, depsgraph):
        scene = depsgraph.scene
        width, height = render_size(scene)
        t0 = time.perf_counter()
        try:
            frame = frame_from_scene(depsgraph, width, height)
        except ValueError as exc:
            self.error_set(f"PointAO: {exc}")
            self.report({"ERROR"}, f"PointAO: {exc}")
            return
        sync_ms = (time.perf_counter() - t0) * 1e3
        cap = _CAPTURE
        repeat, timing = (cap.repeat, cap.timing) if cap else (0, False)
        limit = min(gpu.capabilities.max_texture_size_get(), int((cap and cap.tile_limit) or 1 << 30))
        config = scene.pointao.chain_config(scene)
        wanted = set()
        for view_layer in scene.view_layers:
            if view_layer.use:
                wanted.update(wanted_passes(view_layer))
        renderer = Renderer()
        renderer.notify = lambda text: self.update_stats("", f"PointAO | {text}")  # shown while it runs
        frames = []
        passes = {}
        try:
            for i in range(1 + repeat):
                if self.test_break():
                    break
                t_frame = time.perf_counter()
                # sub-pixels (Anti-Aliasing), tiles above the GPU's largest texture
                passes, stages = render_passes(renderer, frame, config, wanted, limit, timing=timing)
                frames.append({"stages": stages, "ms": (time.perf_counter() - t_frame) * 1e3})
                self.update_progress((i + 1) / (1 + repeat))
            stage_names = [p.name for p in renderer.chain] + [n for n, _ in stages if n == "furniture"]
            draw_calls, tiles = renderer.draw_calls, renderer.tiles
        finally:
            renderer.free()
        if not passes:
            return
        result = self.begin_result(0, 0, width, height)
        try:
            for layer in result.layers:
                for name in wanted:
                    rp = layer.passes.get(name)
                    if rp is not None:
                        rp.rect.foreach_set(np.ascontiguousarray(passes[name], np.float32).ravel())
        finally:
            self.end_result(result)
        self.update_stats(
            "",
            f"{METHOD_LABELS.get(config.method, config.method)} | {frame.point_count:,} points"
            + (f", {frame.skipped:,} skipped" if frame.skipped else "")
            + f" | {frames[-1]['ms']:.0f} ms",
        )
        if cap is not None:
            cap.renders += 1
            cap.last = RenderReport(
                passes=passes,
                frames=frames,
                sync_ms=sync_ms,
                points=frame.point_count,
                skipped=frame.skipped,
                stages=stage_names,
                draw_calls=draw_calls,
                frame=frame,
                config=config,
                read=sorted(wanted),
                tiles=tiles,
            )

    # ------------------------------------------------------------------ viewport
    def view_update(self, context, depsgraph):
        bump_versions(self._versions, depsgraph.updates)

    def view_draw(self, context, depsgraph):
        """Thin shell: the viewport's matrices and size go to the same chain the final render
        uses. While the view moves: half resolution, the Draft preset and a point budget of at
        most PREVIEW_POINTS_PER_PIXEL points per pixel (core.frame.preview_budget); once it has been
        still for REFINE_DELAY seconds a timer asks for one more draw at full quality, which
        fills in over a few frames when there are many points (core.frame.refine_budget: the
        scene's preset at full size, the point budget growing 8x a frame, then every point;
        none with a Navigation Point Budget of 0). The renderers reuse every stage whose inputs
        did not change (chain.Renderer.render)."""
        scene = depsgraph.scene
        region, rv3d = context.region, context.region_data
        config = scene.pointao.chain_config(scene)
        view_key = (
            tuple(map(tuple, rv3d.view_matrix)),
            tuple(map(tuple, rv3d.window_matrix)),
            region.width,
            region.height,
        )
        now = time.monotonic()
        if self._last_view is not None and view_key != self._last_view:
            self._moved_at = now
        self._last_view = view_key
        navigating = now - self._moved_at < REFINE_DELAY
        width, height = region.width, region.height
        if navigating:
            width, height = max(1, width // 2), max(1, height // 2)
            self._schedule_refine()
        frame = frame_from_view(
            depsgraph,
            width,
            height,
            rv3d.view_matrix,
            rv3d.window_matrix,
            rv3d.is_perspective,
            cache=self._parts,
            versions=self._versions,
            previous=self._frame,
        )
        self._frame = frame
        if navigating:  # the Draft preset, the user's point budget and at most a few points per pixel
            budget = scene.pointao.navigation_point_budget
            budget = preview_budget(budget, width, height, frame.point_count, PREVIEW_POINTS_PER_PIXEL)
            config = preview_config(config, budget)
            self._fill_step = 0
        elif scene.pointao.navigation_point_budget > 0:  # still: filled in over a few frames
            budget = refine_budget(self._fill_step, width, height, frame.point_count)
            if budget:
                config = replace(config, point_budget=budget)
                self._fill_step += 1
                self._schedule_fill()
        key = "preview" if navigating else "full"
        renderer = self._viewport.get(key)
        if renderer is None:
            renderer = self._viewport[key] = Renderer()
        renderer.render(frame, config)
        texture = renderer.texture("combined", "combined")
        gpu.state.blend_set("ALPHA_PREMULT")
        self.bind_display_space_shader(scene)
        shader = gpu.shader.from_builtin("IMAGE")
        if self._display_batch is None:
            self._display_batch = batch_for_shader(
                shader,
                "TRI_FAN",
                {"pos": ((0, 0), (1, 0), (1, 1), (0, 1)), "texCoord": ((0, 0), (1, 0), (1, 1), (0, 1))},
            )
        gpu.matrix.push()
        gpu.matrix.load_identity()
        gpu.matrix.push_projection()
        gpu.matrix.load_projection_matrix(_pixel_projection(region.width, region.height))
        gpu.matrix.scale((region.width, region.height))
        shader.uniform_sampler("image", texture)
        self._display_batch.draw(shader)
        gpu.matrix.pop_projection()
        gpu.matrix.pop()
        self.unbind_display_space_shader()
        gpu.state.blend_set("NONE")

    def _after(self, delay: float, step) -> None:
        """step(engine) from a timer ``delay`` seconds from now, as long as this engine exists;
        what step returns is the timer's next interval (None: done)."""
        me = weakref.ref(self)

        def tick():
            engine = me()
            return None if engine is None else step(engine)

        bpy.app.timers.register(tick, first_interval=delay)

    def _schedule_fill(self):
        """The next frame of a still view that is being filled in, as soon as Blender has handled
        what came in meanwhile (a move makes it a navigating frame again)."""
        self._after(0.0, lambda engine: engine.tag_redraw())

    def _schedule_refine(self):
        if self._refine_pending:
            return
        self._refine_pending = True

        def step(engine):
            wait = refine_wait(engine._moved_at, time.monotonic())
            if wait > 0.0:  # moved since: wake when it will have been still long enough
                return wait
            engine._refine_pending = False
            engine.tag_redraw()
            return None

        self._after(REFINE_DELAY, step)


def refine_wait(moved_at: float, now: float, delay: float | None = None) -> float:
    """Seconds until a view last moved at ``moved_at`` will have been still for ``delay``
    (REFINE_DELAY), 0 when it has: the refine timer wakes then, not on a polling step (a step of
    0.05 s added up to that much to the wait for the refined picture)."""
    delay = REFINE_DELAY if delay is None else delay
    return max(0.0, delay - (now - moved_at))


def _pixel_projection(width, height):
    from mathutils import Matrix

    m = Matrix.Identity(4)
    m[0][0], m[1][1] = 2.0 / width, 2.0 / height
    m[0][3], m[1][3] = -1.0, -1.0
    return m


def get_panels():
    """Stock panels that should stay visible with this engine (camera, colour management...)."""
    exclude = {"VIEWLAYER_PT_filter", "VIEWLAYER_PT_layer_passes"}
    panels = []
    for panel in bpy.types.Panel.__subclasses__():
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if engines is not None and "BLENDER_RENDER" in engines and panel.__name__ not in exclude:
            panels.append(panel)
    return panels


def register():
    bpy.utils.register_class(PointAORenderEngine)
    for panel in get_panels():
        panel.COMPAT_ENGINES.add(ENGINE_ID)


def unregister():
    for panel in get_panels():
        panel.COMPAT_ENGINES.discard(ENGINE_ID)
    bpy.utils.unregister_class(PointAORenderEngine)
