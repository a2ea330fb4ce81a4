"""Builds the GLSL stages in ``shaders/`` with GPUShaderCreateInfo (runs on OpenGL, Vulkan, Metal)."""

from __future__ import annotations

import dataclasses
from functools import cache
from pathlib import Path

import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from ..core import contract
from .targets import Target

SHADER_DIR = Path(__file__).resolve().parents[2] / "shaders"


@cache
def glsl(name: str) -> str:
    return (SHADER_DIR / name).read_text(encoding="utf-8")


SPRITE_MARGIN = contract.SPRITE_MARGIN

# Constants the GLSL stages share with their NumPy twin (core/contract.py).
SHARED_DEFINES = contract.defines()
# The uniform blocks, generated from the same tables that chain.pack_frame packs by.
BLOCKS_SOURCE = contract.glsl_struct("FrameData", contract.FRAME_LAYOUT) + contract.glsl_struct(
    "KernelData", contract.KERNEL_LAYOUT
)


def far_shells_source(levels) -> str:
    """FAR_SHELLS: one far_shell() call per coarse pyramid level in ``levels`` (empty: the
    macro is not defined and the far term is left out)."""
    calls = " ".join(f"v *= far_shell(lvl{i}, {i}, pos, w, jitter, d, c_own, r_own);" for i in levels)
    return f"#define FAR_SHELLS {calls}\n" if calls else ""


def build(
    name: str,
    vertex: str,
    fragment: str,
    *,
    vertex_in=(),
    smooth=(),
    flat=(),
    samplers=(),
    outputs=(("VEC4", "out_color"),),
    push=(),
    defines=(),
    frag_prefix: str = "",
    depth_write: bool = False,
) -> gpu.types.GPUShader:
    """One shader from create-info. Every stage sees the FrameData block as ``frame`` and
    the sample kernel as ``kernel``; common.glsl is prepended to both stages."""
    info = gpu.types.GPUShaderCreateInfo()
    info.typedef_source(BLOCKS_SOURCE)
    info.uniform_buf(0, "FrameData", "frame")
    info.uniform_buf(1, "KernelData", "kernel")
    for key, value in SHARED_DEFINES + tuple(defines):
        info.define(key, value)
    for slot, (typ, attr) in enumerate(vertex_in):
        info.vertex_in(slot, typ, attr)
    iface = None
    if smooth or flat:
        iface = gpu.types.GPUStageInterfaceInfo(f"pointao_{name}_iface")
        for typ, var in smooth:
            iface.smooth(typ, var)
        for typ, var in flat:
            iface.flat(typ, var)
        info.vertex_out(iface)
    for slot, (typ, var) in enumerate(samplers):
        info.sampler(slot, typ, var)
    for slot, (typ, var) in enumerate(outputs):
        info.fragment_out(slot, typ, var)
    for typ, var in push:
        info.push_constant(typ, var)
    if depth_write and hasattr(info, "depth_write"):  # 4.5+; Metal writes gl_FragDepth only then
        info.depth_write("ANY")
    common = glsl("common.glsl")
    info.vertex_source(common + glsl(vertex))
    info.fragment_source(common + frag_prefix + glsl(fragment))
    shader = gpu.shader.create_from_info(info)
    del iface
    return shader


_DUMMY = {}


def dummy_texture() -> gpu.types.GPUTexture:
    """A 1x1 texture that outlives every renderer (bind_sampler)."""
    if "tex" not in _DUMMY:
        _DUMMY["tex"] = gpu.types.GPUTexture((1, 1), format="RGBA32F", data=gpu.types.Buffer("FLOAT", 4, [0.0] * 4))
    return _DUMMY["tex"]


def bind_sampler(shader, name: str, tex) -> None:
    """Bind ``tex`` to sampler ``name``, first through a 1x1 texture that outlives every
    renderer: Blender's GL state cache skips a bind that looks redundant, and a texture made
    after a Renderer.free() can take a freed one's place (the same hazard as in
    forget_bound_shader; measured there, guarded here too)."""
    shader.uniform_sampler(name, dummy_texture())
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
        sh = _PROBE["shader"] = build(
            "sprite_probe",
            "sprite_probe_vert.glsl",
            "sprite_probe_frag.glsl",
            vertex_in=(("VEC2", "pos"),),
            push=(("FLOAT", "probe_size"),),
        )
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
        return build(kw.pop("name"), kw.pop("vertex"), kw.pop("fragment"), **kw)


class ShaderCache(dict):
    """A renderer's shaders by their ShaderSpec, each built the first time it is asked for."""

    def shader(self, spec: ShaderSpec) -> gpu.types.GPUShader:
        sh = self.get(spec)
        if sh is None:
            sh = self[spec] = spec.build()
        return sh
