"""The GPU contract: what the GLSL stages and their NumPy twin (core/reference.py) share.

One table each for the uniform blocks' layout (FRAME_LAYOUT, KERNEL_LAYOUT) and for the
constants (the module-level names in SHARED). gpu/shader_lib.py turns them into the GLSL
structs and ``#define``s every stage is built with, gpu/chain.py packs the blocks by member
name with ``put``, and the twin reads the same constants, so a number lives here only.
tests/test_contract.py reads every member back from a real shader.
"""

from __future__ import annotations

import numpy as np

# ---------------------------------------------------------------- array sizes
MAX_LEVELS = 8  # pyramid levels the shaders are built for (FrameData.level_size)
MAX_SAMPLES = 64  # samples per level (KernelData)
PATTERN_SIDE = 4  # the interleaved pattern's tile is PATTERN_SIDE x PATTERN_SIDE pixels
PATTERN_CELLS = PATTERN_SIDE * PATTERN_SIDE  # cells of that tile (rotation and direction sets)
PATTERN = (0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5)  # cell of each pixel of a 4 x 4 tile, row by row

# ---------------------------------------------------------------- depths
BACKGROUND_Z = 3.0e38  # view depth the AO stages write on background
DEPTH_START = 3.4e38  # a depth beyond every other: where a search for the nearest begins
PASS_BACKGROUND_DEPTH = 1.0e10  # the Depth pass on background (Blender's convention)

# ---------------------------------------------------------------- sampling
NEAR_STEPS = 8  # ray points looked up in the near shell (level 0); 4 until 24 Dec 2026 (see LAYER_GAIN)
FAR_STEPS = 3  # ray points looked up in each far shell (levels 1..L-1)
GOLDEN = 0.6180339887498949  # fractional part of the golden ratio
JITTER = 0.7548776662466927  # 1 / plastic number: step jitter, independent of the directions
GTAO_STEPS = 4  # depth reads per side of a GTAO slice
GTAO_FADE = 0.4  # GTAO: the last 40 % of the distance fades the horizon out

