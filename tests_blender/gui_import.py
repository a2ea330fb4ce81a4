"""Run inside Blender with a window (test_import_gui.py starts it): import a point file through
the operator in the 3D viewport (Rendered shading, PointAO), then record what the viewport
shows: after the import itself, and after View Selected.
Arguments: RESULT.json POINTFILE"""

import importlib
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
    background = importlib.import_module(f"{gui_probe.ADDON}.pointao_addon.core.contract").PASS_BACKGROUND_DEPTH
    return {
        "foreground": float((depth < background).mean()),
        "centre_in_region": bool(inside),
        "view_distance": rv3d.view_distance,
        "clip_end": rv3d.clip_end if hasattr(rv3d, "clip_end") else None,
    }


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
    # Solid shading (Workbench), Attribute colour: the points coloured by elevation, drawn as a
    # point cloud (Workbench gives it one colour) and as Mesh Spheres
    ob.pointao_import.color_mode = "ELEVATION"
    with bpy.context.temp_override(window=window, area=area, region=region, object=ob, active_object=ob):
        bpy.ops.object.pointao_apply_import()
    space.shading.type, space.shading.light, space.shading.color_type = "SOLID", "FLAT", "VERTEX"
    for key, spheres in (("solid_points", False), ("solid_mesh_spheres", True)):
        ob.pointao_import.mesh_spheres = spheres
        area.tag_redraw()
        yield 1.5
        result[key] = colour_spread(window, area, region, space)
    # the object's PointAO Import panel draws its options for every radius and colour mode
    props = gui_probe.area_of("PROPERTIES")
    result["import_panel"] = []

    def record(panel, context):
        st = context.object.pointao_import
        result["import_panel"].append([st.radius_mode, st.color_mode])

    if props is not None:
        props.spaces.active.context = "OBJECT"
        bpy.types.OBJECT_PT_pointao_import.append(record)
        st = ob.pointao_import
        for radius_mode, color_mode in (("CONSTANT", "CONSTANT"), ("ATTRIBUTE", "ATTRIBUTE"), ("TYPES", "NONE")):
            st.radius_mode, st.color_mode = radius_mode, color_mode
            props.tag_redraw()
            yield 0.4
        bpy.types.OBJECT_PT_pointao_import.remove(record)


def colour_spread(window, area, region, space):
    """The 3D view drawn offscreen as it shows (Workbench, Solid): the spread (standard
    deviation) of red minus blue over its pixels. The grey background and grey (or any
    one-colour) points give about 0; points coloured by elevation through viridis (purple to
    yellow) give much more."""
    import gpu
    import numpy as np

    scene = bpy.context.scene
    off = gpu.types.GPUOffScreen(region.width, region.height)
    try:
        rv3d = space.region_3d
        off.draw_view3d(
            scene, window.view_layer, space, region, rv3d.view_matrix, rv3d.window_matrix, do_color_management=True
        )
        px = np.asarray(off.texture_color.read().to_list(), np.float32).reshape(-1, 4)
    finally:
        off.free()
    if px.max() > 1.0:  # an 8-bit texture reads as 0..255
        px /= 255.0
    return {"spread": float(np.std(px[:, 0] - px[:, 2])), "max": float(np.abs(px[:, 0] - px[:, 2]).max())}


gui_probe.run(steps, result_path, result)
