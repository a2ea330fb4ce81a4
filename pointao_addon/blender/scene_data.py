"""Blender scene -> FrameInput: points, surfaces and the camera of a depsgraph."""

from __future__ import annotations

import bpy
import numpy as np

from ..core.frame import FrameInput, clip_from_projection, perspective, three_quarter_view

COLOR_NAMES = ("color", "Color", "Col", "col")


def _attr_array(attrs, name, ctype, n, width):
    a = attrs.get(name)
    if a is None or a.domain != "POINT" or len(a.data) != n:
        return None
    out = np.empty(n * width, np.float32)
    a.data.foreach_get(ctype, out)
    return out.reshape(n, width) if width > 1 else out


def _point_colors(geom, n, fallback):
    attrs = geom.attributes
    for name in COLOR_NAMES:
        a = attrs.get(name)
        if a is not None and a.domain == "POINT" and a.data_type in ("FLOAT_COLOR", "BYTE_COLOR"):
            return _attr_array(attrs, name, "color", n, 4)
    return np.broadcast_to(np.asarray(fallback, np.float32), (n, 4))


def _points_of(ob, geom, matrix, default_radius):
    """World positions + radius (N x 4, float64) and colours (N x 4) of a point geometry."""
    n = len(geom.attributes["position"].data) if "position" in geom.attributes else 0
    if n == 0:
        return None
    pos = _attr_array(geom.attributes, "position", "vector", n, 3).astype(np.float64)
    radius = _attr_array(geom.attributes, "radius", "value", n, 1)
    if radius is None:
        radius = np.full(n, float(ob.get("pointao_radius", default_radius)), np.float32)
    m = np.array(matrix, np.float64)
    world = pos @ m[:3, :3].T + m[:3, 3]
    scale = float(np.cbrt(abs(np.linalg.det(m[:3, :3])))) or 1.0
    pts = np.empty((n, 4), np.float64)
    pts[:, :3] = world
    pts[:, 3] = radius.astype(np.float64) * scale
    return pts, _point_colors(geom, n, ob.color)


def _triangles_of(ob, mesh, matrix):
    tris = mesh.loop_triangles
    nt = len(tris)
    if nt == 0:
        return None
    n = len(mesh.vertices)
    co = np.empty(n * 3, np.float32)
    mesh.attributes["position"].data.foreach_get("vector", co)
    co = co.reshape(n, 3).astype(np.float64)
    vidx = np.empty(nt * 3, np.int64)
    tris.foreach_get("vertices", vidx)
    m = np.array(matrix, np.float64)
    world = co @ m[:3, :3].T + m[:3, 3]
    pos = world[vidx]
    if hasattr(mesh, "corner_normals"):  # 4.1+: smooth and sharp edges as the user set them
        lidx = np.empty(nt * 3, np.int64)
        tris.foreach_get("loops", lidx)
        cn = np.empty(len(mesh.corner_normals) * 3, np.float32)
        mesh.corner_normals.foreach_get("vector", cn)
        nor = cn.reshape(-1, 3)[lidx].astype(np.float64) @ np.linalg.inv(m[:3, :3])  # inverse transpose
    else:  # flat normals from the world-space triangles
        p = pos.reshape(-1, 3, 3)
        nor = np.repeat(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), 3, axis=0)
    nor /= np.maximum(np.linalg.norm(nor, axis=1, keepdims=True), 1e-30)
    col = np.broadcast_to(np.asarray(ob.color, np.float32), (nt * 3, 4))
    return pos, nor.astype(np.float32), col


class Geometry:
    """The scene's points (world xyz + radius), colours, surfaces, and the point batches
    (one per object instance) for the GPU upload cache."""

    def __init__(self):
        self.points, self.colors, self.tpos, self.tnor, self.tcol = [], [], [], [], []
        self.batches = []  # [(key, count)]

    def arrays(self):
        def cat(parts, width, dtype):
            if len(parts) == 1:  # one object: its arrays as they are (no copy of 14.6 M points)
                return np.asarray(parts[0]).astype(dtype, copy=False)
            return np.concatenate(parts).astype(dtype, copy=False) if parts else np.zeros((0, width), dtype)

        return (
            cat(self.points, 4, np.float64),
            cat(self.colors, 4, np.float32),
            cat(self.tpos, 3, np.float64),
            cat(self.tnor, 3, np.float32),
            cat(self.tcol, 4, np.float32),
        )

    @property
    def key(self):
        return (tuple(k for k, _ in self.batches), sum(len(t) for t in self.tpos))


def _shows_mesh_spheres(ob) -> bool:
    """An imported object whose points are shown as sphere meshes (its Mesh Spheres switch,
    for Workbench's colours): PointAO draws its points as spheres all the same."""
    st = getattr(ob.original, "pointao_import", None)
    return "pointao_source" in ob.original and st is not None and st.mesh_spheres


def _instance_part(inst, default_radius):
    ob = inst.object
    if ob.type == "POINTCLOUD":
        got = _points_of(ob, ob.data, inst.matrix_world, default_radius)
        return ("points", got) if got else None
    if ob.type == "MESH":
        mesh = ob.data
        if len(mesh.polygons) and _shows_mesh_spheres(ob):
            mesh = ob.original.data  # the imported points under their display spheres
        if len(mesh.polygons) == 0:
            got = _points_of(ob, mesh, inst.matrix_world, default_radius)
            return ("points", got) if got else None
        got = _triangles_of(ob, mesh, inst.matrix_world)
        return ("tris", got) if got else None
    return None


