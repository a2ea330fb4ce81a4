"""Builds the GLSL stages in ``shaders/`` with GPUShaderCreateInfo (runs on OpenGL, Vulkan, Metal)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import gpu

from ..core import contract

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
