"""Compute only what the picture needs: the chain holds only the stages the settings call
for, and a renderer reuses every stage whose inputs did not change."""

import bpy  # noqa: F401  (imported first: it provides the gpu module chain.py needs)
import numpy as np
import pytest

from pointao.pointao_addon.core import settings
from pointao.pointao_addon.core.frame import ChainConfig, FrameInput
from pointao.pointao_addon.gpu.chain import Renderer
from pointao.pointao_addon.gpu.passes import build_chain

from helpers import BG_DEPTH
from scenes import frame

CHAINS = [
    (dict(method="PHONG"), ["gbuffer", "shade"]),
    (dict(method="SSAO", blur=False), ["gbuffer", "ssao", "shade"]),
    (dict(method="SSAO", blur=True), ["gbuffer", "ssao", "blur", "shade"]),
    (dict(method="POINTAO", levels=1, blur=False), ["gbuffer", "pointao", "shade"]),
    (dict(method="POINTAO", levels=4), ["gbuffer", "pyramid", "pointao_outer", "pointao", "blur", "shade"]),
    (dict(method="POINTAO", strength=0.0), ["gbuffer", "shade"]),
    (dict(method="POINTAO", radius_scale=0.0), ["gbuffer", "shade"]),
    (dict(method="SSAO", ssao_strength=0.0), ["gbuffer", "shade"]),
]


@pytest.mark.parametrize("settings,stages", CHAINS)
def test_the_chain_holds_only_the_stages_the_settings_call_for(settings, stages):
    chain = build_chain(ChainConfig(**settings).clamped())
    assert [p.name for p in chain] == stages
    pyramid = [p for p in chain if p.name == "pyramid"]
    if pyramid:
        assert pyramid[0].levels == settings["levels"]  # exactly the levels PointAO reads


@pytest.fixture
def renderer(gpu):
    r = Renderer()
    yield r
    r.free()


def scene():
    rng = np.random.default_rng(8)
    return np.column_stack([rng.normal(size=(400, 3)), np.full(400, 0.3)])


def test_unchanged_redraw_runs_nothing_and_parameter_changes_rerun_from_the_first_affected_stage(renderer):
    pts = scene()
    fr = frame(pts)
    cfg = ChainConfig(method="POINTAO")
    stages = [n for n, _ in renderer.render(fr, cfg)]
    # spheres of about a pixel: the contact term's CPU work runs once, as a stage of its own
    assert stages == ["upload", "contact", "gbuffer", "pyramid", "pointao_outer", "pointao", "blur", "shade"]
    draws = renderer.draw_calls
    first = renderer.read_passes(fr, ("Combined",))["Combined"]

    assert renderer.render(fr, cfg) == [] and renderer.draw_calls == draws  # nothing to do
    np.testing.assert_array_equal(renderer.read_passes(fr, ("Combined",))["Combined"], first)

    cfg.strength = 0.7  # shading parameter of the AO stage: the G-buffer and pyramid stay
    renderer.render(fr, cfg)
    assert renderer.ran == ["pointao_outer", "pointao", "blur", "shade"]
    cfg.light_direction = (0.0, 1.0, 1.0)  # only the shade stage reads the light
    renderer.render(fr, cfg)
    assert renderer.ran == ["shade"]
    cfg.blur = False  # the blur leaves the chain; shade now reads the raw AO
    renderer.render(fr, cfg)
    assert renderer.ran == ["shade"]

    moved = frame(pts, eye=(0.5, -6.0, 0.3))  # a camera move of the same geometry ...
    moved.geometry_key = fr.geometry_key
    stages = [n for n, _ in renderer.render(moved, cfg)]
    assert stages == ["gbuffer", "pyramid", "pointao_outer", "pointao", "shade"]  # ... redraws, no upload, no contact

    new_geometry = frame(pts[:200])
    assert [n for n, _ in renderer.render(new_geometry, cfg)][0] == "upload"


def test_reused_output_equals_a_fresh_render(renderer, gpu):
    fr = frame(scene())
    cfg = ChainConfig(method="POINTAO", strength=1.0)
    renderer.render(fr, cfg)
    cfg.strength = 2.0
    renderer.render(fr, cfg)  # pointao, blur and shade re-ran on the kept G-buffer
    cached = renderer.read_passes(fr)
    fresh = gpu(fr, cfg)
    for name in ("Combined", "AO", "Depth", "Normal"):
        np.testing.assert_array_equal(cached[name], fresh[name])


def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def live_gpu_objects(r: Renderer) -> int:
    objs = [r.surface_batch, r._quad, r._tri, r.frame_ubo, r.kernel_ubo]
    return (
        sum(o is not None for o in objs)
        + len(r.shaders)
        + 2 * len(r.point_batches)
        + sum(len(t.textures) + 1 for t in r.targets.values())
    )


def test_gpu_objects_and_memory_stay_flat_over_200_redraws_and_renders(gpu):
    pts = scene()
    r = Renderer()
    try:
        counts, rss = [], []
        for i in range(200):
            fr = frame(pts, width=64 + i % 3, height=48)  # sizes change: targets are replaced
            r.render(fr, ChainConfig(method=("POINTAO", "SSAO")[i % 2], strength=1 + i % 5))
            counts.append(live_gpu_objects(r))
            rss.append(rss_mb())
        assert max(counts[20:]) <= max(counts[:20])  # allocated once per size, then reused
    finally:
        r.free()
    assert live_gpu_objects(r) == 0
    for _ in range(200):  # fresh renderers, as final renders do
        gpu(frame(pts), ChainConfig())
    rss.append(rss_mb())
    growth = rss[-1] - rss[19]
    print(f"memory: {rss[19]:.1f} MB after 20 redraws, {rss[-1]:.1f} MB after 400 renders")
    assert growth < 25, f"process memory grew by {growth:.1f} MB over 380 renders"


