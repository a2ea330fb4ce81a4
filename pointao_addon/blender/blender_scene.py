"""Plain arrays -> Blender data: point objects, surface objects, an auto-framing camera.

The one place where points become Blender data (used by the command line and demos)."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix

from ...importers.pointset import column_bounds
from ..core.frame import THREE_QUARTER, three_quarter_view


def points_object(name, positions, radii=None, colors=None, collection=None):
    """A plain mesh object whose vertices are the points (no modifier, as a user's own point
    mesh would be), with 'radius' and 'color' point attributes when given. The same origin
    rule and attribute writer as the importer (core.points.exact_origin, importer.write_points)."""
    from ..core.points import exact_origin
    from .importer import write_points

    pos = np.asarray(positions, np.float64).reshape(-1, 3)
    finite = pos[np.all(np.isfinite(pos), axis=1)]
    origin = exact_origin(*column_bounds(finite)) if len(finite) else np.zeros(3)
    n = len(pos)
    mesh = bpy.data.meshes.new(name)
    try:
        write_points(
            mesh,
            pos - origin,
            None if radii is None else np.broadcast_to(radii, n),
            None if colors is None else np.broadcast_to(colors, (n, 4)),
            {},
        )
        ob = bpy.data.objects.new(name, mesh)
    except Exception:
        bpy.data.meshes.remove(mesh)
        raise
    ob.location = origin
    ob["pointao_origin"] = [float(v) for v in origin]
    (collection or bpy.context.scene.collection).objects.link(ob)
    return ob


def surface_object(name, tri_positions, color=(0.5, 0.5, 0.5, 1.0), collection=None):
    """A mesh object from triangle corners (3T x 3)."""
    tri = np.asarray(tri_positions, np.float64).reshape(-1, 3)
    mesh = bpy.data.meshes.new(name)
    verts = [tuple(v) for v in tri]
    faces = [tuple(range(i, i + 3)) for i in range(0, len(verts), 3)]
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    ob = bpy.data.objects.new(name, mesh)
    ob.color = color
    (collection or bpy.context.scene.collection).objects.link(ob)
    return ob


def world_points(ob):
    """World positions (float64, N x 3) and the 'radius' attribute of an imported (unparented)
    points object."""
    n = len(ob.data.vertices)
    local, r = np.empty(3 * n, np.float32), np.empty(n, np.float32)
    ob.data.attributes["position"].data.foreach_get("vector", local)
    ob.data.attributes["radius"].data.foreach_get("value", r)
    m = np.array(ob.matrix_basis, np.float64)  # its location now (matrix_world waits for a depsgraph update)
    return local.reshape(n, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3], r


def frame_camera(scene, lo, hi, azimuth=THREE_QUARTER[0], elevation=THREE_QUARTER[1], lens=50.0, zoom=1.0):
    """Add (or reuse) the scene camera and frame the box [lo, hi] from a view at ``azimuth``
    degrees about Z from the front (-Y) and ``elevation`` degrees above the horizon (default
    three-quarter); ``zoom`` > 1 moves it closer (2: half the distance), < 1 further."""
    cam = scene.camera
    if cam is None:
        data = bpy.data.cameras.new("PointAO Camera")
        cam = bpy.data.objects.new("PointAO Camera", data)
        scene.collection.objects.link(cam)
        scene.camera = cam
    cam.data.type = "PERSP"
    cam.data.lens = lens
    cam.data.sensor_fit = "AUTO"
    r = scene.render
    aspect = (r.resolution_x * r.pixel_aspect_x) / max(1e-9, r.resolution_y * r.pixel_aspect_y)
    # AUTO sensor fit: the camera angle spans the larger image side
    fov_y = 2 * np.arctan(np.tan(cam.data.angle / 2) / aspect) if aspect >= 1 else cam.data.angle
    eye, view, near, far = three_quarter_view(lo, hi, fov_y, aspect, azimuth, elevation)
    cam_to_world = np.linalg.inv(view)
    if zoom != 1.0:
        centre = 0.5 * (np.asarray(lo, np.float64) + np.asarray(hi, np.float64))
        dist = float(np.linalg.norm(eye - centre))
        shift = dist * (1.0 - 1.0 / zoom)  # along the view direction, towards the centre
        cam_to_world[:3, 3] = centre + (eye - centre) / zoom
        near, far = max(near - shift, 1e-4 * dist / zoom), far - shift
    cam.matrix_world = Matrix(cam_to_world.tolist())
    cam.data.clip_start = near
    cam.data.clip_end = far
    return cam


def bounds_of(positions, radii=None, extra=()):
    """Bounding box (lo, hi) of finite points (padded by the largest radius) and extra corners."""
    pts = [np.asarray(positions, np.float64).reshape(-1, 3)]
    pad = float(np.max(radii)) if radii is not None and np.size(radii) else 0.0
    pts += [np.asarray(e, np.float64).reshape(-1, 3) for e in extra]
    allp = np.concatenate(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    if len(allp) == 0:
        return -np.ones(3), np.ones(3)
    lo, hi = column_bounds(allp)
    lo, hi = lo - pad, hi + pad
    # a margin against a flat box, relative to the box's own size: one proportional to the
    # coordinates' magnitude made a 2.6 m set at UTM coordinates 8x too small in the frame
    eps = 1e-6 * max(float(np.max(hi - lo)), 1e-9)
    return lo - eps, hi + eps


def set_world_color(scene, color):
    if scene.world is None:
        scene.world = bpy.data.worlds.new("PointAO World")
    scene.world.color = color[:3]
