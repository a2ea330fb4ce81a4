"""The 3D viewport in Rendered shading, in a real window on Xvfb (one Blender session for
all the checks here: gui_viewport.py).

The viewport's picture is read from the engine's own renderer after its full-quality draw (a
wrapper around view_draw), looking through the scene camera with the render size set to the
viewport region's size, and compared with a final render of the same frame at that size in
this Blender, Anti-Aliasing off (the viewport draws one sample per pixel): float passes within
FLOAT_TOL (conftest)."""

import numpy as np
import pytest

from conftest import FLOAT_FRACTION, FLOAT_MEAN, FLOAT_TOL, assert_close, errors_in, extension, run_gui
from scenes import build_series_scene, render_in_process, write_series

REFINE_DELAY = 0.1  # README: full quality once the view has been still for a tenth of a second


@pytest.fixture(scope="module")
def session(out_dir, display):
    xyz = write_series(out_dir / "vp_series.xyz")
    blend = build_series_scene(out_dir / "vp_series.blend", xyz)
    data = run_gui(display, blend, "gui_viewport.py", [out_dir], size=(900, 640))
    return blend, data


def viewport(out_dir, tag):
    return {n: np.load(out_dir / f"viewport_{tag}_{n}.npy") for n in ("Combined", "AO", "Depth")}


def test_viewport_draws_without_errors(session):
    _, data = session
    assert not errors_in(data["log"]), "\n".join(errors_in(data["log"]))
    assert data["draws"], "view_draw was never called"


def test_camera_view_fills_the_region(session):
    """The viewport's projection equals the camera's at the region size (else the pictures
    cannot be compared pixel for pixel)."""
    _, data = session
    np.testing.assert_allclose(data["window_matrix"], data["camera_matrix"], atol=1e-4)


@pytest.mark.parametrize("frame", [1, 2])
def test_viewport_equals_the_final_render(session, out_dir, frame):
    blend, data = session
    vp = viewport(out_dir, f"f{frame}")
    ref = render_in_process(blend, frame, size=tuple(data["region"]), passes=("Combined", "AO", "Depth"), antialias="1")
    background = extension("pointao_addon.core.contract").PASS_BACKGROUND_DEPTH
    fg = ref["Depth"] < background
    assert 0.05 < fg.mean() < 0.95, f"foreground covers {fg.mean():.1%} of the picture"
    np.testing.assert_array_equal(vp["Depth"] < background, fg)
    assert_close(vp["AO"], ref["AO"], FLOAT_TOL, FLOAT_FRACTION, FLOAT_MEAN, f"AO frame {frame}")
    assert_close(vp["Combined"], ref["Combined"], FLOAT_TOL, FLOAT_FRACTION, FLOAT_MEAN, f"Combined frame {frame}")


def test_frame_change_updates_the_viewport(session, out_dir):
    _, data = session
    a, b = viewport(out_dir, "f1"), viewport(out_dir, "f2")
    changed = (np.abs(a["Combined"] - b["Combined"]).max(axis=-1) > 0.05).mean()
    assert changed > 0.01, f"frame 2 differs from frame 1 on {changed:.2%} of pixels only"
    assert data["draw_f2"]["frame"] == 2


def test_navigation_draws_previews_then_refines(session):
    _, data = session
    draws = [d for d in data["draws"] if d["t0"] >= data["moves"][0]]
    last_move = data["last_move"]
    moving = [d for d in draws if d["t0"] <= last_move + 0.02]
    assert moving and not any(d["full"] for d in moving[1:]), "full-quality draws while the view moves"
    for d in moving[1:]:  # half resolution, Draft levels, a point budget of the cap of points per pixel
        assert d["size"] == [max(1, d["region"][0] // 2), max(1, d["region"][1] // 2)]
        assert d["levels"] == 2
        # (what the G-buffer draws with it is tests/test_budget.py's; here the block's spheres are
        # too large on screen to be thinned: grown, their sprites would pass the GPU's limit)
        assert d["point_budget"] == data["preview_cap"] < 0.5 * d["point_count"], d
    after = [d for d in draws if d["full"] and d["t0"] > last_move]
    assert after, "the picture never refined after the view stopped"
    refined = after[0]
    last_preview = max(d["t0"] for d in draws if not d["full"] and d["t0"] <= refined["t0"])
    waited = refined["t0"] - last_preview
    # the refine timer: it wakes REFINE_DELAY after the last changed view (engine.refine_wait); the
    # upper slack is for a loaded machine (0.63 s seen at load 6.7 on 2 cores): the timer's
    # logic is tested here, its speed in benchmarks/viewport.py
    assert REFINE_DELAY - 0.01 <= waited <= REFINE_DELAY + 1.0, f"refined {waited:.3f} s after the last move"
    assert refined["size"] == refined["region"]
    assert refined["point_budget"] == 0 and refined["points_drawn"] == refined["point_count"]  # every point
    assert len(after) == 1, f"{len(after)} full-quality draws after the view stopped (one expected)"


def test_every_engine_panel_draws_for_every_method_with_and_without_camera(session):
    _, data = session
    drawn = {tuple(p) for p in data["panels"]}
    assert {"PHONG", "POINTAO"} <= set(data["methods"])
    for method in data["methods"]:
        for camera in (True, False):
            for panel in ("RENDER_PT_pointao", "VIEWLAYER_PT_pointao_passes"):
                assert (panel, method, camera, "POINTAO") in drawn, (panel, method, camera)
    # (RENDER_PT_pointao_compositing opens closed, so Blender does not call its draw here)
    assert not errors_in(data["log"])


def test_engine_constant_matches_readme():
    assert extension("pointao_addon.blender.engine").REFINE_DELAY == REFINE_DELAY