def test_a_scene_without_points_skips_the_point_draw(renderer):
    fr = FrameInput(
        **{
            k: v
            for k, v in frame(np.zeros((0, 4))).__dict__.items()
            if k in ("width", "height", "view", "proj", "near", "far", "ortho")
        },
        tri_positions=[[-1, 0, -1], [1, 0, -1], [0, 0, 1]],
        tri_normals=[[0, -1, 0]] * 3,
        tri_colors=[[0.5, 0.5, 0.5, 1]] * 3,
    )
    renderer.render(fr, ChainConfig(method="PHONG"))
    assert renderer.point_count == 0
    assert renderer.draw_calls == 2  # the surface and the shade pass: no instanced point draw


def test_an_edit_of_one_object_reuploads_only_that_object(renderer, gpu):
    a = scene()
    b = scene()[:150] + (4.0, 0.0, 0.0, 0.0)

    def two(b_pts, b_version):
        pts = np.vstack([a, b_pts])
        fr = frame(pts, width=80, height=48, eye=(2.0, -12.0, 0.0), target=(2.0, 0.0, 0.0))
        fr = FrameInput(
            fr.width,
            fr.height,
            fr.view,
            fr.proj,
            fr.near,
            fr.far,
            fr.ortho,
            pts,
            point_batches=[("a", len(a)), (("b", b_version), len(b_pts))],
            geometry_key=("two", b_version),
        )
        return fr

    f1 = two(b, 1)
    renderer.render(f1, ChainConfig())
    batch_a = renderer.point_batches["a"]
    moved = b + (3.0, 0.0, 1.0, 0.0)  # object b edited: moved far enough to change the bounds
    f2 = two(moved, 2)
    renderer.render(f2, ChainConfig())
    assert renderer.point_batches["a"] is batch_a  # not uploaded again
    assert ("b", 1) not in renderer.point_batches and ("b", 2) in renderer.point_batches
    assert not np.allclose(renderer.origin, batch_a.origin)  # drawn with a new offset ...
    cached = renderer.read_passes(f2, ("Depth", "AO"))
    fresh = gpu(f2, ChainConfig())
    np.testing.assert_allclose(cached["Depth"], fresh["Depth"], rtol=1e-6)  # ... and right
    np.testing.assert_allclose(cached["AO"], fresh["AO"], atol=1e-6)


def test_tiled_render_matches_one_big_image(gpu):
    """Above the GPU's largest texture the image is rendered in tiles with margins; forced
    here with a 512-pixel limit on a 1100 x 300 image (margins of 192 pixels cover the AO
    radii of this scene, which reach about 150 pixels)."""
    from pointao.pointao_addon.gpu.chain import render_tiled

    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(-3, 3, (3000, 2)), rng.normal(0, 0.3, 3000), np.full(3000, 0.08)])
    pts = pts[:, [0, 2, 1, 3]]  # a slab facing the camera
    fr = frame(pts, width=1100, height=300, eye=(0.0, -9.0, 0.0), fov=0.5)
    cfg = ChainConfig(method="POINTAO", radius_scale=0.5)
    whole = gpu(fr, cfg)
    r = Renderer()
    try:
        tiled = render_tiled(r, fr, cfg, ("Combined", "AO", "Depth", "Normal"), limit=512, margin=192)
    finally:
        r.free()
    fg = whole["Depth"] < BG_DEPTH
    assert fg.mean() > 0.25
    assert np.count_nonzero((tiled["Depth"] < BG_DEPTH) != fg) <= 1e-4 * fg.size  # a silhouette pixel may round
    fg &= tiled["Depth"] < BG_DEPTH
    np.testing.assert_allclose(tiled["Depth"][fg], whole["Depth"][fg], rtol=1e-5)
    close = np.abs(tiled["AO"] - whole["AO"])[fg] <= 0.02
    assert close.mean() >= 0.99, close.mean()


def changed(s):
    """Another valid value of a setting, inside its range."""
    if s.kind == "bool":
        return not s.default
    if s.kind == "vector":
        return (-0.6, 0.2, 0.8)
    if s.kind == "int":
        return s.default + 1
    hi = s.max if s.max is not None else s.soft_max
    return min(s.default * 1.7 + 0.3, 0.9 * hi)


@pytest.mark.parametrize("method", ["POINTAO", "GTAO", "SSAO"])
def test_any_setting_changed_on_a_reused_renderer_gives_a_fresh_renders_picture(renderer, gpu, method):
    """The reuse cache keys each stage on its params(): a setting a stage reads but does not
    list would leave its old output in place (the pyramid once kept its old thickness, r0 and
    reach). Every numeric and on/off setting of the chain, one at a time, both PointAO paths."""
    fr = frame(scene())
    names = [s for s in settings.SETTINGS if s.chain and s.kind != "enum"]
    for half in (True, False) if method == "POINTAO" else (True,):
        base = dict(method=method, levels=4, samples=8, half_res_outer=half, contact=False)
        for s in names:
            cfg = ChainConfig(**base)
            renderer.render(fr, cfg)
            setattr(cfg, s.name, changed(s))
            renderer.render(fr, cfg)
            cached = renderer.read_passes(fr, ("Combined", "AO"))
            fresh = gpu(fr, cfg)
            for name in ("Combined", "AO"):
                np.testing.assert_array_equal(cached[name], fresh[name], err_msg=f"{method} {s.name} {name}")