# ---------------------------------------------------------------- G-buffer meaning
SURFACE_MARK = -1.0  # thickness a mesh face writes into the G-buffer
SURFACE_THICKNESS = 1.0  # a face is solid this many scene diameters behind its front
OWN_SPHERE = 0.05  # a looked-up sphere whose centre is within this many radii of P's is P's
LAYER_TEXELS = 2.0  # the pyramid's front layer is at least this many source texels deep
CONTACT_PX_LO = 0.5  # sphere radius in pixels below which the contact term stands in for the near shell
CONTACT_PX_HI = 2.0  # ... and from which the screen-space near shell alone is used
SPRITE_MARGIN = 0.25  # pixels added to a point sprite's side for rounding (common.glsl sprite_side)
CONTACT_RADII = 2.0  # reach of the contact term in radii of the sphere it belongs to (core/contact.py)
UNRESOLVED_LAYER = 2.0  # near shell: a sphere drawn below UNRESOLVED_PX px radius stands for a layer this
UNRESOLVED_PX = 2.0  # ... many diameters deep; so does one whose diameter is below UNRESOLVED_STEPS x the
UNRESOLVED_STEPS = 1.5  # ... step between the ray's points (they skip the spheres between them). The study's
# figures are the same from 1.5 to 2 (vortex's tracers at 960 x 540: diameter 0.93 steps); 3 takes in argon's
# touching spheres (2.55 steps at 30,000 atoms) and darkens them 0.035 too far; the 99,024-atom demo is at 1.68
LAYER_GAIN = 0.3  # near shell: a ray point inside such a layer (behind its front by less than UNRESOLVED_LAYER
# diameters) dims the ray by exp(-LAYER_GAIN L / diameter), L the stretch of ray the point stands for (the step
# R_0 / NEAR_STEPS, the first point's distance from P; with a full step for it too: autzen 0.0383 / 0.877 and
# 0.0487 / 0.851 against 0.0368 / 0.879 and 0.0473 / 0.855, after the seen-half contact value): a rough layer
# of optical depth LAYER_GAIN per diameter of path (1.5 x a packing fraction of 0.2); a ray
# point behind the layer's back whose previous point lay in front of it has crossed the layer: blocked. Until 24
# Dec 2026 a point inside the layer blocked outright, so the layer darkened with every point looked up (autzen's
# bias -0.027 at 8 points, 320 x 180). RMSE / correlation at 320 x 180 and 960 x 540 (benchmarks/accuracy_quick.py),
# 4 points and blocking -> 8 points and this: autzen 0.0437 / 0.821 -> 0.0446 / 0.839 and 0.0514 / 0.826 ->
# 0.0487 / 0.851, vortex 0.041 -> 0.035 and 0.049 -> 0.039, argon 0.0558 -> 0.0576 and 0.0616 -> 0.0621, cluster
# and cavity within 0.001. Autzen's RMSE / correlation and vortex's RMSE at 960 x 540 for gains 0 / 0.1 / 0.2 / 0.3
# / 0.5 / 1: 0.0488 / 0.839, 0.0474 / 0.846, 0.0476 / 0.849, 0.0487 / 0.851, 0.0513 / 0.852, 0.0558 / 0.851;
# vortex 0.0421, 0.0405, 0.0397, 0.0392, 0.0389, 0.0399 (at 320 x 180 the same order). 0.2 has the lowest summed
# RMSE by 0.001, 0.3 a correlation on autzen above 0.85 (the study's target): 0.3 kept. Again with L the stretch
# and the seen-half contact value, autzen + vortex RMSE at 320 / 960 for 0.2 / 0.3 / 0.5: 0.0714 / 0.0869, 0.0721 /
# 0.0866, 0.0745 / 0.0874
SEEN_PX_LO = 0.5  # the G-buffer's contact value of a sphere drawn below this radius in pixels is the mean of V over
SEEN_PX_HI = 1.0  # ... the half of the sphere the eye sees (blended up to this radius; contact.seen_visibility),
SEEN_NORMALS = 8  # ... over this many normals: a pixel that holds a whole sphere shows all of that half. Autzen at
# 320 x 180 (spheres of 0.54 sub-pixels' radius), RMSE / correlation: 0.0446 / 0.839 -> 0.0383 / 0.877 (16 normals:
# 0.0375 / 0.880; the plain mean, each normal alike, 0.0492 / 0.857: it takes in the parts hidden behind neighbours);
# the other scenes and 960 x 540 within 0.0005 (their spheres are resolved, or the screen-space shells carry them)
GRID_CELLS = 64  # the occupancy grid (core/occupancy.py) has about GRID_CELLS^3 voxels in all,
GRID_MAX_SIDE = 256  # ... and at most this many along its longest side
GRID_PAD = 2  # voxels added around the points' box on every side (the outermost stay empty)
GRID_GAIN = 4.0  # the far shells take GRID_GAIN x the grid's optical depth behind a front (tuned on the study's
# five scenes at once: RMSE summed over them 0.278 at 2, 0.277 at 4, 0.281 at 8, 320 x 180; checked again after
# the joint shells and unresolved layers: 0.248 at 2, 0.243 at 4, 0.243 at 8)
NEAR_GRID_GAIN = 1.0  # the near shell: the stretch of a ray that runs behind the fronts it looks up (hidden from
# the G-buffer; not blocked by the front's sphere or layer) is dimmed by exp(-NEAR_GRID_GAIN c L / h), L its length,
# c the grid at its middle (one look-up per ray): a tree's crown in a LIDaR scan, whose back opens onto the sky, is
# matter there. 1 is the optical depth of evenly spread spheres; RMSE summed over the study's five scenes at
# 320 x 180: 0.233 at 0, 0.227 at 0.5, 0.229 at 1 (autzen's correlation 0.69, 0.75, 0.79); at 960 x 540 1 is best

# ---------------------------------------------------------------- filters
BLUR_POWER_MAX = 32.0  # the blur's normal weight max(<n_q, n_P>, 0)^power on resolved spheres and faces
BLUR_SPHERE_PX = 2.0  # sphere radius in pixels from which the blur keeps the crevices sharp
BLUR_POWER_MIN = 2.0  # ... and the soft power on spheres smaller than BLUR_SOFT_PX pixels
BLUR_SOFT_PX = 0.5
BLUR_GAP_PX = 8.0  # the blur's depth tolerance grows by this many pixels' footprint
UPSAMPLE_GAP_PX = 16.0  # ... and the far shells' depth-aware upsampling's by this many
UPSAMPLE_NORMAL_POWER = 8.0  # ... and on spheres the G-buffer resolves (screen_weight) a coarse texel also weighs
# max(<n_q, n_P>, 0)^this: far(P) is that of P's hemisphere. RMSE at 320 x 180 (cluster, cavity, argon, autzen,
# vortex): without it and the near shell's grid 0.028, 0.040, 0.074, 0.049, 0.052; this alone 0.027, 0.040, 0.062,
# 0.050, 0.055 (16: the same within 0.001); both 0.026, 0.040, 0.060, 0.049, 0.054
UPSAMPLE_FLOOR = 1.0e-4  # weight every accepted low-resolution texel keeps (no division by 0)

