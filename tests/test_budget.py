"""The viewport's point budget: a subsample of even density on screen while the view moves,
drawn on the real GPU; the still view and final renders draw every point."""

import numpy as np
import pytest

from pointao.pointao_addon.core import demos
from pointao.pointao_addon.core.frame import ChainConfig, FrameInput, look_at, perspective, preview_config


def test_budget_counts_spread_the_budget_evenly_over_the_screen():
    from pointao.pointao_addon.core.budget import budget_counts

    counts = np.array([1000, 1000, 1000, 50, 400])
    areas = np.array([100.0, 100.0, 400.0, 100.0, np.inf])
    k = budget_counts(counts, areas, 1000)
    assert np.all(k <= counts) and k[4] == 400  # the chunk reaching the eye is drawn whole
    assert abs(int(k.sum()) - 1000) <= len(counts)  # the budget, up to rounding up per chunk
    assert (
        k[0] == k[1] and abs(k[2] - 4 * k[0]) <= 4
    )  # points per pixel alike: 4x the area, 4x the points (each rounded up)
    assert k[3] == 50  # a sparse chunk keeps all it has, the others share what it leaves
    np.testing.assert_array_equal(budget_counts(counts, areas, 10_000), counts)  # enough for all: all


def test_chunk_dimensions_tell_a_line_a_surface_and_a_volume_apart(gpu):
    from pointao.pointao_addon.gpu.chain import Renderer

    rng = np.random.default_rng(2)
    g = np.arange(200)
    sheet = np.column_stack([np.repeat(g, 200), np.tile(g, 200), rng.normal(0, 0.05, 40000), np.full(40000, 0.35)])
    block = demos.argon(40000)
    cube = np.column_stack([block.positions, block.radii])
    t = np.linspace(0, 400, 40000)
    line = np.column_stack([t, 0.3 * t + rng.normal(0, 0.05, 40000), rng.normal(0, 0.05, 40000), np.full(40000, 0.35)])
    r = Renderer()
    try:
        for pts, want in ((sheet, 2.0), (cube, 3.0), (line, 1.0)):
            fr = FrameInput(64, 64, np.eye(4), perspective(0.6, 1.0, 0.1, 1e3), 0.1, 1e3, False, pts)
            r.upload(fr)
            (batch,) = r.point_batches.values()
            full = np.diff(batch.starts) > 1000  # chunks cut by the edge of the data are thinner
            assert np.median(batch.chunk_shape()[0][full]) == pytest.approx(want, abs=0.25)
    finally:
        r.free()


def argon_frame(n=120_000, w=256, h=144):
    d = demos.argon(n)
    pts = np.column_stack([d.positions, d.radii])
    eye, aspect = np.array([-95.0, -110.0, 75.0]), w / h
    return FrameInput(
        w, h, look_at(eye, np.zeros(3)), perspective(0.5, aspect, 1.0, 500.0), 1.0, 500.0, False, pts, d.colors
    )


