"""Anti-aliasing of final renders: n x n sub-pixels per pixel, weighed by Blender's pixel filter
(the Film's Filter Size, Blackman-Harris as Cycles') on the GPU before read-back
(chain.render_passes, resolve_frag.glsl). Cycles' and EEVEE's passes are
pixel-filtered; without it PointAO point-samples a picture whose sphere-scale detail is finer
than a pixel."""

import dataclasses

import bpy  # noqa: F401  (imported first: it provides the gpu module chain.py needs)
import numpy as np
import pytest

from pointao.pointao_addon.core.frame import ChainConfig
from pointao.pointao_addon.core.reference import downsample_passes, film_matrix, film_weight, film_width
from pointao.pointao_addon.core.settings import FILM_FILTER_SIZE, FINAL_ANTIALIAS
from pointao.pointao_addon.gpu.chain import Renderer, render_passes, supersampled

from helpers import BG_DEPTH
from scenes import frame


def test_downsample_filters_each_pass_as_its_meaning_asks():
    ao = np.array([[0.2, 0.4, 1.0, 1.0], [0.6, 0.8, 1.0, 1.0]], np.float32)
    depth = np.array([[3.0, 2.0, BG_DEPTH, BG_DEPTH], [5.0, 4.0, BG_DEPTH, BG_DEPTH]], np.float32)
    depth[0, 2] = 6.0  # a quarter of the second pixel is covered: less than half, so background
    normal = np.zeros((2, 4, 3), np.float32)
    normal[:, :2] = (1.0, 0.0, 0.0)
    normal[0, 1] = (0.0, 1.0, 0.0)
    combined = np.zeros((2, 4, 4), np.float32)
    combined[:, :2] = (0.4, 0.2, 0.1, 1.0)
    combined[0, 2] = (0.4, 0.2, 0.1, 1.0)  # the sub-pixel at depth 6
    normal[0, 2] = (0.0, 0.0, 1.0)
    out = downsample_passes({"AO": ao, "Depth": depth, "Normal": normal, "Combined": combined, "_geo": ao}, 2)
    assert set(out) == {"AO", "Depth", "Normal", "Combined"}  # raw G-buffer data has no meaning at pixel size
    assert out["AO"].shape == (1, 2) and np.allclose(out["AO"], [[0.5, 1.0]])
    # the nearest covered sub-pixel where at least half is covered, never a blend with the background
    assert np.allclose(out["Depth"], [[2.0, BG_DEPTH]])
    half = downsample_passes({"Depth": np.array([[BG_DEPTH, 7.0], [8.0, BG_DEPTH]], np.float32)}, 2)["Depth"]
    assert np.allclose(half, [[7.0]])
    n = 3.0 / np.sqrt(10.0)  # (3, 1, 0) normalised
    assert np.allclose(out["Normal"][0, 0], [n, n / 3.0, 0.0], atol=1e-6) and np.all(out["Normal"][0, 1] == 0)
    assert np.allclose(out["Combined"][0, 1], [0.1, 0.05, 0.025, 0.25])  # premultiplied: a quarter covered


def test_the_pixel_filter_is_blenders_blackman_harris_of_the_film_filter_size():
    """Cycles weighs its samples by a Blackman-Harris window reaching Filter Size pixels from the
    pixel's centre (its film.cpp doubles the user's width for this window); the resolve weighs
    sub-pixels by the same, separably, renormalised where the image ends."""
    x = np.linspace(-2.0, 2.0, 401)
    w = film_weight(x, 1.5)
    assert w.argmax() == 200 and np.isclose(w[200], 1.0)  # 1 at the centre (the window's peak)
    assert np.allclose(w, w[::-1]) and np.all(w[np.abs(x) >= 1.5] == 0) and np.all(w[np.abs(x) < 1.45] > 0)
    assert np.isclose(film_weight(1.0, 1.5), 0.0556, atol=1e-4)  # the next pixel's centre, 2/3 of the way out
    assert np.all(np.diff(w[200:]) <= 1e-12)  # falls off monotonically
    m = film_matrix(30, 3, 1.5)  # 10 pixels of 3 sub-pixels
    assert m.shape == (10, 30) and np.allclose(m.sum(axis=1), 1.0)
    assert np.count_nonzero(m[5]) == 9  # 3 sub-pixels beyond the pixel's own 3 on each side (to 4/3 px < 1.5)
    assert np.count_nonzero(m[0]) == 3 + 3  # at the image's edge only those inside
    box = film_matrix(30, 3, film_width(0.0))
    assert np.allclose(box[4], np.repeat(np.eye(10)[4], 3) / 3)  # 0: the pixel's own sub-pixels' mean
    assert film_width(-1) == 0.0 and film_width(0.1) == 0.5 and film_width(1.5) == 1.5 and film_width(100) == 3.0
    assert FILM_FILTER_SIZE == 1.5  # Blender's default Filter Size


