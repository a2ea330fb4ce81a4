"""Pure parts without bpy: demos, camera maths, images, the .npy reader."""

import numpy as np
import pytest

from pointao.importers import ReaderError, read
from pointao.pointao_addon.core import demos
from pointao.pointao_addon.core.frame import (
    ChainConfig,
    FrameInput,
    clip_from_projection,
    look_at,
    orthographic,
    perspective,
    three_quarter_view,
)
from pointao.pointao_addon.core.images import read_png, to_uint8, write_png


def test_argon_has_a_sparse_bubble_and_a_cut_corner():
    d = demos.argon(20_000)
    assert 17_000 < d.count < 23_000
    r = np.linalg.norm(d.positions, axis=1)
    side = np.ptp(d.positions, axis=0).max()
    inner = r < 0.28 * side
    dense = (r > 0.36 * side) & (r < 0.45 * side)
    # gas inside the bubble is ~50x sparser than the liquid around it
    vol = lambda a, b: 4 / 3 * np.pi * (b**3 - a**3)  # noqa: E731
    assert inner.sum() / vol(0, 0.28 * side) < 0.05 * dense.sum() / vol(0.36 * side, 0.45 * side)
    cut = (d.positions[:, 0] < -2) & (d.positions[:, 1] < -2) & (d.positions[:, 2] > 2)
    assert cut.sum() == 0
    np.testing.assert_array_equal(demos.argon(20_000).positions, d.positions)  # fixed seed


def test_vortex_has_the_papers_particle_count_and_a_seed_plane():
    d = demos.vortex()
    assert d.count == 81_554
    assert len(d.surfaces) == 1 and d.surfaces[0].positions.shape == (6, 3)
    assert np.all(d.positions[:, 0] > 0)  # everything downstream of the seed plane
    assert len({tuple(c) for c in d.colors[:, :3].round(3)}) == 4  # four release times


def test_lidar_scene_is_a_few_million_points_with_a_bridge():
    d = demos.lidar(200_000)
    assert d.count == 200_000
    assert np.all(np.isfinite(d.positions))
    high = d.positions[:, 2] > 185  # tower tops and the cables where they meet them
    assert high.sum() > 100 and np.abs(np.abs(d.positions[high, 0]) - 230).max() < 45
    assert demos.DEFAULT_SIZES["lidar"] >= 2_000_000


def test_demo_errors_name_the_problem():
    with pytest.raises(ValueError, match="unknown demo"):
        demos.make("nope")
    with pytest.raises(ValueError, match="at least 1"):
        demos.make("argon", 0)


def test_clip_range_is_recovered_from_projection_matrices():
    assert clip_from_projection(perspective(0.7, 1.5, 0.01, 5000.0), False) == pytest.approx((0.01, 5000.0))
    assert clip_from_projection(orthographic(3.0, 1.5, 0.5, 80.0), True) == pytest.approx((0.5, 80.0))


