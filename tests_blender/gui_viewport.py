"""Run inside Blender with a window on the series scene (test_viewport.py starts it).

1. Rendered shading, overlays off, the render size set to the viewport region's size, the
   view through the scene camera fitted to the region: the passes of the first full-quality
   draw (frame 1), then after a frame change (frame 2), saved as .npy.
2. The view rotates for a while and stops: every draw is recorded (preview or full quality).
3. The engine's panels are drawn for each method, with and without a camera (a function
   appended to each panel records that it was drawn; errors go to the log).
Arguments: RESULT.json OUTDIR"""

import math
import sys
import time
from pathlib import Path

import bpy
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import gui_probe  # noqa: E402

result_path, out_dir = gui_probe.script_args()[:2]
out_dir = Path(out_dir)
result = {"panels": []}


def record_panel(name):
    def draw(panel, context):
        s = context.scene
        result["panels"].append([name, s.pointao.method, s.camera is not None, s.render.engine])

    return draw


def save(passes, tag):
    for name, arr in passes.items():
        np.save(out_dir / f"viewport_{tag}_{name}.npy", arr)


def steps():
    yield 2.0
    window, area, region, space = gui_probe.view3d()
    scene = bpy.context.scene
    scene.render.engine = "POINTAO"
    probe = gui_probe.Probe()
    space.shading.type = "RENDERED"
    space.overlay.show_overlays = False
    rv3d = space.region_3d
    scene.render.resolution_x, scene.render.resolution_y = region.width, region.height
    scene.render.resolution_percentage = 100
    with bpy.context.temp_override(window=window, area=area, region=region):
        if rv3d.view_perspective != "CAMERA":
            bpy.ops.view3d.view_camera()
        bpy.ops.view3d.view_center_camera()
    result["region"] = [region.width, region.height]
    yield 0.5
    # View Camera Center leaves a small margin: zoom until the camera frame is the region
    dg = bpy.context.evaluated_depsgraph_get()
    want = scene.camera.evaluated_get(dg).calc_matrix_camera(dg, x=region.width, y=region.height)[0][0]
    rv3d.view_camera_offset = (0.0, 0.0)
    for _ in range(6):
        ratio = want / rv3d.window_matrix[0][0]
        if abs(ratio - 1) < 1e-6:
            break
        fac = (math.sqrt(2) + rv3d.view_camera_zoom / 50) ** 2 / 4 * ratio  # Blender's zoom factor
        rv3d.view_camera_zoom = 50 * (2 * math.sqrt(fac) - math.sqrt(2))
        area.tag_redraw()
        yield 0.3
    draw = yield from probe.wait_full(area, capture=("Combined", "AO", "Depth"))
    save(probe.captured, "f1")
    result["draw_f1"] = draw
    dg = bpy.context.evaluated_depsgraph_get()
    cam = scene.camera.evaluated_get(dg)
    result["window_matrix"] = [list(r) for r in rv3d.window_matrix]
    result["camera_matrix"] = [list(r) for r in cam.calc_matrix_camera(dg, x=region.width, y=region.height)]

    t_change = time.perf_counter()
    scene.frame_set(2)
    draw = yield from probe.wait_full(area, since=t_change, capture=("Combined", "AO", "Depth"))
    save(probe.captured, "f2")
    result["draw_f2"] = draw
    result["frame_change_s"] = draw["t1"] - t_change

    # navigation: leave the camera, rotate 3 degrees per step, stop, wait; the navigating frames'
    # cap of points per pixel set so that their point budget is 100 of this small block's points
    rv3d.view_perspective = "PERSP"
    per_pixel = probe.engine_mod.PREVIEW_POINTS_PER_PIXEL
    probe.engine_mod.PREVIEW_POINTS_PER_PIXEL = 100.5 / ((region.width // 2) * (region.height // 2))
    result["preview_cap"] = 100
    yield 0.5
    moves = []
    for _ in range(24):
        gui_probe.rotate_view(rv3d, 3.0)
        area.tag_redraw()
        moves.append(time.perf_counter())
        yield 0.0
    result["last_move"] = moves[-1]
    result["moves"] = moves
    yield 2.0
    probe.engine_mod.PREVIEW_POINTS_PER_PIXEL = per_pixel
    result["draws"] = list(probe.draws)

    # panels
    props = gui_probe.area_of("PROPERTIES", window)
    hooks = [
        (bpy.types.RENDER_PT_pointao, record_panel("RENDER_PT_pointao")),
        (bpy.types.VIEWLAYER_PT_pointao_passes, record_panel("VIEWLAYER_PT_pointao_passes")),
        (bpy.types.RENDER_PT_pointao_compositing, record_panel("RENDER_PT_pointao_compositing")),
    ]
    for panel, fn in hooks:
        panel.append(fn)
    camera = scene.camera
    methods = [item.identifier for item in scene.pointao.bl_rna.properties["method"].enum_items]
    result["methods"] = methods
    for has_camera in (True, False):
        scene.camera = camera if has_camera else None
        scene.render.filter_size = 1.5 if has_camera else 10.0  # 10: the panel says the size used (3)
        for method in methods:
            scene.pointao.method = method
            for tab in ("RENDER", "VIEW_LAYER"):
                props.spaces.active.context = tab
                print(f"POINTAO-PANELS {tab} {method} camera={has_camera}", flush=True)
                props.tag_redraw()
                area.tag_redraw()
                yield 0.4
    scene.render.filter_size = 1.5
    scene.render.engine = "BLENDER_WORKBENCH"
    props.spaces.active.context = "RENDER"
    props.tag_redraw()
    yield 0.4
    scene.render.engine = "POINTAO"
    scene.camera = camera
    for panel, fn in hooks:
        panel.remove(fn)
    probe.remove()


gui_probe.run(steps, result_path, result)