# the constants above that reach GLSL as #defines (floats written so GLSL reads a float)
SHARED = (
    "MAX_LEVELS",
    "MAX_SAMPLES",
    "PATTERN_SIDE",
    "PATTERN_CELLS",
    "PATTERN",
    "BACKGROUND_Z",
    "DEPTH_START",
    "PASS_BACKGROUND_DEPTH",
    "NEAR_STEPS",
    "FAR_STEPS",
    "GOLDEN",
    "JITTER",
    "GTAO_STEPS",
    "GTAO_FADE",
    "SURFACE_MARK",
    "SURFACE_THICKNESS",
    "OWN_SPHERE",
    "LAYER_TEXELS",
    "CONTACT_PX_LO",
    "CONTACT_PX_HI",
    "SPRITE_MARGIN",
    "BLUR_POWER_MAX",
    "BLUR_SPHERE_PX",
    "BLUR_POWER_MIN",
    "BLUR_SOFT_PX",
    "BLUR_GAP_PX",
    "UPSAMPLE_GAP_PX",
    "UPSAMPLE_FLOOR",
    "UPSAMPLE_NORMAL_POWER",
    "CONTACT_RADII",
    "UNRESOLVED_LAYER",
    "UNRESOLVED_PX",
    "UNRESOLVED_STEPS",
    "LAYER_GAIN",
    "SEEN_PX_LO",
    "SEEN_PX_HI",
    "SEEN_NORMALS",
    "GRID_GAIN",
    "NEAR_GRID_GAIN",
)

# ---------------------------------------------------------------- uniform blocks
# (member, GLSL type, array length or 0, what it holds). Only vec4 and mat4 members, so the
# std140 layout is the members one after the other, with no padding.
FRAME_LAYOUT = (
    ("view", "mat4", 0, "local-origin world -> view space"),
    ("proj", "mat4", 0, "view -> clip"),
    ("size", "vec4", 0, "W, H, 1/W, 1/H"),
    ("clip", "vec4", 0, "near, far, is_ortho, ppu_coeff = (H/2) * P[1][1]"),
    ("scene", "vec4", 0, "z_lo, D, 1/D, depth bias (in units of D)"),
    ("ao", "vec4", 0, "r0, reach unit u (scene units), strength, thickness scale"),
    ("ao2", "vec4", 0, "levels, samples, depth scaling c, SSAO radius (scene units)"),
    ("light", "vec4", 0, "light direction (view space, unit), SSAO strength"),
    ("background", "vec4", 0, "premultiplied RGBA of the background"),
    ("shade", "vec4", 0, "show AO only, unused, blur tolerance (scene units), unused"),
    ("level_size", "vec4", MAX_LEVELS, "pyramid level sizes (w, h, 0, 0)"),
    ("grid", "mat4", 0, "view space -> the occupancy grid's voxel coordinates (voxel centres at integers)"),
    ("grid_size", "vec4", 0, "the occupancy grid's nx, ny, nz, 1 / voxel side (scene units)"),
)
KERNEL_LAYOUT = (("v", "vec4", MAX_LEVELS * MAX_SAMPLES, "[level * MAX_SAMPLES + sample]: xyz offset, w length"),)
FLOATS = {"vec4": 4, "mat4": 16}


def offsets(layout) -> dict:
    """member -> (first float, floats, GLSL type) in the packed block."""
    out, at = {}, 0
    for name, typ, count, _ in layout:
        n = FLOATS[typ] * max(count, 1)
        out[name] = (at, n, typ)
        at += n
    return out


FRAME_OFFSETS = offsets(FRAME_LAYOUT)
KERNEL_OFFSETS = offsets(KERNEL_LAYOUT)
FRAME_FLOATS = sum(n for _, n, _ in FRAME_OFFSETS.values())
KERNEL_FLOATS = sum(n for _, n, _ in KERNEL_OFFSETS.values())


def put(block: np.ndarray, member: str, value, layout_offsets=FRAME_OFFSETS) -> None:
    """Write ``value`` (a 4x4 matrix is written column-major, as GLSL reads it) into
    ``member`` of a packed block; a shorter value fills the member's first floats."""
    first, n, typ = layout_offsets[member]
    v = np.asarray(value, np.float64)
    flat = (v.T if typ == "mat4" else v).ravel()
    if flat.size > n:
        raise ValueError(f"{flat.size} floats do not fit {member} ({n})")
    block[first : first + flat.size] = flat


def glsl_struct(name: str, layout) -> str:
    """The GLSL struct of a layout table."""
    lines = [f"struct {name} {{"]
    for member, typ, count, note in layout:
        lines.append(f"  {typ} {member}{f'[{count}]' if count else ''}; /* {note} */")
    return "\n".join(lines) + "\n};\n"


def glsl_literal(value) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float, tuple)):
        raise TypeError(f"no GLSL literal for {value!r}")
    if isinstance(value, tuple):  # a table of ints (the pattern)
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            raise TypeError(f"only tables of ints go to GLSL, not {value!r}")
        return f"int[{len(value)}]({', '.join(str(v) for v in value)})"
    if isinstance(value, int):
        return str(value)
    text = repr(float(value))
    return text if any(c in text for c in ".e") else text + ".0"


def defines() -> tuple:
    """(name, GLSL literal) of every shared constant."""
    g = globals()
    return tuple((name, glsl_literal(g[name])) for name in SHARED)