def blocks(img, k=8):
    h, w = img.shape[0] // k * k, img.shape[1] // k * k
    return img[:h, :w].reshape(h // k, k, w // k, k, *img.shape[2:]).mean((1, 3))


def passes_of(r, fr, cfg):
    r.render(fr, cfg, timing=True)
    return r.read_passes(fr, ("Combined", "AO", "Depth"))


def test_a_budgeted_frame_is_close_to_the_full_one_and_the_still_frame_is_unchanged(gpu):
    from pointao.pointao_addon.gpu.chain import Renderer

    fr = argon_frame()
    medium = ChainConfig.from_preset("MEDIUM", method="POINTAO")
    r, fresh = Renderer(), Renderer()
    try:
        full = passes_of(fresh, fr, preview_config(medium, 0))
        assert fresh.points_drawn == fr.point_count
        budget = 20_000
        thin = passes_of(r, fr, preview_config(medium, budget))
        assert "gbuffer" in r.ran and r.points_drawn < 0.3 * fr.point_count
        assert r.points_drawn <= 1.05 * budget
        fg_full, fg_thin = full["Depth"] < 1e9, thin["Depth"] < 1e9
        # the grown spheres close the block: its outline stays, roughened (4 % at 6x fewer points)
        assert np.count_nonzero(fg_full != fg_thin) < 0.06 * fg_full.sum()
        both = fg_full & fg_thin
        # the picture at the scale of a few spheres (8 x 8 pixel means; single pixels see other spheres)
        diff = np.abs(blocks(thin["Combined"][..., :3]) - blocks(full["Combined"][..., :3]))
        ao_diff = np.abs(blocks(thin["AO"]) - blocks(full["AO"]))
        print(
            f"budget {budget} of {fr.point_count}: 8 x 8 means differ by {diff.mean():.4f} (Combined), "
            f"{ao_diff.mean():.4f} (AO); AO mean {thin['AO'][both].mean():.3f} against {full['AO'][both].mean():.3f}"
        )
        # 0.022 (Combined) and 0.040 (AO) measured at the default thickness 6: the thinned, grown spheres' clumps
        assert diff.mean() < 0.03 and ao_diff.mean() < 0.045
        # the AO reach is the frame's: about the same darkening on average, not a much stronger or weaker one.
        # 0.065 darker: the thinned near shell finds fewer neighbours (near alone 0.78 against 0.72), so more
        # rays go on to the far shells, which count only the rays the near shell lets through (0.038 darker
        # when they counted every ray; 0.062 before the grown spheres kept their own thickness); 0.080 since the
        # near shell's rays hidden behind fronts are dimmed by the occupancy grid (NEAR_GRID_GAIN; 0.068 at 0):
        # behind the grown spheres more of them are hidden
        assert abs(thin["AO"][both].mean() - full["AO"][both].mean()) < 0.09
        assert np.abs(thin["Combined"] - full["Combined"]).max() > 0.05  # but it is a subsample
        # the view keeps still: every point again, the same pixels as a renderer that never thinned
        again = passes_of(r, fr, preview_config(medium, 0))
        assert r.points_drawn == fr.point_count
        for name in ("Combined", "AO", "Depth"):
            np.testing.assert_array_equal(again[name], full[name])
        r.use_sprites = False  # instanced quads only (no point sprites on this GPU): no budget
        passes_of(r, fr, preview_config(medium, budget))
        assert r.points_drawn == fr.point_count
    finally:
        r.free()
        fresh.free()


def test_final_renders_ignore_the_budget(gpu):
    from pointao.pointao_addon.gpu.chain import Renderer, render_passes

    fr = argon_frame(60_000, 128, 72)
    cfg = ChainConfig.from_preset("MEDIUM", method="POINTAO", antialias=2)
    out = {}
    for budget in (0, 5000):
        r = Renderer()
        try:
            out[budget], _ = render_passes(
                r, fr, ChainConfig(**{**cfg.__dict__, "point_budget": budget}), ("Combined", "AO", "Depth"), 16384
            )
            assert r.points_drawn == fr.point_count
        finally:
            r.free()
    for name in ("Combined", "AO", "Depth"):
        np.testing.assert_array_equal(out[5000][name], out[0][name])


def test_navigating_frames_draw_at_most_the_cap_of_points_per_pixel(gpu):
    """preview_budget: the user's budget, at most PREVIEW_POINTS_PER_PIXEL points per pixel of the
    navigating frame, or the points thinned 16 times up to 150,000 where that is more; the
    G-buffer keeps each chunk's budget_floor beyond it (argon's 120,000 points at 256 x 144:
    7,425, a sixteenth of the 118,795 in the block, above the 4,608 of 0.125 per pixel)."""
    from pointao.pointao_addon.core.frame import PREVIEW_POINTS_PER_PIXEL, preview_budget
    from pointao.pointao_addon.gpu.chain import Renderer

    per_pixel = int(PREVIEW_POINTS_PER_PIXEL * 640 * 360)
    assert preview_budget(1_000_000, 640, 360) == per_pixel == 28_800
    assert preview_budget(1_000_000, 640, 360, 110_000) == per_pixel  # autzen: the per-pixel cap
    assert preview_budget(1_000_000, 640, 360, 2_000_000) == 125_000  # the lidar demo: 16x fewer
    assert preview_budget(1_000_000, 640, 360, 14_614_901) == 150_000  # the paper's scan: at most 150,000
    assert preview_budget(5_000, 640, 360, 2_000_000) == 5_000  # a smaller budget of the user's stands
    assert preview_budget(0, 640, 360) == 0  # 0: every point, no cap
    assert preview_budget(1_000_000, 640, 360, per_pixel=0) == 1_000_000  # no cap
    assert preview_budget(1_000_000, 1, 1, per_pixel=0.25) == 1  # never 0 (that would mean every point)
    fr = argon_frame()
    medium = ChainConfig.from_preset("MEDIUM", method="POINTAO")
    cap = preview_budget(1_000_000, fr.width, fr.height, fr.point_count)
    r = Renderer()
    try:
        r.render(fr, preview_config(medium, cap))
        assert cap == -(-fr.point_count // 16) == 7_425 and cap <= r.points_drawn <= 1.1 * cap
        r.render(fr, preview_config(medium, 1_000_000))
        assert r.points_drawn == fr.point_count  # the user's budget alone would draw them all
    finally:
        r.free()


def test_the_budget_thins_as_far_as_the_spheres_still_cover_what_they_sample():
    """budget_growth keeps a thinned chunk's cover (n r^D); budget_floor stops the thinning at a
    growth of T^(1/D), T = 256^min(D - 1, 1): a line of touching spheres is not thinned (its
    spheres would thicken it), one of overlapping spheres only down to BUDGET_COVER a diameter,
    without growing; a surface down to 1/256, its radii x 16; a volume too, x 6.3."""
    from pointao.pointao_addon.core.budget import BUDGET_COVER, BUDGET_MAX_THINNING, budget_floor, budget_growth

    n = np.array([1000, 1000, 65_536, 40_000, 64_000])
    dims = np.array([1.0, 1.0, 2.0, 2.0, 3.0])
    extents = np.array([1000.0, 50.0, 256.0, 50.0, 40.0])  # in diameters: touching, 20 / diameter, touching, ...
    floor = budget_floor(n, dims, extents)
    assert floor[0] == 1000  # a line of touching spheres: every one
    assert floor[1] == BUDGET_COVER * 50  # 20 a diameter: down to 4 a diameter, no growth
    np.testing.assert_allclose(budget_growth(n, floor, dims, extents)[:2], 1.0)
    assert floor[2] == 65_536 / BUDGET_MAX_THINNING  # a surface of touching spheres: 256 times
    np.testing.assert_allclose(budget_growth(n[2], floor[2], 2.0, 256.0), 16.0)
    np.testing.assert_allclose(budget_growth(n[2], 16_384, 2.0, 256.0), 2.0)  # the same cover: k r^2 = n r0^2
    assert floor[3] == np.ceil(BUDGET_COVER * 50**2 / 256)  # 16 a diameter^2: thinned to 4 first, then 256 times
    assert floor[4] == 64_000 / 256 and budget_growth(64_000, 250, 3.0, 40.0) == pytest.approx(256 ** (1 / 3))
    np.testing.assert_array_equal(budget_growth(n, n, dims, extents), 1.0)  # every point: as they are


def test_a_thin_line_stays_thin_while_the_surface_under_it_is_thinned(gpu):
    """A cable of overlapping spheres over a dense sheet, navigating: the sheet is thinned to the
    budget and its spheres grown; the cable keeps its width on screen (growing its spheres as the
    sheet's would fatten it) and stays unbroken."""
    from pointao.pointao_addon.gpu.chain import Renderer

    rng = np.random.default_rng(4)
    m = 300_000
    sheet = np.column_stack([rng.uniform(-50, 50, (m, 2)), np.zeros(m), np.full(m, 0.25)])
    t = np.linspace(-40, 40, 20_000)  # 0.004 apart, radius 0.6: 300 spheres a diameter
    cable = np.column_stack([t, np.zeros_like(t), np.full_like(t, 30.0), np.full_like(t, 0.6)])  # chunks of its own
    pts = np.concatenate([sheet, cable])
    cols = np.concatenate([np.tile([0.2, 0.2, 0.9, 1.0], (m, 1)), np.tile([1.0, 0.1, 0.0, 1.0], (len(t), 1))])
    w, h = 320, 180
    fr = FrameInput(
        w,
        h,
        look_at(np.array([0.0, -60.0, 70.0]), np.zeros(3)),
        perspective(0.9, w / h, 1.0, 500.0),
        1.0,
        500.0,
        False,
        pts,
        cols.astype(np.float32),
    )
    medium = ChainConfig.from_preset("MEDIUM", method="POINTAO")
    r = Renderer()
    try:
        full = passes_of(r, fr, preview_config(medium, 0))
        thin = passes_of(r, fr, preview_config(medium, 5_000))
        assert r.points_drawn < 0.2 * fr.point_count
        red = [(p["Combined"][..., 0] > 0.3) & (p["Combined"][..., 2] < 0.3) for p in (full, thin)]
        cols_full, cols_thin = red[0].any(0), red[1].any(0)
        width_full, width_thin = red[0].sum() / cols_full.sum(), red[1].sum() / cols_thin.sum()
        print(f"cable: {width_full:.2f} px wide of all points, {width_thin:.2f} thinned; drawn {r.points_drawn:,}")
        assert width_full > 1.0 and width_thin < 1.5 * width_full  # not fattened
        assert cols_thin.sum() >= 0.95 * cols_full.sum()  # not broken: the same columns
        fg_full, fg_thin = full["Depth"] < 1e9, thin["Depth"] < 1e9
        print(f"foreground: {np.count_nonzero(fg_full != fg_thin) / fg_full.sum():.3f} of it changed")
        assert np.count_nonzero(fg_full != fg_thin) < 0.08 * fg_full.sum()  # the sheet still closes
    finally:
        r.free()


def test_a_still_view_of_many_points_fills_in_over_a_few_frames():
    """refine_budget: a still view's frames draw 0.125 points per pixel of the full-size image,
    then 8x as many each, and every point (0) once that would be at least half of them; a small
    scene draws every point at once."""
    from pointao.pointao_addon.core.frame import refine_budget

    w, h = 1280, 720
    steps = [refine_budget(i, w, h, 14_614_901) for i in range(4)]
    assert steps == [115_200, 921_600, 0, 0]  # 7,372,800 would be half of them: every point instead
    assert refine_budget(0, w, h, 230_400) == 0 and refine_budget(0, w, h, 230_401) == 115_200
    assert [refine_budget(i, w, h, 1_000_000) for i in range(2)] == [115_200, 0]
    assert refine_budget(0, w, h, 81_554) == 0  # the vortex demo: every point, one frame, as before
    assert refine_budget(0, 1, 1, 5) == 1  # never 0 points but for every point
