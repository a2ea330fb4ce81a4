"""Headless use of the gpu module from the bpy module (command line, benchmarks, tests)."""

from __future__ import annotations


def empty_scene(width: int = 64, height: int = 48):
    """An empty scene with a camera and the PointAO engine; returns the scene."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "POINTAO"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = width, height, 100
    enable_passes(scene)
    return scene


def enable_passes(scene):
    """Switch on the AO, Depth and Normal passes of every view layer."""
    from .engine import PASSES

    for view_layer in scene.view_layers:
        for *_, switch in PASSES:
            setattr(view_layer, switch, True)


def initialise_gpu():
    """In the bpy module (background mode) the gpu module works only once a GPU render has
    run in the process: render a 4 x 4 empty frame with the PointAO engine (registered)."""
    import bpy

    empty_scene(4, 4)
    bpy.ops.render.render()


def read_image(path):
    """Pixels of an image file Blender can read (EXR, PNG, ...), as float32 (H, W, 4) with
    row 0 at the bottom (Blender's order). The image datablock is removed again."""
    import bpy
    import numpy as np

    img = bpy.data.images.load(str(path))
    try:
        w, h = img.size
        px = np.empty(w * h * 4, np.float32)
        img.pixels.foreach_get(px)
    finally:
        bpy.data.images.remove(img)
    return px.reshape(h, w, 4)
