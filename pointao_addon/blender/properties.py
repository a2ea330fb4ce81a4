"""Scene settings of the PointAO engine: one PropertyGroup, ``scene.pointao``."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty

from ..core import reference as ref
from ..core.frame import FINAL_ANTIALIAS, PRESETS, ChainConfig

METHOD_ITEMS = (
    ("PHONG", "Phong", "Blinn-Phong shaded spheres, no ambient occlusion"),
    ("SSAO", "SSAO", "Crytek screen-space AO: one radius, sphere kernel"),
    ("GTAO", "GTAO", "Horizon-based ground-truth AO (the method EEVEE's AO builds on), same AO distance as PointAO"),
    ("POINTAO", "PointAO", "PointAO: multi-level screen-space AO for dense point data"),
)
PRESET_ITEMS = (
    ("DRAFT", "Draft", "2 levels x 8 samples"),
    ("MEDIUM", "Medium", "3 levels x 12 samples"),
    ("HIGH", "High", "4 levels x 24 samples"),
    ("ULTRA", "Ultra", "5 levels x 32 samples"),
    ("CUSTOM", "Custom", "Levels and samples set by hand"),
)
AA_ITEMS = (
    ("1", "Off", "One sample per pixel, at its centre"),
    ("2", "2 x 2", "4 sub-pixels per pixel"),
    ("3", "3 x 3", "9 sub-pixels per pixel (default)"),
    ("4", "4 x 4", "16 sub-pixels per pixel"),
)
DISPLAY_ITEMS = (
    ("COMBINED", "Combined", "Lit colour times AO"),
    ("AO", "AO Only", "Show the ambient occlusion term alone (debug view)"),
)


def _apply_preset(self, _context):
    if self.preset in PRESETS:
        levels, samples = PRESETS[self.preset]
        self["levels"] = levels
        self["samples"] = samples


def _mark_custom(self, _context):
    if self.preset in PRESETS and PRESETS[self.preset] != (self.levels, self.samples):
        self["preset"] = 4  # index of CUSTOM


class PointAOSettings(bpy.types.PropertyGroup):
    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="POINTAO")
    preset: EnumProperty(name="Quality", items=PRESET_ITEMS, default="MEDIUM", update=_apply_preset)
    levels: IntProperty(name="Levels", description="Pyramid levels (hemispheres) L", default=3,
                        min=1, max=ref.MAX_LEVELS, update=_mark_custom)  # fmt: skip
    samples: IntProperty(name="Samples", description="Samples S on every level", default=12,
                         min=1, max=ref.MAX_SAMPLES, update=_mark_custom)  # fmt: skip
    r0: FloatProperty(name="Minimal Radius", description="r0 in the level radius z(P)(j^2 + j r0)/(1 - d)",
                      default=1.5, min=0.0, soft_max=8.0)  # fmt: skip
    radius_scale: FloatProperty(name="Radius Scale", description="Reach of the AO, relative to the scene size",
                                default=1.0, min=0.0, soft_max=8.0)  # fmt: skip
    strength: FloatProperty(name="Strength", description="1 is the physical estimate of Cycles' AO pass at the "
                            "AO distance shown below; k darkens as if every occluder were there k times",
                            default=1.0, min=0.0, max=8.0)  # fmt: skip
    thickness: FloatProperty(name="Thickness", description="Depth an occluder spans behind its front in the far "
                             "shells: its spheres' diameter, or this many shell widths where the shell sees a clump of "
                             "spheres (larger: denser clumps, but halos behind thin sheets)", default=1.0, min=0.0,
                             soft_max=4.0)  # fmt: skip
    depth_scaling: FloatProperty(name="Depth Scaling", description="c in the paper's 1/(1 - c d): the reach grows "
                                 "towards the back of the scene. 0 keeps one AO distance everywhere, as Cycles does",
                                 default=0.0, min=0.0, max=0.9)  # fmt: skip
    blur: BoolProperty(name="Blur", description="Depth-aware 4x4 blur of the AO", default=True)
    half_res_outer: BoolProperty(name="Half-Resolution Outer Levels", description="Evaluate levels 2 and up at "
                                 "half resolution and upsample them along depth edges (faster; level 1 keeps full "
                                 "resolution for the contact shadows)", default=True)  # fmt: skip
    contact: BoolProperty(name="Sub-Pixel Contact", description="Occlusion by each sphere's neighbours within "
                          "2 radii, computed from the points (on the CPU, once per point set: about 1-3 s per "
                          "100,000 points) where spheres are drawn smaller than 2 pixels, which screen space "
                          "cannot resolve. Off while the view moves and for objects of more than 2,000,000 points",
                          default=True)  # fmt: skip
    antialias: EnumProperty(name="Anti-Aliasing", items=AA_ITEMS, default=str(FINAL_ANTIALIAS), description="Final renders: each "
                            "pixel is the mean of n x n sub-pixels (as Cycles and EEVEE filter theirs); the cost "
                            "grows about as n^2. The viewport draws without it")  # fmt: skip
    ssao_radius: FloatProperty(name="SSAO Radius", description="Crytek SSAO radius, in scene diameters",
                               default=0.03, min=0.0, soft_max=0.3)  # fmt: skip
    ssao_strength: FloatProperty(name="SSAO Strength", default=1.0, min=0.0, max=8.0)
    default_radius: FloatProperty(name="Default Point Radius", description="Radius of points without a "
                                  "'radius' attribute", default=0.05, min=0.0, soft_max=10.0)  # fmt: skip
    light_direction: FloatVectorProperty(name="Light Direction", description="Direction to the light, in view "
                                         "space (x right, y up, z towards the viewer)", size=3,
                                         default=(0.35, 0.45, 1.0), subtype="DIRECTION")  # fmt: skip
    display: EnumProperty(name="Display", items=DISPLAY_ITEMS, default="COMBINED")
    show_scale_bar: BoolProperty(name="Scale Bar", description="Draw a scale bar into the Combined pass",
                                 default=False)  # fmt: skip
    show_legend: BoolProperty(name="Colour Legend", description="Draw the legend of an object coloured by an "
                              "attribute (set at import) into the Combined pass", default=False)  # fmt: skip

    def legend(self, scene):
        """(colour map, min, max, title) of the first visible object coloured by an attribute."""
        for ob in scene.objects:
            if "pointao_colormap" in ob and ob.visible_get():
                lo, hi = ob.get("pointao_color_range", (0.0, 1.0))
                return (str(ob["pointao_colormap"]), float(lo), float(hi), str(ob.get("pointao_color_attribute", "")))
        return None

    def chain_config(self, scene) -> ChainConfig:
        world = scene.world
        bg = tuple(world.color) if world is not None else (0.05, 0.05, 0.05)
        light_bg = (0.2126 * bg[0] + 0.7152 * bg[1] + 0.0722 * bg[2]) > 0.4 and not scene.render.film_transparent
        return ChainConfig(
            method=self.method, levels=self.levels, samples=self.samples, r0=self.r0,
            radius_scale=self.radius_scale, strength=self.strength, thickness=self.thickness,
            depth_scaling=self.depth_scaling, blur=self.blur,
            half_res_outer=self.half_res_outer, contact=self.contact, antialias=int(self.antialias), ssao_radius=self.ssao_radius, ssao_strength=self.ssao_strength,
            light_direction=tuple(self.light_direction), ao_only=self.display == "AO",
            transparent=scene.render.film_transparent, background=bg,
            scale_bar=self.show_scale_bar, legend=self.legend(scene) if self.show_legend else None,
            units=" m" if scene.unit_settings.system == "METRIC" else "",
            furniture_color=(0.0, 0.0, 0.0) if light_bg else (1.0, 1.0, 1.0),
        )  # fmt: skip


classes = (PointAOSettings,)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.Scene.pointao = bpy.props.PointerProperty(type=PointAOSettings)


def unregister():
    del bpy.types.Scene.pointao
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