@pytest.mark.parametrize("aspect", [16 / 9, 0.6])
def test_three_quarter_view_frames_the_box_tightly(aspect):
    lo, hi = np.array([-600.0, -350.0, -5.0]), np.array([600.0, 350.0, 200.0])  # wide and flat
    eye, view, near, far = three_quarter_view(lo, hi, 0.6, aspect)
    centre = 0.5 * (lo + hi)
    c = view @ np.append(centre, 1)
    assert c[0] == pytest.approx(0, abs=1e-6) and c[1] == pytest.approx(0, abs=1e-6) and c[2] < 0
    assert eye[2] > centre[2]  # seen from above
    proj = perspective(0.6, aspect, near, far)
    corners = np.array([[x, y, z, 1] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    clip = corners @ (proj @ view).T
    ndc = clip[:, :3] / clip[:, 3:]
    assert np.all(np.abs(ndc) <= 1.0)  # every corner inside the frustum, depth included
    assert np.abs(ndc[:, :2]).max() > 0.9  # and tight: the box fills the frame


def test_frame_input_filters_bad_points_and_checks_its_clip_range():
    fr = FrameInput(
        8,
        8,
        np.eye(4),
        perspective(1, 1, 0.1, 10),
        0.1,
        10,
        False,
        points=[[0, 0, -5, 1], [0, 0, -5, 0], [np.nan, 0, 0, 1]],
        colors=np.ones((3, 4)),
    )
    assert fr.point_count == 1 and fr.skipped == 2 and fr.colors.shape == (1, 4)
    # rows whose sum is not finite: inf and -inf, or finite values whose sum overflows (kept)
    pts = [[np.inf, -np.inf, 0, 1], [1e308, 1e308, 0, 1], [0, 0, -5, 1]]
    cols = [[1, 0, 0, 1], [0, 1, 0, 1], [np.nan, 0, 1, 1]]
    fr = FrameInput(8, 8, np.eye(4), perspective(1, 1, 0.1, 10), 0.1, 10, False, points=pts, colors=cols)
    assert fr.point_count == 2 and fr.skipped == 1 and fr.points[0, 0] == 1e308
    np.testing.assert_array_equal(fr.colors, [[0, 1, 0, 1], [0, 0, 1, 1]])  # NaN colour -> 0
    kept = np.array([[0.0, 0, -5, 1], [1, 0, -5, 1]])
    assert FrameInput(8, 8, np.eye(4), perspective(1, 1, 0.1, 10), 0.1, 10, False, kept).skipped == 0
    with pytest.raises(ValueError, match="clip range"):
        FrameInput(8, 8, np.eye(4), np.eye(4), 5.0, 1.0, False)
    with pytest.raises(ValueError, match="image size"):
        FrameInput(0, 8, np.eye(4), np.eye(4), 0.1, 1.0, False)


def test_frame_input_local_origin_keeps_huge_coordinates_exact():
    base = np.array([612_345.678, 5_123_456.789, 42.0])
    pts = np.column_stack([base + np.array([[0, 0, 0], [0.001, 0, 0]]), [0.1, 0.1]])
    view = look_at(base + (0, -10, 0), base)
    fr = FrameInput(8, 8, view, perspective(1, 1, 0.1, 100), 0.1, 100, False, pts)
    local = (fr.points[:, :3] - fr.origin()).astype(np.float32)
    assert local[1, 0] - local[0, 0] == pytest.approx(0.001, abs=1e-6)
    z_lo, diameter = fr.depth_slab()
    assert 9 < z_lo < 10 and diameter == pytest.approx(np.linalg.norm([0.201, 0.2, 0.2]), rel=1e-6)


def test_chain_config_presets_and_clamping():
    c = ChainConfig.from_preset("ultra")
    assert (c.levels, c.samples) == (5, 32)
    bad = ChainConfig(levels=0, samples=999, strength=float("nan"), method="pointao").clamped()
    assert (bad.levels, bad.samples, bad.strength, bad.method) == (1, 64, 0.0, "POINTAO")
    with pytest.raises(ValueError, match="unknown method"):
        ChainConfig(method="raytrace").clamped()


def test_png_round_trip(tmp_path):
    img = (np.random.default_rng(1).random((7, 5, 4)) * 255).astype(np.uint8)
    write_png(tmp_path / "a.png", img)
    np.testing.assert_array_equal(read_png(tmp_path / "a.png"), img)
    grey = to_uint8(np.array([[0.0, 1.0], [0.5, 2.0]]), srgb=False)
    assert grey[..., 0].tolist() == [[0, 255], [128, 255]]


def test_npy_reader(tmp_path):
    good = tmp_path / "p.npy"
    np.save(good, np.array([[0, 0, 0, 0.5], [1, 2, 3, 0.25]], np.float32))
    ps = read(good)
    assert ps.count == 2 and ps.radii.tolist() == [0.5, 0.25]
    np.testing.assert_array_equal(ps.bounds(), [[0, 0, 0], [1, 2, 3]])
    bad_shape = tmp_path / "s.npy"
    np.save(bad_shape, np.zeros((4, 2)))
    garbage = tmp_path / "g.npy"
    garbage.write_bytes(b"not numpy at all")
    strings = tmp_path / "t.npy"
    np.save(strings, np.array([["a", "b", "c"]]))
    for path, msg in [
        (bad_shape, "N x 3 or N x 4"),
        (garbage, "not a readable"),
        (strings, "numeric"),
        (tmp_path / "missing.npy", "not found"),
        (tmp_path / "x.foo", "unsupported format"),
    ]:
        if path.suffix == ".foo":
            path.write_text("x")
        with pytest.raises(ReaderError, match=msg) as err:
            read(path)
        assert path.name in str(err.value)
