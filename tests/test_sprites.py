"""Point sprites against instanced quads, spatial chunks and their frustum culling."""

import numpy as np
import pytest

from pointao.pointao_addon.core import demos
from pointao.pointao_addon.core.frame import ChainConfig, FrameInput, look_at, perspective

from helpers import BG_DEPTH
from scenes import frame

PHONG = ChainConfig(method="PHONG")


def render(fr, cfg, sprites=True):
    from pointao.pointao_addon.gpu.chain import Renderer

    r = Renderer()
    r.use_sprites = sprites
    try:
        r.render(fr, cfg, timing=True)
        out = r.read_passes(fr)
        out["_stats"] = (r.draw_calls, r.chunks_drawn, r.chunks_total, r.sprite_limit)
        return out
    finally:
        r.free()


def argon_views(n=20000, w=160, h=100):
    d = demos.argon(n)
    pts = np.column_stack([d.positions, d.radii])
    aspect = w / h
    views = {
        "outside": (np.array([-40.0, -45.0, 30.0]), np.zeros(3), 0.6),
        "inside": (np.array([3.0, 2.0, 1.0]), np.array([12.0, 4.0, -1.0]), 1.2),  # eye among the atoms
        "edge": (np.array([-30.0, -20.0, 10.0]), np.array([10.0, 5.0, 0.0]), 0.3),  # the block cut by the frame
    }
    for name, (eye, target, fov) in views.items():
        fr = FrameInput(
            w, h, look_at(eye, target), perspective(fov, aspect, 0.05, 300.0), 0.05, 300.0, False, pts, d.colors
        )
        yield name, fr


@pytest.fixture
def small_chunks(monkeypatch):
    from pointao.pointao_addon.gpu import geometry

    monkeypatch.setattr(geometry, "CHUNK_POINTS", 700)


def test_the_gpu_draws_point_sprites(gpu):
    from pointao.pointao_addon.gpu.shader_lib import sprite_limit

    assert sprite_limit() >= 32  # llvmpipe: 250 (it draws up to 255)


@pytest.mark.parametrize("cfg", [PHONG, ChainConfig(method="POINTAO")], ids=["phong", "pointao"])
def test_sprites_and_quads_give_the_same_gbuffer(gpu, small_chunks, cfg):
    for name, fr in argon_views():
        q, s = render(fr, cfg, sprites=False), render(fr, cfg, sprites=True)
        cq, cs = q["Depth"] < BG_DEPTH, s["Depth"] < BG_DEPTH
        # a grazing pixel or two: the quad's edge is tangent to the silhouette (the sprite
        # has a margin; the float64 ray cast sides with the sprite there)
        assert np.count_nonzero(cq != cs) <= 3, name
        both = cq & cs
        dz = np.abs(q["Depth"] - s["Depth"])[both]
        assert np.count_nonzero(dz > 1e-4 * q["Depth"][both]) <= 3, name
        cos = np.sum(q["Normal"][both] * s["Normal"][both], axis=-1)
        assert np.count_nonzero(cos < 0.9999) <= 3, name
        assert np.percentile(np.abs(q["AO"] - s["AO"]), 99.9) < 0.01, name


def test_frustum_culling_drops_chunks_out_of_view_and_nothing_else(gpu, small_chunks, monkeypatch):
    from pointao.pointao_addon.gpu import geometry

    views = dict(argon_views())
    for name in ("inside", "edge"):
        fr = views[name]
        culled = render(fr, PHONG)
        calls, drawn, total, _ = culled["_stats"]
        assert total > 20 and drawn < total, name
        monkeypatch.setattr(geometry.PointBatch, "chunk_views", _everything_in_view(geometry.PointBatch.chunk_views))
        full = render(fr, PHONG)
        monkeypatch.undo()
        monkeypatch.setattr(geometry, "CHUNK_POINTS", 700)
        assert full["_stats"][1] == total
        np.testing.assert_array_equal(culled["Depth"], full["Depth"])
        np.testing.assert_array_equal(culled["Combined"], full["Combined"])


