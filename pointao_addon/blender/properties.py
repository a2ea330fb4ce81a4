"""Scene settings of the PointAO engine: one PropertyGroup, ``scene.pointao``."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty

from ..core.frame import ChainConfig
from ..core.settings import BACKGROUND, PRESET_ITEMS, PRESETS, SETTINGS, Setting


def _apply_preset(self, _context):
    if self.preset in PRESETS:
        levels, samples = PRESETS[self.preset]
        self["levels"] = levels
        self["samples"] = samples


def _mark_custom(self, _context):
    if self.preset in PRESETS and PRESETS[self.preset] != (self.levels, self.samples):
        self["preset"] = [item[0] for item in PRESET_ITEMS].index("CUSTOM")


UPDATES = {"preset": _apply_preset, "levels": _mark_custom, "samples": _mark_custom}


def blender_property(s: Setting):
    """The bpy property of one setting of core/settings.py."""
    kw = {"name": s.label, "description": s.description}
    if s.name in UPDATES:
        kw["update"] = UPDATES[s.name]
    if s.kind == "enum":
        return EnumProperty(items=s.items, default=str(s.default), **kw)
    if s.kind == "bool":
        return BoolProperty(default=s.default, **kw)
    limits = {k: getattr(s, k) for k in ("min", "max", "soft_max") if getattr(s, k) is not None}
    if s.kind == "int":
        return IntProperty(default=s.default, **limits, **kw)
    if s.kind == "float":
        return FloatProperty(default=s.default, **limits, **kw)
    return FloatVectorProperty(default=s.default, size=len(s.default), subtype=s.subtype or "NONE", **kw)


def chain_value(s: Setting, value):
    """A property's value as ChainConfig holds it (a number chosen from a list is an int)."""
    return (
        int(value) if s.kind == "enum" and isinstance(s.default, int) else tuple(value) if s.kind == "vector" else value
    )


class PointAOSettings(bpy.types.PropertyGroup):
    """``scene.pointao``: one property per entry of core/settings.SETTINGS."""

    __annotations__ = {s.name: blender_property(s) for s in SETTINGS}

    def legend(self, scene):
        """(colour map, min, max, title) of the first visible object coloured by an attribute."""
        for ob in scene.objects:
            if "pointao_colormap" in ob and ob.visible_get():
                lo, hi = ob.get("pointao_color_range", (0.0, 1.0))
                return (str(ob["pointao_colormap"]), float(lo), float(hi), str(ob.get("pointao_color_attribute", "")))
        return None

    def chain_config(self, scene) -> ChainConfig:
        world = scene.world
        bg = tuple(world.color) if world is not None else BACKGROUND
        light_bg = (0.2126 * bg[0] + 0.7152 * bg[1] + 0.0722 * bg[2]) > 0.4 and not scene.render.film_transparent
        return ChainConfig(
            **{s.name: chain_value(s, getattr(self, s.name)) for s in SETTINGS if s.chain},
            ao_only=self.display == "AO",
            transparent=scene.render.film_transparent,
            filter_size=scene.render.filter_size,
            background=bg,
            scale_bar=self.show_scale_bar,
            legend=self.legend(scene) if self.show_legend else None,
            units=" m" if scene.unit_settings.system == "METRIC" else "",
            furniture_color=(0.0, 0.0, 0.0) if light_bg else (1.0, 1.0, 1.0),
        )


classes = (PointAOSettings,)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.Scene.pointao = bpy.props.PointerProperty(type=PointAOSettings)


def unregister():
    del bpy.types.Scene.pointao
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
