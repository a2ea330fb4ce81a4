"""The GPU contract (core/contract.py): the uniform blocks that gpu/chain.py packs are those
the shaders read, member by member, on a real GPU; the shared constants reach GLSL with the
values the NumPy twin uses; the settings table is what the Blender properties and the chain
configuration are made of."""

import dataclasses

import numpy as np
import pytest

from pointao.pointao_addon.core import contract, settings
from pointao.pointao_addon.core import reference as ref
from pointao.pointao_addon.core.frame import ChainConfig


def test_packing_puts_each_member_where_the_layout_says():
    block = np.zeros(contract.FRAME_FLOATS, np.float32)
    m = np.arange(16.0).reshape(4, 4)
    contract.put(block, "proj", m)
    first, n, _ = contract.FRAME_OFFSETS["proj"]
    assert n == 16 and np.array_equal(block[first : first + 16], m.T.ravel())  # column-major, as GLSL reads
    contract.put(block, "size", (1.0, 2.0))
    assert list(block[contract.FRAME_OFFSETS["size"][0] :][:4]) == [1.0, 2.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="do not fit"):
        contract.put(block, "size", np.ones(5))
    assert contract.FRAME_FLOATS == 16 * 3 + 4 * 9 + 4 * contract.MAX_LEVELS  # + the occupancy grid (mat4, vec4)


BLOCKS = (("frame", contract.FRAME_LAYOUT), ("kernel", contract.KERNEL_LAYOUT))


def member_reader_glsl():
    """A fragment stage whose pixel i outputs vec4 slot i of FrameData, then of KernelData,
    made from the layout tables."""
    cases, slot = [], 0
    for block, layout in BLOCKS:
        for name, typ, count, _ in layout:
            for k in range(max(count, 1)):
                index = f"[{k}]" if count else ""
                for col in range(4) if typ == "mat4" else (None,):
                    column = "" if col is None else f"[{col}]"
                    cases.append(f"  if (i == {slot}) v = {block}.{name}{index}{column};")
                    slot += 1
    body = "\n".join(cases)
    return (
        slot,
        f"void main()\n{{\n  int i = int(gl_FragCoord.x);\n  vec4 v = vec4(-1.0);\n{body}\n  out_color = v;\n}}\n",
    )


def test_every_member_of_both_blocks_reads_back_from_a_shader(gpu, tmp_path, monkeypatch):
    """Each float of the packed blocks gets its own index as its value; a shader built like
    the chain's (shader_lib.build: generated structs, std140) outputs every vec4 of FrameData
    and KernelData, and the image read back is the blocks: layout, sizes and offsets agree
    with the GLSL."""
    import gpu as bgpu
    from gpu_extras.batch import batch_for_shader

    from pointao.pointao_addon.gpu import shader_lib, targets

    slots, source = member_reader_glsl()
    assert slots * 4 == contract.FRAME_FLOATS + contract.KERNEL_FLOATS
    (tmp_path / "reader_frag.glsl").write_text(source)
    for name in ("common.glsl", "fullscreen_vert.glsl"):
        (tmp_path / name).write_text((shader_lib.SHADER_DIR / name).read_text())
    monkeypatch.setattr(shader_lib, "SHADER_DIR", tmp_path)
    shader_lib.glsl.cache_clear()
    try:
        shader = shader_lib.build("contract", "fullscreen_vert.glsl", "reader_frag.glsl", vertex_in=(("VEC2", "pos"),))
    finally:
        shader_lib.glsl.cache_clear()
    block = np.arange(contract.FRAME_FLOATS, dtype=np.float32)
    kernel = np.arange(contract.FRAME_FLOATS, contract.FRAME_FLOATS + contract.KERNEL_FLOATS, dtype=np.float32)
    frame_ubo = bgpu.types.GPUUniformBuf(targets.float_buffer(block))
    kernel_ubo = bgpu.types.GPUUniformBuf(targets.float_buffer(kernel))
    target = targets.Target((slots, 1), (("slot", "RGBA32F"),))
    tri = batch_for_shader(shader, "TRIS", {"pos": np.array([(-1, -1), (3, -1), (-1, 3)], np.float32)})
    with target.fb.bind():
        bgpu.state.viewport_set(0, 0, slots, 1)
        shader.bind()
        shader.uniform_block("frame", frame_ubo)
        shader.uniform_block("kernel", kernel_ubo)
        tri.draw(shader)
    got = target.read("slot", 4).ravel()
    del tri, target, frame_ubo, kernel_ubo, shader
    np.testing.assert_array_equal(got, np.concatenate([block, kernel]))


