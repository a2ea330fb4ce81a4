"""Helpers for scripts that run inside Blender with a window (gui_*.py, benchmarks/viewport.py).

A script is a generator of steps: each ``yield`` gives the seconds to wait before the next
step, run by a ``bpy.app.timers`` timer so the window keeps drawing in between. The probe
wraps the PointAO engine's ``view_draw`` (and the chain's ``Renderer.render``) to record every
viewport draw: when, how long, at which size, preview or full quality, and on request the
passes of the next full-quality draw, read from the engine's own renderer."""

from __future__ import annotations

import json
import math
import sys
import time
import traceback
from pathlib import Path

import bpy

ADDON = "bl_ext.user_default.pointao"


def script_args() -> list[str]:
    return sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []


def view3d(window=None):
    """(window, area, WINDOW region, space) of the largest 3D viewport."""
    window = window or bpy.context.window_manager.windows[0]
    areas = [a for a in window.screen.areas if a.type == "VIEW_3D"]
    if not areas:
        raise RuntimeError("no 3D viewport in the window")
    area = max(areas, key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    return window, area, region, area.spaces.active


def area_of(kind, window=None):
    window = window or bpy.context.window_manager.windows[0]
    return next((a for a in window.screen.areas if a.type == kind), None)


class Probe:
    def __init__(self):
        import importlib

        self.engine_mod = importlib.import_module(f"{ADDON}.pointao_addon.blender.engine")
        self.chain_mod = importlib.import_module(f"{ADDON}.pointao_addon.gpu.chain")
        self.draws: list[dict] = []  # one per view_draw
        self.ticks: list[float] = []  # POST_PIXEL draw handler calls of the 3D viewport
        self.capture_names = None
        self.captured = None
        self.stage_timing = False
        self._last_render = None
        cls = self.engine_mod.PointAORenderEngine
        self._orig_view_draw = cls.view_draw
        self._orig_render = self.chain_mod.Renderer.render
        self._orig_frame_from_view = self.engine_mod.frame_from_view
        self._spent = {}
        probe = self

        def render(renderer, frame, config, *a, **kw):
            probe._last_render = (renderer, frame, config)
            t = time.perf_counter()
            if probe.stage_timing:
                kw["timing"] = True  # the GPU finishes each stage: per-stage times
            try:
                stages = probe._orig_render(renderer, frame, config, *a, **kw)
                probe._spent["stages"] = stages
                return stages
            finally:
                probe._spent["chain"] = time.perf_counter() - t

        def frame_from_view(*a, **kw):
            t = time.perf_counter()
            try:
                return probe._orig_frame_from_view(*a, **kw)
            finally:
                probe._spent["collect"] = time.perf_counter() - t

        def view_draw(engine, context, depsgraph):
            t0 = time.perf_counter()
            probe._last_render = None
            probe._spent = {}
            probe._orig_view_draw(engine, context, depsgraph)
            t1 = time.perf_counter()
            renderer, frame, config = probe._last_render or (None, None, None)
            # full quality: the full-size renderer with every point (a still view of many points
            # fills in over a few frames of that renderer with a growing point budget first)
            full = renderer is not None and engine._viewport.get("full") is renderer and config.point_budget == 0
            draw = {
                "t0": t0,
                "t1": t1,
                "full": full,
                "frame": depsgraph.scene.frame_current,
                "region": [context.region.width, context.region.height],
                "size": [frame.width, frame.height] if frame else None,
                "levels": config.levels if config else None,
                # points the last G-buffer drew (the point budget's) and the frame's
                "points_drawn": renderer.points_drawn if renderer is not None else None,
                "point_budget": config.point_budget if config else None,
                "point_count": frame.point_count if frame else None,
                "collect": probe._spent.get("collect"),
                "chain": probe._spent.get("chain"),
                "stages": probe._spent.get("stages"),
            }
            if full and probe.capture_names:
                probe.captured = renderer.read_passes(frame, probe.capture_names)
                probe.capture_names = None
            probe.draws.append(draw)

        cls.view_draw = view_draw
        self.chain_mod.Renderer.render = render
        self.engine_mod.frame_from_view = frame_from_view
        self._handler = bpy.types.SpaceView3D.draw_handler_add(self._tick, (), "WINDOW", "POST_PIXEL")

    def _tick(self):
        self.ticks.append(time.perf_counter())

    def remove(self):
        self.engine_mod.PointAORenderEngine.view_draw = self._orig_view_draw
        self.chain_mod.Renderer.render = self._orig_render
        self.engine_mod.frame_from_view = self._orig_frame_from_view
        bpy.types.SpaceView3D.draw_handler_remove(self._handler, "WINDOW")

    def wait_full(self, area, since=None, timeout=60.0, capture=None):
        """Steps until a full-quality draw that started after ``since``; with ``capture``
        (pass names) its passes are kept in self.captured."""
        since = time.perf_counter() if since is None else since
        self.captured = None
        self.capture_names = tuple(capture) if capture else None
        area.tag_redraw()
        end = time.perf_counter() + timeout
        while time.perf_counter() < end:
            done = [d for d in self.draws if d["full"] and d["t0"] >= since]
            if done and (capture is None or self.captured is not None):
                return done[0]
            yield 0.05
        raise TimeoutError(f"no full-quality viewport draw within {timeout} s")


def rotate_view(rv3d, degrees, axis="Z"):
    from mathutils import Quaternion

    q = Quaternion((0.0, 0.0, 1.0) if axis == "Z" else (1.0, 0.0, 0.0), math.radians(degrees))
    rv3d.view_rotation = q @ rv3d.view_rotation if axis == "Z" else rv3d.view_rotation @ q


def run(steps, result_path, result: dict, quit_after=True):
    """Drive the step generator from a timer; write ``result`` (and any error) as JSON, quit."""
    gen = steps()

    def finish(error=None):
        if error:
            result["error"] = error
        Path(result_path).write_text(json.dumps(result, indent=1, default=float))
        if quit_after:
            bpy.ops.wm.quit_blender()

    def tick():
        try:
            wait = next(gen)
        except StopIteration:
            finish()
            return None
        except Exception:
            finish(traceback.format_exc())
            return None
        return max(0.0, float(wait))

    bpy.app.timers.register(tick, first_interval=1.0)
