"""Run inside Blender with a window (test_import_gui.py starts it): import a point file through
the operator in the 3D viewport (Rendered shading, PointAO), then record what the viewport
shows: after the import itself, and after View Selected.
Arguments: RESULT.json POINTFILE"""

import sys
import time
from pathlib import Path

import bpy
from bpy_extras import view3d_utils

sys.path.insert(0, str(Path(__file__).resolve().parent))
import gui_probe  # noqa: E402

result_path, point_file = gui_probe.script_args()[:2]
result = {}


def seen(probe, region, rv3d, ob):
    """What the engine's full-quality picture shows of ``ob``."""
    depth = probe.captured["Depth"]
    centre = ob.matrix_world.translation
    px = view3d_utils.location_3d_to_region_2d(region, rv3d, centre)
    inside = px is not None and 0 <= px.x < region.width and 0 <= px.y < region.height
    return {"foreground": float((depth < 1e9).mean()), "centre_in_region": bool(inside),
            "view_distance": rv3d.view_distance, "clip_end": rv3d.clip_end if hasattr(rv3d, "clip_end") else None}  # fmt: skip


def steps():
    yield 2.0
    window, area, region, space = gui_probe.view3d()
    scene = bpy.context.scene
    for ob in list(scene.objects):  # the start-up cube, camera and light
        if ob.type != "CAMERA":
            bpy.data.objects.remove(ob)
    scene.render.engine = "POINTAO"
    space.shading.type = "RENDERED"
    space.overlay.show_overlays = False
    probe = gui_probe.Probe()
    yield 0.5
    with bpy.context.temp_override(window=window, area=area, region=region):
        ret = bpy.ops.import_scene.pointao_points("EXEC_DEFAULT", filepath=point_file)
    result["operator"] = sorted(ret)
    ob = bpy.context.view_layer.objects.active
    result["object"] = ob.name if ob else None
    t = time.perf_counter()
    yield from probe.wait_full(area, since=t, capture=("Depth",))
    result["after_import"] = seen(probe, region, space.region_3d, ob)
    result["clip_end"] = space.clip_end
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.view3d.view_selected()
    yield 1.0  # View Selected animates the view (smooth view)
    t = time.perf_counter()
    yield from probe.wait_full(area, since=t, capture=("Depth",))
    result["after_view_selected"] = seen(probe, region, space.region_3d, ob)
    probe.remove()


gui_probe.run(steps, result_path, result)