def collect(depsgraph, default_radius: float, cache: dict | None = None, versions: dict | None = None) -> Geometry:
    """Every visible point set and surface of the evaluated scene, in world space.

    Mesh objects without faces and point clouds are points; faces of other meshes are
    surfaces (drawn with Blinn-Phong, taking part in AO both ways). With ``cache`` (the
    viewport's), an instance whose object version (bumped by depsgraph geometry updates),
    matrix and default radius are unchanged is not read from Blender again."""
    geo = Geometry()
    seen = set()
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type not in ("MESH", "POINTCLOUD"):
            continue
        ident = (ob.name, tuple(inst.persistent_id) if inst.is_instance else ())
        stamp = (
            (versions or {}).get(ob.name, 0),
            (versions or {}).get("", 0),
            np.array(inst.matrix_world, np.float64).tobytes(),
            default_radius,
        )
        hit = cache.get(ident) if cache is not None else None
        if hit is not None and hit[0] == stamp:
            part = hit[1]
        else:
            part = _instance_part(inst, default_radius)
            if cache is not None:
                cache[ident] = (stamp, part)
        seen.add(ident)
        if part is None:
            continue
        kind, data = part
        if kind == "points":
            geo.points.append(data[0])
            geo.colors.append(data[1])
            geo.batches.append(((ident, stamp), len(data[0])))
        else:
            geo.tpos.append(data[0])
            geo.tnor.append(data[1])
            geo.tcol.append(data[2])
    if cache is not None:
        for ident in set(cache) - seen:
            del cache[ident]
    return geo


def bump_versions(versions: dict, updates) -> list[str]:
    """Count geometry edits per object from depsgraph updates (view_update); transforms are
    caught by the matrix in the cache stamp. Returns the names bumped."""
    bumped = []
    for u in updates:
        if isinstance(u.id, bpy.types.Object) and u.is_updated_geometry:
            name = u.id.name
            versions[name] = versions.get(name, 0) + 1
            bumped.append(name)
    return bumped


def collect_geometry(depsgraph, default_radius: float):
    """Points, colours and surface triangles of the scene as arrays (see ``collect``)."""
    return collect(depsgraph, default_radius).arrays()


def _frame(geo: Geometry, width, height, view, proj, near, far, ortho) -> FrameInput:
    pts, cols, tpos, tnor, tcol = geo.arrays()
    return FrameInput(
        width,
        height,
        view,
        proj,
        near,
        far,
        ortho,
        pts,
        cols,
        tpos,
        tnor,
        tcol,
        geometry_key=geo.key,
        point_batches=geo.batches,
    )


def render_size(scene) -> tuple[int, int]:
    r = scene.render
    return (
        max(1, int(r.resolution_x * r.resolution_percentage / 100)),
        max(1, int(r.resolution_y * r.resolution_percentage / 100)),
    )


def frame_from_scene(depsgraph, width: int, height: int, camera=None) -> FrameInput:
    """A FrameInput for the scene camera (or a three-quarter view framing everything)."""
    scene = depsgraph.scene
    geo = collect(depsgraph, scene.pointao.default_radius)
    camera = camera or scene.camera
    if camera is not None and camera.type == "CAMERA":
        cam_eval = camera.evaluated_get(depsgraph)
        r = scene.render
        proj = np.array(
            cam_eval.calc_matrix_camera(
                depsgraph, x=width, y=height, scale_x=r.pixel_aspect_x, scale_y=r.pixel_aspect_y
            ),
            np.float64,
        )
        view = np.array(cam_eval.matrix_world.inverted(), np.float64)
        data = cam_eval.data
        return _frame(geo, width, height, view, proj, data.clip_start, data.clip_end, data.type == "ORTHO")
    probe = _frame(geo, width, height, np.eye(4), perspective(0.7, width / height, 0.1, 100.0), 0.1, 100.0, False)
    fov = 0.7
    _, view, near, far = three_quarter_view(*probe.box(), fov, width / height)
    return _frame(geo, width, height, view, perspective(fov, width / height, near, far), near, far, False)


def frame_from_view(
    depsgraph,
    width,
    height,
    view_matrix,
    window_matrix,
    is_perspective,
    cache=None,
    versions=None,
    previous: FrameInput | None = None,
) -> FrameInput:
    """A FrameInput from a 3D viewport's matrices and region size (what view_draw gets),
    handed to the same chain the final render uses. ``cache``/``versions``: see ``collect``.
    ``previous``: the last redraw's frame; when the geometry's key is unchanged (the key the
    GPU upload cache trusts), its arrays are reused and only the camera is new."""
    geo = collect(depsgraph, depsgraph.scene.pointao.default_radius, cache, versions)
    view = np.array(view_matrix, np.float64)
    proj = np.array(window_matrix, np.float64)
    ortho = not is_perspective
    near, far = clip_from_projection(proj, ortho)
    if previous is not None and previous.geometry_key == geo.key:
        return previous.with_camera(width, height, view, proj, near, far, ortho)
    return _frame(geo, width, height, view, proj, near, far, ortho)
