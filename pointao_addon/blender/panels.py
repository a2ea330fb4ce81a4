"""Render properties panel of the PointAO engine."""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import bpy
import numpy as np

from ..core import reference as ref
from ..core.settings import FINAL_ANTIALIAS
from .engine import ENGINE_ID

MEASURED = Path(__file__).resolve().parents[1] / "core" / "measured_presets.json"


@lru_cache(maxsize=1)
def measured_presets() -> dict:
    """Frame cost and error of each preset, measured by benchmarks/accuracy_vs_time.py."""
    try:
        return json.loads(MEASURED.read_text())
    except (OSError, ValueError):
        return {}


def preset_note(preset: str, width: int, height: int, antialias: int = FINAL_ANTIALIAS) -> str | None:
    """'~120 ms at 1920 x 1080, error low (RMSE 0.08)': the measured trade-off, scaled to the
    image size and to the anti-aliasing (the AO stages cost per sub-pixel; the study measured
    at the default FINAL_ANTIALIAS, so another setting's time is a scaled estimate)."""
    m = measured_presets().get(preset)
    if not m:
        return None
    ms = m["ms_per_megapixel"] * width * height / 1e6 * (antialias / FINAL_ANTIALIAS) ** 2
    rmse = m["rmse"]
    grade = "low" if rmse < 0.1 else "medium" if rmse < 0.2 else "high"
    aa = f"{FINAL_ANTIALIAS} x {FINAL_ANTIALIAS}"
    if antialias == FINAL_ANTIALIAS:
        return f"~{ms:.0f} ms at {width} x {height} (llvmpipe), error {grade} (RMSE {rmse:.2f} vs Cycles AO)"
    return f"~{ms:.0f} ms at {width} x {height} (llvmpipe, scaled from {aa}), error at {aa}: RMSE {rmse:.2f}"


def scene_diameter(scene) -> float | None:
    """Diameter of the box around the visible objects' bounds (world), as the engine's D up to
    the spheres' radii; None for an empty scene. Cheap enough for a panel: 8 corners each."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for ob in scene.objects:
        if ob.type not in {"MESH", "POINTCLOUD"} or not ob.visible_get():
            continue
        m = np.array(ob.matrix_world)
        c = np.array([tuple(v) for v in ob.bound_box], np.float64) @ m[:3, :3].T + m[:3, 3]
        lo, hi = np.minimum(lo, c.min(0)), np.maximum(hi, c.max(0))
    if not np.all(np.isfinite(lo)):
        return None
    return float(np.linalg.norm(hi - lo))


def ao_distance_note(settings, scene) -> str | None:
    """'AO distance 8.56 (Cycles' World > AO distance)': what the settings reach, so a user
    can check the picture against Cycles."""
    diameter = scene_diameter(scene)
    if not diameter:
        return None
    p = ref.AOParams(levels=settings.levels, r0=settings.r0, radius_scale=settings.radius_scale, diameter=diameter)
    far = " at the front" if settings.depth_scaling > 0 else ""
    return f"AO distance ~{p.ao_distance:.4g}{far} (Cycles: World > Ambient Occlusion > Distance)"


class PointAOPanel:
    """Properties-editor panel shown only while PointAO is the render engine."""

    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    COMPAT_ENGINES = {ENGINE_ID}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def split_layout(self):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        return layout


class RENDER_PT_pointao(PointAOPanel, bpy.types.Panel):
    bl_label = "PointAO"
    bl_context = "render"

    def draw(self, context):
        layout = self.split_layout()
        s = context.scene.pointao
        layout.prop(s, "method")
        layout.prop(s, "display")
        col = layout.column()
        if s.method in ("POINTAO", "GTAO"):
            col.prop(s, "preset")
            r = context.scene.render
            note = preset_note(
                s.preset,
                int(r.resolution_x * r.resolution_percentage / 100),
                int(r.resolution_y * r.resolution_percentage / 100),
                int(s.antialias),
            )
            if note:
                col.label(text=note, icon="INFO")
            sub = col.column(align=True)
            sub.prop(s, "levels")
            sub.prop(s, "samples")
            col.prop(s, "r0")
            col.prop(s, "radius_scale")
            distance = ao_distance_note(s, context.scene)
            if distance:
                col.label(text=distance)
            col.prop(s, "strength")
            if s.method == "POINTAO":
                col.prop(s, "thickness")
                col.prop(s, "depth_scaling")
            col.prop(s, "blur")
            if s.method == "POINTAO":
                col.prop(s, "half_res_outer")
                col.prop(s, "contact")
        elif s.method == "SSAO":
            col.prop(s, "samples")
            col.prop(s, "ssao_radius")
            col.prop(s, "ssao_strength")
            col.prop(s, "blur")
        layout.prop(s, "antialias")  # every method: Combined's silhouettes too
        sub = layout.row()
        sub.enabled = s.antialias != "1"  # the pixel filter weighs sub-pixels: none without them
        sub.prop(context.scene.render, "filter_size", text="Filter Size")
        size = context.scene.render.filter_size
        used = ref.film_width(size)
        if sub.enabled and used != size:  # Blender's slider reaches 500 px
            layout.label(text=f"Filter Size used: {used:g} px (0, or 0.5-3)", icon="INFO")
        layout.prop(s, "navigation_point_budget")
        layout.separator()
        layout.prop(s, "default_radius")
        layout.prop(s, "light_direction")
        layout.prop(context.scene.render, "film_transparent", text="Transparent Film")
        col = layout.column(heading="Figure")
        col.prop(s, "show_scale_bar")
        col.prop(s, "show_legend")


class VIEWLAYER_PT_pointao_passes(PointAOPanel, bpy.types.Panel):
    bl_label = "PointAO Passes"
    bl_context = "view_layer"

    def draw(self, context):
        layout = self.split_layout()
        vl = context.view_layer
        col = layout.column(heading="Passes")
        col.prop(vl, "use_pass_ambient_occlusion", text="AO")
        col.prop(vl, "use_pass_z", text="Depth")
        col.prop(vl, "use_pass_normal", text="Normal")


class RENDER_PT_pointao_compositing(bpy.types.Panel):
    """Shown with every engine: PointAO's AO over a Cycles or EEVEE render."""

    bl_label = "PointAO AO for Compositing"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return context.engine != ENGINE_ID

    def draw(self, context):
        self.layout.operator("scene.pointao_composite_ao")


classes = (RENDER_PT_pointao, VIEWLAYER_PT_pointao_passes, RENDER_PT_pointao_compositing)

register, unregister = bpy.utils.register_classes_factory(classes)