def _everything_in_view(chunk_views):
    def every_chunk(self, fr, offset):
        visible, bound = chunk_views(self, fr, offset)
        return np.ones_like(visible), bound

    return every_chunk


def test_spheres_larger_than_a_sprite_fall_back_to_quads(gpu):
    from pointao.pointao_addon.gpu.shader_lib import sprite_limit

    # a sphere filling most of a 600 x 400 image (> the sprite limit) and small ones around it
    pts = [[0.0, -3.0, 0.0, 1.5], [2.0, 2.0, 0.5, 0.2], [-2.5, 3.0, -0.8, 0.3]]
    fr = frame(pts, width=600, height=400)
    q, s = render(fr, PHONG, sprites=False), render(fr, PHONG, sprites=True)
    assert 2 * 1.5 * fr.pixels_per_unit_coeff() / 3.0 > sprite_limit()
    assert s["_stats"][0] == 3  # sprites, quads, shade
    cq, cs = q["Depth"] < BG_DEPTH, s["Depth"] < BG_DEPTH
    assert np.count_nonzero(cq != cs) <= 3
    np.testing.assert_allclose(s["Depth"][cq & cs], q["Depth"][cq & cs], rtol=1e-5)


def test_grid_chunks_is_a_stable_permutation():
    from pointao.pointao_addon.gpu.geometry import grid_chunks

    rng = np.random.default_rng(0)
    xyz = np.concatenate([rng.uniform(0, 10, (5000, 3)), np.tile([[1.0, 1.0, 1.0]], (5, 1))])  # + duplicates
    xyz[:, 2] *= 1e-9  # a flat cloud (one cell thick)
    order, starts = grid_chunks(xyz, 400)
    assert sorted(order.tolist()) == list(range(len(xyz)))
    assert starts[0] == 0 and starts[-1] == len(xyz) and np.all(np.diff(starts) > 0)
    assert 5 <= len(starts) - 1 <= 60
    dup = np.flatnonzero(np.isin(order, np.arange(5000, 5005)))
    assert np.all(np.diff(order[dup]) == 1)  # duplicates in their order, side by side


def test_colours_go_to_the_vertex_buffer_as_16_bit_units_rounded_to_nearest(gpu):
    from pointao.pointao_addon.gpu.geometry import unit_u16

    rng = np.random.default_rng(5)
    c = rng.random((4000, 4)).astype(np.float32)
    c[0] = (-0.5, 1.5, 0.5 / 65535, 1.0)  # clamped; a tie rounds to even
    c[1] = (np.float32(1.5 / 65535), 1e-9, 0.0, 0.999995)
    want = np.rint(np.clip(c, 0.0, 1.0) * np.float32(65535.0)).astype(np.uint16)
    got = unit_u16(c)
    assert got.dtype == np.uint16 and got.shape == c.shape and got.flags.c_contiguous
    np.testing.assert_array_equal(got, want)
    assert got[0].tolist() == [0, 65535, 0, 65535] and got[1, 0] == 2


def test_occlusion_culling_drops_hidden_chunks_and_changes_no_pixel(gpu, small_chunks, monkeypatch):
    from pointao.pointao_addon.gpu import passes
    from pointao.pointao_addon.gpu.chain import Renderer

    monkeypatch.setattr(passes, "OCCLUSION_MIN_POINTS", 0)  # a small cloud: culled all the same

    rng = np.random.default_rng(5)
    side = (30000 / 0.8) ** (1 / 3)
    pts = np.column_stack([rng.uniform(-side / 2, side / 2, (30000, 3)), np.full(30000, 0.5)])
    fr = FrameInput(
        320,
        200,
        look_at(np.array([-2.0, -2.5, 1.5]) * side, np.zeros(3)),
        perspective(0.5, 1.6, 1.0, 10 * side),
        1.0,
        10 * side,
        False,
        pts,
    )
    out = {}
    for occlusion in (True, False):
        r = Renderer()
        r.occlusion = occlusion
        try:
            r.render(fr, ChainConfig(method="POINTAO"), timing=True)
            out[occlusion] = (r.read_passes(fr), r.chunks_drawn, r.chunks_total)
        finally:
            r.free()
    (culled, drawn, total), (full, all_drawn, _) = out[True], out[False]
    print(f"chunks drawn {drawn} of {total}")
    assert all_drawn == total and drawn < total  # the cube's front chunks hide some behind them
    for name in ("Combined", "AO", "Depth", "Normal"):
        np.testing.assert_array_equal(culled[name], full[name])


