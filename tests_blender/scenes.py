"""Scenes the real-Blender tests share, made inside the pytest Blender and saved as .blend."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from conftest import extension

FRAMES = 3


def write_series(path: Path, frames: int = FRAMES, seed: int = 5) -> Path:
    """A small argon-like block (XYZ trajectory, several frames): atoms on a jittered cubic
    lattice with a cavity that moves from frame to frame, so every frame's picture differs."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(10), np.arange(10), np.arange(6), indexing="ij"), -1).reshape(-1, 3)
    base = g * 3.6 + rng.normal(scale=0.2, size=g.shape)
    lines = []
    for f in range(frames):
        centre = np.array([10.0 + 8.0 * f, 16.0, 18.0])
        keep = np.linalg.norm(base - centre, axis=1) > 7.0
        pos = base[keep] + rng.normal(scale=0.15, size=(int(keep.sum()), 3))
        lines.append(f"{len(pos)}\nframe {f}")
        lines += [f"Ar {x:.4f} {y:.4f} {z:.4f}" for x, y, z in pos]
    path.write_text("\n".join(lines) + "\n")
    return path


def build_series_scene(blend: Path, xyz: Path, size=(128, 96)) -> Path:
    """Empty scene, PointAO engine, the series imported through the operator, a floor, a
    camera on it, frames 1..FRAMES; saved to ``blend``."""
    import bpy
    from mathutils import Vector

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "POINTAO"
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGBA"
    scene.frame_start, scene.frame_end = 1, FRAMES
    scene.frame_set(1)
    scene.view_layers[0].use_pass_ambient_occlusion = True
    scene.view_layers[0].use_pass_z = True
    assert bpy.ops.import_scene.pointao_points(filepath=str(xyz)) == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    bs = extension("pointao_addon.blender.blender_scene")
    corners = np.array([ob.matrix_world @ Vector(c) for c in ob.bound_box])
    lo, hi = corners.min(axis=0) - 2.0, corners.max(axis=0) + 2.0
    floor = np.array(
        [
            [lo[0] - 10, lo[1] - 10, lo[2]],
            [hi[0] + 10, lo[1] - 10, lo[2]],
            [hi[0] + 10, hi[1] + 10, lo[2]],
            [lo[0] - 10, lo[1] - 10, lo[2]],
            [hi[0] + 10, hi[1] + 10, lo[2]],
            [lo[0] - 10, hi[1] + 10, lo[2]],
        ]
    )
    bs.surface_object("floor", floor, (0.7, 0.7, 0.7, 1.0))
    bs.frame_camera(scene, lo, hi, azimuth=-40.0, elevation=30.0)
    bs.set_world_color(scene, (0.8, 0.85, 0.9))
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    return blend


def render_in_process(
    blend: Path, frame: int, png: Path | None = None, size=None, passes=("Combined", "AO"), antialias: str | None = None
) -> dict:
    """Render ``frame`` of ``blend`` in this Blender (bpy.ops.render.render), optionally to a
    PNG, with the file's Anti-Aliasing unless ``antialias`` is given; returns the float passes
    the engine produced (its capture hook)."""
    import bpy

    engine = extension("pointao_addon.blender.engine")
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    if size:
        scene.render.resolution_x, scene.render.resolution_y = size
    if antialias is not None:
        scene.pointao.antialias = antialias
    scene.frame_set(frame)
    with engine.capture() as cap:
        if png is not None:
            scene.render.filepath = str(png)
            bpy.ops.render.render(write_still=True)
        else:
            bpy.ops.render.render()
    return {name: cap.last.passes[name].copy() for name in passes}
