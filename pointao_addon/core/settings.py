"""Every user setting of the engine, once: name, label, default, range and help text.

From this table come the scene's Blender properties (blender/properties.py builds one
property per entry), the fields and defaults of the chain's ChainConfig (core/frame.py),
the defaults of the NumPy twin's AOParams (core/reference.py), the quality presets with
their labels, and the cheaper settings the viewport draws while the view moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .contract import MAX_LEVELS, MAX_SAMPLES


@dataclass(frozen=True)
class Setting:
    """One setting. ``items`` makes it a choice of (identifier, label, description); an int
    default with items is a number chosen from a list (its identifiers are the numbers as
    text, as Blender's enum properties need strings). ``chain``: a field of ChainConfig with
    the same name and default; ``twin``: also a parameter of the NumPy twin (AOParams)."""

    name: str
    label: str
    default: Any
    description: str = ""
    min: float | None = None
    max: float | None = None
    soft_max: float | None = None
    items: tuple = ()
    subtype: str = ""
    chain: bool = True
    twin: bool = False

    @property
    def kind(self) -> str:
        if self.items:
            return "enum"
        if isinstance(self.default, bool):
            return "bool"
        if isinstance(self.default, int):
            return "int"
        if isinstance(self.default, float):
            return "float"
        if isinstance(self.default, tuple):
            return "vector"
        raise TypeError(f"setting {self.name}: no kind for a default of type {type(self.default).__name__}")


METHODS = (
    ("PHONG", "Phong", "Blinn-Phong shaded spheres, no ambient occlusion"),
    ("SSAO", "SSAO", "Crytek screen-space AO: one radius, sphere kernel"),
    ("GTAO", "GTAO", "Horizon-based ground-truth AO (the method EEVEE's AO builds on), same AO distance as PointAO"),
    ("POINTAO", "PointAO", "PointAO: multi-level screen-space AO for dense point data"),
)
METHOD_NAMES = tuple(m[0] for m in METHODS)

# (levels L, samples S on every level): the same S on every level (paper section 4)
PRESETS = {"DRAFT": (2, 8), "MEDIUM": (3, 12), "HIGH": (4, 24), "ULTRA": (5, 32)}
DEFAULT_PRESET = "MEDIUM"
PREVIEW_PRESET = "DRAFT"  # what the viewport draws while the view moves, at most
PREVIEW_POINT_BUDGET = 1_000_000  # points drawn at most while the view moves (navigation_point_budget)
PRESET_ITEMS = tuple((name, name.title(), f"{lv} levels x {s} samples") for name, (lv, s) in PRESETS.items()) + (
    ("CUSTOM", "Custom", "Levels and samples set by hand"),
)

MAX_ANTIALIAS = 4  # sub-pixels per pixel side in final renders
FINAL_ANTIALIAS = 3  # the final render's default: the accuracy study's choice (docs/accuracy)
MAX_DEPTH_SCALING = 0.9  # 1/(1 - c d) stays <= 10 (the paper's c = 1 is infinite at the back)
# the anti-aliasing's pixel filter width in pixels: Blender's Film > Filter Size
# (scene.render.filter_size) and its default, a Blackman-Harris window as Cycles' and EEVEE's
FILM_FILTER_SIZE = 1.5
BACKGROUND = (0.05, 0.05, 0.05)  # linear RGB behind the points when the scene has no world

ANTIALIAS_ITEMS = (
    ("1", "Off", "One sample per pixel, at its centre"),
    ("2", "2 x 2", "4 sub-pixels per pixel"),
    ("3", "3 x 3", "9 sub-pixels per pixel (default)"),
    ("4", "4 x 4", "16 sub-pixels per pixel"),
)
DISPLAY_ITEMS = (
    ("COMBINED", "Combined", "Lit colour times AO"),
    ("AO", "AO Only", "Show the ambient occlusion term alone (debug view)"),
)

_LEVELS, _SAMPLES = PRESETS[DEFAULT_PRESET]

SETTINGS = (
    Setting("method", "Method", "POINTAO", items=METHODS),
    Setting("preset", "Quality", DEFAULT_PRESET, items=PRESET_ITEMS, chain=False),
    Setting("levels", "Levels", _LEVELS, "Pyramid levels (hemispheres) L", min=1, max=MAX_LEVELS, twin=True),
    Setting("samples", "Samples", _SAMPLES, "Samples S on every level", min=1, max=MAX_SAMPLES, twin=True),
    Setting(
        "r0", "Minimal Radius", 1.5, "r0 in the level radius z(P)(j^2 + j r0)/(1 - d)", min=0.0, soft_max=8.0, twin=True
    ),
    Setting(
        "radius_scale",
        "Radius Scale",
        1.0,
        "Reach of the AO, relative to the scene size",
        min=0.0,
        soft_max=8.0,
        twin=True,
    ),
    Setting(
        "strength",
        "Strength",
        1.0,
        "1 is the physical estimate of Cycles' AO pass at the AO distance shown "
        "below; k darkens as if every occluder were there k times",
        min=0.0,
        max=8.0,
        twin=True,
    ),
    Setting(
        "thickness",
        "Thickness",
        6.0,
        "Depth an occluder spans behind its front in the far shells, in shell widths, as far as the "
        "Occupancy Grid finds matter there (the study's best across scenes: 6). Without the grid every "
        "occluder is this deep: about 1 then, larger making clumps denser but casting halos behind thin sheets",
        min=0.0,
        soft_max=8.0,
        twin=True,
    ),
    Setting(
        "occupancy",
        "Occupancy Grid",
        True,
        "Far shells: behind an occluder's spheres, count only what a coarse 3-D grid of the points says is "
        "matter (a thin sheet then shadows nothing behind it, a clump still does); built from the points once "
        "per point set",
    ),
    Setting(
        "depth_scaling",
        "Depth Scaling",
        0.0,
        "c in the paper's 1/(1 - c d): the reach grows towards the back "
        "of the scene. 0 keeps one AO distance everywhere, as Cycles does",
        min=0.0,
        max=MAX_DEPTH_SCALING,
        twin=True,
    ),
    Setting("blur", "Blur", True, "Depth-aware 4x4 blur of the AO"),
    Setting(
        "half_res_outer",
        "Half-Resolution Outer Levels",
        True,
        "Evaluate levels 2 and up at half resolution "
        "and upsample them along depth edges (faster; level 1 keeps full resolution for the contact "
        "shadows)",
    ),
    Setting(
        "contact",
        "Sub-Pixel Contact",
        True,
        "Occlusion by each sphere's neighbours within 2 radii, computed "
        "from the points (on the CPU, once per point set: about 1-3 s per 100,000 points) where spheres are "
        "drawn smaller than 2 pixels, which screen space cannot resolve. Off while the view moves and for "
        "objects of more than 1,000,000 points",
    ),
    Setting(
        "antialias",
        "Anti-Aliasing",
        FINAL_ANTIALIAS,
        "Final renders: n x n sub-pixels a pixel, "
        "weighed into each pixel by the Film's Filter Size as Cycles filters its samples (Blackman-Harris; "
        "0: the mean of the pixel's own); the cost grows about as n^2. The viewport draws without it",
        items=ANTIALIAS_ITEMS,
    ),
    Setting(
        "navigation_point_budget",
        "Navigation Point Budget",
        PREVIEW_POINT_BUDGET,
        "While the viewport's "
        "view moves, draw about this many points, and at most one per 8 pixels of the half-size frame drawn "
        "then (unless that thins more than 16 times), thinned evenly on screen with their spheres grown to keep "
        "surfaces closed (0: every point). The still view and final renders draw every point; the AO reach "
        "does not change",
        min=0,
        soft_max=20_000_000,
        chain=False,
    ),
    Setting(
        "ssao_radius", "SSAO Radius", 0.03, "Crytek SSAO radius, in scene diameters", min=0.0, soft_max=0.3, twin=True
    ),
    Setting("ssao_strength", "SSAO Strength", 1.0, min=0.0, max=8.0, twin=True),
    Setting(
        "default_radius",
        "Default Point Radius",
        0.05,
        "Radius of points without a 'radius' attribute",
        min=0.0,
        soft_max=10.0,
        chain=False,
    ),
    Setting(
        "light_direction",
        "Light Direction",
        (0.35, 0.45, 1.0),
        "Direction to the light, in view space (x right, y up, z towards the viewer)",
        subtype="DIRECTION",
    ),
    Setting("display", "Display", "COMBINED", items=DISPLAY_ITEMS, chain=False),
    Setting("show_scale_bar", "Scale Bar", False, "Draw a scale bar into the Combined pass", chain=False),
    Setting(
        "show_legend",
        "Colour Legend",
        False,
        "Draw the legend of an object coloured by an attribute (set at import) into the Combined pass",
        chain=False,
    ),
)
BY_NAME = {s.name: s for s in SETTINGS}
DEFAULTS = {s.name: s.default for s in SETTINGS}
TWIN_FIELDS = tuple(s.name for s in SETTINGS if s.twin)

# ChainConfig's fields that come from the scene rather than from a setting of their own:
# (name, type, default)
SCENE_FIELDS = (
    ("ao_only", bool, False),  # display == "AO"
    ("scale_bar", bool, False),  # show_scale_bar
    ("legend", tuple | None, None),  # (colour map, min, max, title) for the colour-map legend (show_legend)
    ("units", str, ""),  # appended to the scale bar's length (the scene's unit system)
    ("furniture_color", tuple, (1.0, 1.0, 1.0)),  # scale bar and legend: black on a light background
    ("transparent", bool, False),  # Film > Transparent
    # Film > Filter Size: anti-aliased renders filter their sub-pixels with it (reference.film_width)
    ("filter_size", float, FILM_FILTER_SIZE),
    ("background", tuple, BACKGROUND),  # the world colour
    # the viewport while it moves: about this many points (core.frame.preview_config, from the
    # navigation_point_budget setting); 0 = every point, as still views and final renders always draw
    ("point_budget", int, 0),
)


def chain_fields() -> list:
    """(name, type, dataclasses.field) of every ChainConfig field, in this table's order."""
    out = [(s.name, type(s.default), field(default=s.default)) for s in SETTINGS if s.chain]
    return out + [(name, kind, field(default=default)) for name, kind, default in SCENE_FIELDS]


def twin_fields() -> list:
    """(name, type, dataclasses.field) of the settings the NumPy twin's AOParams holds."""
    return [(s.name, type(s.default), field(default=s.default)) for s in SETTINGS if s.twin]


def clamped_value(s: Setting, value):
    """``value`` brought into the setting's hard range (its min and max; a number chosen from
    a list, into the list's range). A float that is not finite becomes its minimum (or 0)."""
    if s.kind == "enum" and isinstance(s.default, int):
        choices = [int(item[0]) for item in s.items]
        return int(min(max(int(value), min(choices)), max(choices)))
    if s.kind == "int":
        value = int(value)
    elif s.kind == "float":
        value = float(value)
        if value != value or value in (float("inf"), float("-inf")):
            return float(s.min or 0.0)
    else:
        return value
    if s.min is not None:
        value = max(value, type(value)(s.min))
    if s.max is not None:
        value = min(value, type(value)(s.max))
    return value


def preview_limits() -> tuple[int, int]:
    """(levels, samples) the viewport draws at most while the view moves."""
    return PRESETS[PREVIEW_PRESET]