def test_a_new_scene_renders_anti_aliased(clean_scene):
    assert clean_scene.pointao.antialias == str(FINAL_ANTIALIAS) and FINAL_ANTIALIAS > 1
    assert clean_scene.pointao.chain_config(clean_scene).antialias == FINAL_ANTIALIAS
    assert clean_scene.pointao.chain_config(clean_scene).filter_size == clean_scene.render.filter_size == 1.5
    clean_scene.render.filter_size = 0.75
    assert clean_scene.pointao.chain_config(clean_scene).filter_size == 0.75
    assert ChainConfig(antialias=0).clamped().antialias == 1 and ChainConfig(antialias=9).clamped().antialias == 4


@pytest.fixture
def lattice():
    """A square sheet of touching spheres seen from the front, about 2 px a sphere at 48 x 48:
    crevices finer than a pixel."""
    g = np.stack(np.meshgrid(np.arange(-6, 7), np.arange(-6, 7), indexing="ij"), -1).reshape(-1, 2) * 0.5
    pts = np.column_stack([g[:, 0], np.zeros(len(g)), g[:, 1], np.full(len(g), 0.25)])
    back = np.column_stack([g[:, 0] + 0.25, np.full(len(g), 0.45), g[:, 1] + 0.25, np.full(len(g), 0.25)])
    return np.vstack([pts, back])


def test_anti_aliased_ao_converges_to_the_pixel_average(gpu, lattice):
    """Each pixel's AO tends to the mean over its area: the 8 x 8 block means of a render at 8x
    the size. Point-sampled (antialias 1) it is off by the crevices' sub-pixel detail; 2 x 2 and
    4 x 4 get closer, in that order."""
    size = 48
    cfg = ChainConfig.from_preset("DRAFT", blur=False)
    fr = frame(lattice, size, size, eye=(0.0, -8.0, 0.0), fov=0.75)
    r = Renderer()
    try:
        fine = render_passes(r, supersampled(fr, 8), cfg, ("AO", "Depth"), limit=1 << 14)[0]
        target = downsample_passes({"AO": fine["AO"]}, 8, cfg.filter_size)["AO"]  # the same pixel filter
        err = {}
        for n in (1, 2, 4):
            p, _ = render_passes(
                r, fr, ChainConfig.from_preset("DRAFT", blur=False, antialias=n), ("AO", "Depth"), limit=1 << 14
            )
            assert p["AO"].shape == (size, size) and np.all(np.isfinite(p["AO"]))
            assert p["AO"].min() >= 0.0 and p["AO"].max() <= 1.0
            covered = downsample_passes({"Depth": fine["Depth"]}, 8)["Depth"] < BG_DEPTH
            err[n] = float(np.sqrt(np.mean((p["AO"] - target)[covered] ** 2)))
    finally:
        r.free()
    assert err[4] < err[2] < err[1], err
    assert err[4] < 0.5 * err[1], err