def test_batches_too_large_for_the_contact_term_skip_its_variant_and_look_the_same(gpu, monkeypatch):
    from pointao.pointao_addon.core import contact
    from pointao.pointao_addon.gpu import passes

    fr = dict(argon_views(n=4000, w=96, h=64))["outside"]
    cfg = ChainConfig(method="POINTAO")
    monkeypatch.setattr(contact, "MAX_POINTS", 1000)  # every batch is larger: coefficients 0, V = 1
    assert not passes.contact_needed(fr)
    skipped = render(fr, cfg)
    monkeypatch.setattr(passes, "contact_needed", lambda frame: True)  # the variant with zero coefficients
    drawn = render(fr, cfg)
    for name in ("Combined", "AO", "Depth", "Normal"):
        np.testing.assert_array_equal(skipped[name], drawn[name])


@pytest.mark.parametrize("distance", [1.0, 4.0], ids=["resolved", "sub-pixel-contact"])
def test_sprites_hidden_behind_the_depth_drawn_so_far_are_dropped_and_no_pixel_changes(
    gpu, small_chunks, monkeypatch, distance
):
    """In the later occlusion rounds each sprite is tested against the depth tiles on the GPU
    (gbuffer_sprites_vert.glsl, Renderer.cull_sprites; an anti-aliased 3.5M-atom frame draws
    its G-buffer about 1.6x as fast). The same pixels as without the test, anti-aliased; and
    the test really drops sprites: told that every tile lies at depth 0, the later rounds draw
    nothing and only the first round's spheres are left. From 4x as far the spheres are below
    2 px and the sprites carry the contact term (its shader variant)."""
    import gpu as gpu_module

    from pointao.pointao_addon.gpu import passes
    from pointao.pointao_addon.gpu.chain import Renderer, render_passes, supersampled

    monkeypatch.setattr(passes, "OCCLUSION_MIN_POINTS", 0)
    d = demos.argon(30000)
    fr = FrameInput(
        300,
        200,
        look_at(distance * np.array([-40.0, -45.0, 30.0]), np.zeros(3)),
        perspective(0.6, 1.5, 1.0, 300.0 * distance),
        1.0,
        300.0 * distance,
        False,
        np.column_stack([d.positions, d.radii]),
        d.colors,
    )
    assert passes.contact_needed(supersampled(fr, 2)) == (distance > 1)
    true_tiles = passes.depth_tiles

    def hiding(ctx):
        tiles = true_tiles(ctx)  # the chunks' test on the CPU keeps the true depths
        t = ctx.targets["occlusion_tiles"]
        with t.fb.bind():
            t.fb.clear(color=(0.0, 0.0, 0.0, 0.0))
        gpu_module.state.viewport_set(0, 0, *ctx.full_size)
        return tiles

    def draw(cull, tiles=true_tiles):
        monkeypatch.setattr(passes, "depth_tiles", tiles)
        r = Renderer()
        r.cull_sprites = cull
        try:
            cfg = ChainConfig(method="POINTAO", antialias=2)
            return render_passes(r, fr, cfg, ("Combined", "AO", "Depth", "Normal"), limit=1 << 14)[0]
        finally:
            r.free()

    culled, full, first = draw(True), draw(False), draw(True, hiding)
    for name in ("Combined", "AO", "Depth", "Normal"):
        np.testing.assert_array_equal(culled[name], full[name], err_msg=name)
    covered, left = (full["Depth"] < BG_DEPTH).sum(), (first["Depth"] < BG_DEPTH).sum()
    print(f"pixels covered {covered}, by the first round alone {left}")
    assert 0 < left < 0.8 * covered
