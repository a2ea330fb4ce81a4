"""GPU objects made after a Renderer.free(): Blender's state cache must not keep a freed one."""

import numpy as np

from pointao.pointao_addon.core.frame import ChainConfig, FrameInput, look_at, perspective


def test_every_render_after_a_free_draws_the_points(gpu):
    """A new Renderer per render, cycling through the methods and presets, as the engine and the
    study do. Without shader_lib.forget_bound_shader (and bind_sampler) some of these 30 renders drew
    no point at all (failed 5 runs of 5): the points were drawn with a freed shader's program."""
    from pointao.pointao_addon.gpu.chain import Renderer

    g = np.stack(np.meshgrid(np.arange(8), np.arange(8), np.arange(4), indexing="ij"), -1).reshape(-1, 3)
    pts = np.column_stack([g - [3.5, 3.5, 1.5], np.full(len(g), 0.5)])
    c = [(-9.0, -9.0, -2.0), (9.0, -9.0, -2.0), (9.0, 9.0, -2.0), (-9.0, 9.0, -2.0)]
    floor = np.array([c[0], c[1], c[2], c[0], c[2], c[3]])
    fr = FrameInput(
        128,
        96,
        look_at((14.0, -14.0, 10.0), (0.0, 0.0, 0.0)),
        perspective(0.7, 128 / 96, 1.0, 60.0),
        1.0,
        60.0,
        False,
        pts,
        tri_positions=floor,
        tri_normals=np.tile([0.0, 0.0, 1.0], (6, 1)),
        tri_colors=np.ones((6, 4)),
    )
    configs = [ChainConfig(method="PHONG"), ChainConfig(method="SSAO")] + [
        ChainConfig.from_preset(p, method=m) for m in ("GTAO", "POINTAO") for p in ("DRAFT", "MEDIUM", "HIGH", "ULTRA")
    ]
    drawn = []
    for k in range(30):
        r = Renderer()
        try:
            r.render(fr, configs[k % len(configs)])
            drawn.append(int((r.read_passes(fr, ("Depth",))["_geo"][..., 4] > 0).sum()))
        finally:
            r.free()
    assert drawn[0] > 500 and drawn == [drawn[0]] * len(drawn), drawn