def test_anti_aliased_silhouettes_blend_and_the_gpu_resolve_equals_its_twin(gpu, lattice):
    """The GPU resolve (resolve_frag.glsl, only image pixels read back) against its NumPy twin
    on the sub-pixels read back whole; in tiles too (3 x 3 sub-pixels of a 150 x 40 image:
    450 x 120, in two tiles whose edge falls on a whole pixel, 384 sub-pixels from the left)."""
    names = ("Combined", "AO", "Depth", "Normal")
    cfg = ChainConfig.from_preset("DRAFT", antialias=3, transparent=True)
    fr = frame(lattice, 50, 34, eye=(0.0, -8.0, 0.0), fov=0.75)
    r = Renderer()
    try:
        aa, stages = render_passes(r, fr, cfg, names, limit=1 << 14)
        big = supersampled(fr, 3)
        r.render(big, cfg, reuse=False)
        twin = downsample_passes(r.read_passes(big, names), 3, cfg.filter_size)
        others = {}  # the same sub-pixels through other filter widths
        sub = r.read_passes(big, names)
        for size in (0.0, 0.7, 3.0):
            r.config = dataclasses.replace(r.config, filter_size=size)
            others[size] = (r.read_passes(big, names, 3), downsample_passes(sub, 3, size))
        wide = frame(lattice, 150, 40, eye=(0.0, -8.0, 0.0), fov=0.75)
        whole, _ = render_passes(r, wide, cfg, names, limit=1 << 14)
        tiled, tile_stages = render_passes(r, wide, cfg, names, limit=400)
        tile_count = r.tiles
        plain, _ = render_passes(
            r, fr, ChainConfig.from_preset("DRAFT", antialias=1, transparent=True), ("Combined",), 1 << 14
        )
    finally:
        r.free()
    assert [n for n, _ in stages][-1] == "readback" and r.tiles == 0 and tile_count == 2
    assert [n for n, _ in tile_stages] == [n for n, _ in stages if n != "upload"]  # each stage, summed over tiles
    for name in names:
        assert aa[name].shape == twin[name].shape == (34, 50) + twin[name].shape[2:]
        tol = 1e-3 if name == "Normal" else 1e-5  # the normal goes through the octahedral encoding once more
        np.testing.assert_allclose(aa[name], twin[name], atol=tol, rtol=1e-6, err_msg=name)
    for size, (gpu_passes, twin_passes) in others.items():
        for name in names:
            tol = 1e-3 if name == "Normal" else 1e-5
            np.testing.assert_allclose(
                gpu_passes[name], twin_passes[name], atol=tol, rtol=1e-6, err_msg=f"{size} {name}"
            )
    # a wider filter blurs the sheet's edge over more pixels; Depth and Normal are never filtered
    edge = [others[0.0][0], aa, others[3.0][0]]  # widths 0, 1.5 (the default), 3
    partly = [int(((p["Combined"][..., 3] > 0.02) & (p["Combined"][..., 3] < 0.98)).sum()) for p in edge]
    assert partly[0] < partly[1] < partly[2], partly
    assert np.array_equal(others[0.0][0]["Depth"], others[3.0][0]["Depth"])
    for name in ("Depth", "Normal", "Combined"):  # AO near tile edges may differ (fewer neighbours seen)
        np.testing.assert_allclose(tiled[name], whole[name], atol=1e-3, rtol=1e-5, err_msg=f"tiled {name}")
    assert np.abs(tiled["AO"] - whole["AO"]).mean() < 0.02
    alpha = aa["Combined"][..., 3]
    partial = (alpha > 0.05) & (alpha < 0.95)
    assert partial.sum() > 20  # the sheet's edge pixels are partly covered
    assert set(np.unique(np.round(plain["Combined"][..., 3], 3))) <= {0.0, 1.0}  # one sample: all or nothing


def test_furniture_is_drawn_once_at_the_image_size_over_tiles_and_sub_pixels(gpu, lattice):
    """The scale bar of an anti-aliased render that needs tiles (192 x 128 sub-pixels in tiles
    of 128) covers what it covers in a plain render: one bar, not one per tile, not shrunk to
    the sub-pixels' size."""
    fr = frame(lattice, 96, 64, eye=(0.0, -8.0, 0.0), fov=0.75)
    r = Renderer()

    def bar(**kw):
        with_bar, _ = render_passes(r, fr, ChainConfig(method="PHONG", scale_bar=True, **kw), ("Combined",), 128)
        without, _ = render_passes(r, fr, ChainConfig(method="PHONG", **kw), ("Combined",), 128)
        return np.abs(with_bar["Combined"] - without["Combined"]).max(axis=2) > 0.2

    try:
        plain, aa = bar(), bar(antialias=2)
    finally:
        r.free()
    assert plain.sum() > 20
    rows, cols = np.nonzero(aa)
    assert rows.max() < 64 // 2 and cols.max() < 96 // 2  # one bar and label, bottom left (row 0 = bottom)
    assert abs(int(aa.sum()) - int(plain.sum())) < 0.35 * plain.sum()