def test_packing_fills_every_member(monkeypatch):
    """pack_frame writes each FrameData member (a member added to the table but never
    packed would read zeros); pack_kernel writes the SSAO offsets where the shader reads them."""
    from pointao.pointao_addon.gpu import chain

    from scenes import frame

    written = []
    real = contract.put
    monkeypatch.setattr(
        contract, "put", lambda block, member, value, *a: (written.append(member), real(block, member, value, *a))
    )
    fr = frame(np.array([[0.0, 0.0, 0.0, 0.5], [1.0, 0.0, 0.0, 0.5]]), 32, 24)
    packed = chain.pack_frame(fr, ChainConfig(), ref.level_sizes(32, 24, 3))
    assert sorted(written) == sorted(name for name, *_ in contract.FRAME_LAYOUT)
    assert packed.size == contract.FRAME_FLOATS
    kernel = chain.pack_kernel(ChainConfig(method="SSAO", samples=12)).reshape(-1, 4)
    assert kernel.size == contract.KERNEL_FLOATS and len(kernel) == contract.MAX_LEVELS * contract.MAX_SAMPLES
    np.testing.assert_allclose(kernel[:12, :3], ref.ssao_kernel(12), rtol=1e-6)
    assert not kernel[12:].any()


# values common enough that a shader writes them for other reasons
COMMON = {0.0, 0.25, 0.5, 1.0, 2.0, 3.0, 4.0}
OWN_NUMBERS = {("shade_frag.glsl", 32.0), ("shade_frag.glsl", 0.3)}  # Blinn-Phong (exponent, ambient)


def test_shared_constants_reach_glsl_with_the_twins_values(blender):
    from pointao.pointao_addon.gpu import shader_lib

    defines = dict(shader_lib.SHARED_DEFINES)
    for name in contract.SHARED:
        value = getattr(contract, name)
        if isinstance(value, tuple):
            assert defines[name] == f"int[{len(value)}]({', '.join(map(str, value))})"
        else:
            assert float(defines[name]) == pytest.approx(value, rel=1e-15), name
            assert ("." in defines[name] or "e" in defines[name]) == isinstance(value, float), name
    x, y = np.meshgrid(np.arange(4), np.arange(4))
    assert list(ref.pattern_cell(x, y).ravel()) == list(contract.PATTERN)  # the twin reads the same table
    assert (
        "struct FrameData" in shader_lib.BLOCKS_SOURCE
        and f"level_size[{contract.MAX_LEVELS}]" in shader_lib.BLOCKS_SOURCE
    )
    # no shader carries its own copy of a shared number (nor the struct, nor the pattern table)
    import re

    numbers = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+|\.\d+)")
    for path in sorted(shader_lib.SHADER_DIR.glob("*.glsl")):
        text = re.sub(r"/\*.*?\*/", "", path.read_text(), flags=re.S)
        assert "struct FrameData" not in text and "int[16](0, 8" not in text, path.name
        found = {float(t) for t in numbers.findall(text)}
        for name in contract.SHARED:
            value = getattr(contract, name)
            if isinstance(value, float) and value not in COMMON and (path.name, value) not in OWN_NUMBERS:
                assert value not in found, f"{path.name} writes {name}'s value {value} as a literal"


def test_chain_config_and_the_twin_take_their_defaults_from_the_settings_table():
    fields = {f.name: f.default for f in dataclasses.fields(ChainConfig)}
    for s in settings.SETTINGS:
        if s.chain:
            assert fields[s.name] == s.default, s.name
        else:
            assert s.name not in fields, s.name
    for name, _, default in settings.SCENE_FIELDS:
        assert fields[name] == default
    twin = ref.AOParams()
    for name in settings.TWIN_FIELDS:
        assert getattr(twin, name) == settings.DEFAULTS[name], name
    assert (ChainConfig().levels, ChainConfig().samples) == settings.PRESETS[settings.DEFAULT_PRESET]
    assert ChainConfig().antialias == settings.FINAL_ANTIALIAS


def test_blender_properties_are_the_settings_table(blender, clean_scene):
    import bpy

    props = bpy.types.Scene.bl_rna.properties["pointao"].fixed_type.properties
    for s in settings.SETTINGS:
        p = props[s.name]
        assert p.name == s.label and p.description == s.description, s.name
        value = getattr(clean_scene.pointao, s.name)
        expect = str(s.default) if s.kind == "enum" else s.default
        if s.kind == "vector":
            assert tuple(value) == pytest.approx(s.default), s.name
        elif s.kind == "float":
            assert value == pytest.approx(expect), s.name
        else:
            assert value == expect, s.name
        if s.kind == "enum":
            assert [i.identifier for i in p.enum_items] == [i[0] for i in s.items]
        if s.min is not None:
            assert p.hard_min == pytest.approx(s.min)
    # the scene's settings give the chain configuration's defaults
    cfg = clean_scene.pointao.chain_config(clean_scene)
    for s in settings.SETTINGS:
        if s.chain:
            assert getattr(cfg, s.name) == pytest.approx(s.default), s.name
    # a preset sets levels and samples; changing them by hand makes it Custom
    clean_scene.pointao.preset = "ULTRA"
    assert (clean_scene.pointao.levels, clean_scene.pointao.samples) == settings.PRESETS["ULTRA"]
    clean_scene.pointao.samples = 7
    assert clean_scene.pointao.preset == "CUSTOM"
    clean_scene.pointao.preset = settings.DEFAULT_PRESET
