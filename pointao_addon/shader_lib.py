"""Builds the GLSL stages in ``shaders/`` with GPUShaderCreateInfo (runs on OpenGL, Vulkan, Metal)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import gpu

SHADER_DIR = Path(__file__).resolve().parent.parent / "shaders"


@cache
def glsl(name: str) -> str:
    return (SHADER_DIR / name).read_text(encoding="utf-8")


def level_calls_source(levels) -> str:
    """ACCUMULATE_LEVELS: one accumulate_level() call per pyramid level in ``levels``."""
    calls = " ".join(f"accumulate_level(lvl{i}, {i}, px, total, used);" for i in levels)
    return f"#define ACCUMULATE_LEVELS {calls}\n"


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
    info.typedef_source(glsl("frame_data.glsl"))
    info.uniform_buf(0, "FrameData", "frame")
    info.uniform_buf(1, "KernelData", "kernel")
    for key, value in defines:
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