def test_tiles_only_above_the_gpu_limit_or_the_sub_pixel_budget(gpu, lattice, monkeypatch):
    """A supersampled image is one pass while it fits the GPU and AA_TILE_PIXELS (1920 x 1080
    at 3 x 3 does), tiles beyond either; tiled, the picture is the same."""
    from pointao.pointao_addon.gpu import chain

    fr = frame(lattice, 60, 40, eye=(0.0, -8.0, 0.0), fov=0.75)
    cfg = ChainConfig(method="PHONG", antialias=3)
    assert 1920 * 3 * 1080 * 3 <= chain.AA_TILE_PIXELS
    r = Renderer()
    try:
        one, one_stages = render_passes(r, fr, cfg, ("Combined", "Depth"), limit=1 << 14)
        monkeypatch.setattr(chain, "AA_TILE_PIXELS", 128 * 128)  # 180 x 120 sub-pixels are more
        tiles, tile_stages = render_passes(r, fr, cfg, ("Combined", "Depth"), limit=1 << 14)
        tile_count = r.tiles
    finally:
        r.free()
    assert [n for n, _ in one_stages][-1] == "readback" and tile_count >= 1 and "gbuffer" in dict(tile_stages)
    np.testing.assert_allclose(tiles["Combined"], one["Combined"], atol=1e-5)
    np.testing.assert_array_equal(tiles["Depth"] < BG_DEPTH, one["Depth"] < BG_DEPTH)


def test_a_final_render_frees_each_target_once_no_later_stage_reads_it(gpu, lattice):
    """Renderer.render(release=factor), as render_passes runs final renders: the pyramid, the
    outer levels and the unblurred AO are freed once read, of the G-buffer only the geometry
    the read back needs is left (its depth, colour and thickness freed after their last
    reader), the blurred AO is one channel, and the resolve frees the sub-pixel targets once it has read
    them; the passes are those of a render that keeps every
    target, to the bit, and a later render with reuse runs again what was freed."""
    names = ("Combined", "AO", "Depth", "Normal")
    cfg = ChainConfig.from_preset("MEDIUM", antialias=2)  # PointAO: pyramid, outer levels, AO, blur
    big = supersampled(frame(lattice, 40, 30, eye=(0.0, -8.0, 0.0), fov=0.75), 2)
    r = Renderer()
    try:
        r.render(big, cfg, reuse=False)
        every = set(r.targets)
        kept_all = r.read_passes(big, names, 2)
        r.render(big, cfg, reuse=False, release=2)
        held = {k: [a for a in t.names if t.texture(a) is not None] for k, t in r.targets.items()}
        depth = r.targets["gbuffer"].depth
        blurred = r.targets["ao_blur"].attachments
        released = r.read_passes(big, names, 2)
        after_read = set(r.targets)  # the resolve freed each sub-pixel target once it had read it
        r.render(big, cfg)  # reuse: the freed stages run again
        ran = list(r.ran)
        again = r.read_passes(big, names, 2)
        r.render(big, cfg, reuse=False, release=1)  # at 1 x 1 the read back takes the thickness too
        plain = {k: [a for a in t.names if t.texture(a) is not None] for k, t in r.targets.items()}
    finally:
        r.free()
    assert {"level1", "ao_outer", "ao", "ao_blur"} <= every
    assert held == {"gbuffer": ["geo"], "ao_blur": ["ao"], "combined": ["combined"]} and depth is None
    assert blurred == (("ao", "R32F"),) and after_read == {"resolve"}
    assert plain == {"gbuffer": ["geo", "thick"], "ao_blur": ["ao"], "combined": ["combined"]}
    assert ran == ["gbuffer", "pyramid", "pointao_outer", "pointao", "blur", "shade"]  # the G-buffer was partial
    for name in names:
        np.testing.assert_array_equal(released[name], kept_all[name], err_msg=name)
        np.testing.assert_array_equal(again[name], kept_all[name], err_msg=name)
