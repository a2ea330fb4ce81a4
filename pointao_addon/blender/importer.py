"""File > Import for point files: one object per file whose vertices carry every attribute,
a Geometry Nodes "Mesh to Points" modifier so Cycles and EEVEE render true spheres, time
series that follow the scene frame (read from disk frame by frame), and no trace in the scene
when something goes wrong."""

from __future__ import annotations

import time
from pathlib import Path

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ...importers import ReaderError, read, read_steps, supported_extensions
from ..core import colormaps
from ..core.points import (
    AXES,
    IMPORT_DEFAULTS,
    OPTION_FIELDS,
    Options,
    exact_origin,
    frame_arrays,
    local_coordinates,
    view_clip_range,
)

GN_GROUP = "PointAO Mesh to Points"
MATERIAL = "PointAO Point Colour"
RENDER_COLOR = "pointao_color"  # the copy of 'color' on the point cloud that the material reads
_SERIES: dict = {}  # source path -> PointSet of frame 0 (holds the frame index, not the frames)


# ------------------------------------------------------------------ Blender data
MESH_SPHERES = "Mesh Spheres"  # the node group's switch: a sphere mesh per point instead of a point cloud
HAS_COLOR = "pointao_has_color"  # 1 where the points carry 'color'; the material falls back to the object colour


def mesh_to_points_group():
    """The shared node group: Mesh to Points with the 'radius' attribute as radius, 'color'
    copied to RENDER_COLOR for the material, and the colour material set. Its input
    MESH_SPHERES makes each point a small icosphere mesh instead (realised, with the points'
    attributes on its vertices), which Workbench's Attribute colour mode can colour: Blender's
    Workbench draws a point cloud in its material's one colour. A group made by an older
    version (without that input) is rebuilt in place. Returns (group, made now)."""
    ng = bpy.data.node_groups.get(GN_GROUP)
    if ng is not None and MESH_SPHERES in ng.interface.items_tree:
        return ng, False
    made = ng is None
    if made:
        ng = bpy.data.node_groups.new(GN_GROUP, "GeometryNodeTree")
    ng.nodes.clear()
    ng.interface.clear()
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    sw_in = ng.interface.new_socket(
        MESH_SPHERES,
        in_out="INPUT",
        socket_type="NodeSocketBool",
        description="A low-poly sphere mesh per point (Workbench's Attribute colours)",
    )
    sw_in.default_value = False
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, link = ng.nodes, ng.links.new
    gi, go = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    radius = nodes.new("GeometryNodeInputNamedAttribute")
    radius.data_type = "FLOAT"
    radius.inputs["Name"].default_value = "radius"
    m2p = nodes.new("GeometryNodeMeshToPoints")
    link(gi.outputs[0], m2p.inputs["Mesh"])
    link(radius.outputs["Attribute"], m2p.inputs["Radius"])
    # the mesh path: an icosphere of radius 1 scaled by 'radius' on every point, realised. The
    # input mesh is joined in, so the result keeps the input mesh's parameters, the active
    # colour attribute among them (Workbench reads that one; without the join it is lost and
    # Workbench draws the spheres black); the input's loose vertices draw nothing.
    ico = nodes.new("GeometryNodeMeshIcoSphere")
    ico.inputs["Radius"].default_value, ico.inputs["Subdivisions"].default_value = 1.0, 1
    inst = nodes.new("GeometryNodeInstanceOnPoints")
    link(gi.outputs[0], inst.inputs["Points"])
    link(ico.outputs["Mesh"], inst.inputs["Instance"])
    link(radius.outputs["Attribute"], inst.inputs["Scale"])
    join = nodes.new("GeometryNodeJoinGeometry")
    link(inst.outputs["Instances"], join.inputs["Geometry"])
    link(gi.outputs[0], join.inputs["Geometry"])
    realise = nodes.new("GeometryNodeRealizeInstances")
    link(join.outputs["Geometry"], realise.inputs["Geometry"])
    smooth = nodes.new("GeometryNodeSetShadeSmooth")
    link(realise.outputs["Geometry"], smooth.inputs["Geometry"])
    switch = nodes.new("GeometryNodeSwitch")
    switch.input_type = "GEOMETRY"
    link(gi.outputs[1], switch.inputs["Switch"])
    link(m2p.outputs["Points"], switch.inputs["False"])
    link(smooth.outputs["Geometry"], switch.inputs["True"])
    col = nodes.new("GeometryNodeInputNamedAttribute")
    col.data_type = "FLOAT_COLOR"
    col.inputs["Name"].default_value = "color"
    store = nodes.new("GeometryNodeStoreNamedAttribute")
    store.data_type, store.domain = "BYTE_COLOR", "POINT"  # as the points' own colours: 4 bytes a point
    store.inputs["Name"].default_value = RENDER_COLOR
    link(switch.outputs["Output"], store.inputs["Geometry"])
    link(col.outputs["Attribute"], store.inputs["Value"])
    has = nodes.new("GeometryNodeStoreNamedAttribute")
    has.data_type, has.domain = "FLOAT", "POINT"
    has.inputs["Name"].default_value = HAS_COLOR
    link(store.outputs["Geometry"], has.inputs["Geometry"])
    link(col.outputs["Exists"], has.inputs["Value"])
    setmat = nodes.new("GeometryNodeSetMaterial")
    setmat.inputs["Material"].default_value = point_material()[0]
    link(has.outputs["Geometry"], setmat.inputs["Geometry"])
    link(setmat.outputs["Geometry"], go.inputs[0])
    for k, node in enumerate((gi, radius, m2p, ico, inst, join, realise, smooth, switch, col, store, has, setmat, go)):
        node.location = (-1400 + 200 * k, 200 * (k % 2))
    return ng, made


def set_mesh_spheres(ob, on: bool):
    """Switch an imported object between a point cloud and a sphere mesh per point."""
    mod = next(
        (m for m in ob.modifiers if m.type == "NODES" and m.node_group is not None and m.node_group.name == GN_GROUP),
        None,
    )
    if mod is not None:
        mod[mod.node_group.interface.items_tree[MESH_SPHERES].identifier] = bool(on)
        ob.update_tag()


def _attribute_name(name: str) -> str:
    name = name.strip().lstrip(".") or "attribute"
    return name[:63]


def write_points(mesh, local, radii, colors, attributes):
    """Vertices and point attributes of a (new or cleared) mesh, through the fast paths."""
    n = len(local)
    mesh.vertices.add(n)
    mesh.attributes["position"].data.foreach_set("vector", np.ascontiguousarray(local, np.float32).ravel())
    if radii is not None:
        r = mesh.attributes.new("radius", "FLOAT", "POINT")
        r.data.foreach_set("value", np.ascontiguousarray(radii, np.float32))
    if colors is not None:  # 8-bit sRGB (read back as linear floats): 4 bytes a point, not 16 (Blender
        # holds the points twice while rendering: 0.35 GB less at 14.6 million points)
        c = mesh.attributes.new("color", "BYTE_COLOR", "POINT")
        c.data.foreach_set("color", np.ascontiguousarray(colors, np.float32).ravel())
    for name, v in attributes.items():
        v = np.asarray(v)
        if v.ndim == 1 and v.dtype == bool:
            a = mesh.attributes.new(_attribute_name(name), "BOOLEAN", "POINT")
            a.data.foreach_set("value", v)
        elif v.ndim == 1 and v.dtype.kind in "iu" and (len(v) == 0 or np.abs(v).max() < 2**31):
            a = mesh.attributes.new(_attribute_name(name), "INT", "POINT")
            a.data.foreach_set("value", np.ascontiguousarray(v, np.int32))
        elif v.ndim == 1 and v.dtype.kind in "fiu":
            a = mesh.attributes.new(_attribute_name(name), "FLOAT", "POINT")
            a.data.foreach_set("value", np.ascontiguousarray(v, np.float32))
        elif v.ndim == 2 and v.shape[1] == 3 and v.dtype.kind in "fiu":
            a = mesh.attributes.new(_attribute_name(name), "FLOAT_VECTOR", "POINT")
            a.data.foreach_set("vector", np.ascontiguousarray(v, np.float32).ravel())
        elif v.ndim == 2 and v.dtype.kind in "fiu":
            for k in range(v.shape[1]):
                a = mesh.attributes.new(_attribute_name(f"{name}_{k}"), "FLOAT", "POINT")
                a.data.foreach_set("value", np.ascontiguousarray(v[:, k], np.float32))
    mesh.update()


# Georeference: the convention of BlenderGIS, the GIS add-on Blender users know. The scene's
# custom properties "crs x" and "crs y" hold where the world origin lies in the data's
# coordinate reference system (float64, exact); world = data - ("crs x", "crs y", z). BlenderGIS
# keeps elevations as they are; "pointao crs z" (0 unless the data lie further than
# GEOREF_DISTANCE from z = 0, as earth-centred ECEF coordinates do) extends it to z.
# Data further than GEOREF_DISTANCE from the origin (beyond it float32 steps exceed a
# millimetre) are moved by the scene's offset, set by the first such import; data near the
# origin (particle boxes, models) keep their coordinates.
GEOREF_DISTANCE = 1.0e4
GEOREF_KEYS = ("crs x", "crs y", "pointao crs z")


def scene_offset(scene, origin):
    """(offset, new): the scene's georeference offset for data whose rounded centre is
    ``origin`` (float64, exact); ``new`` when this import sets it (see GEOREF_DISTANCE)."""
    origin = np.asarray(origin, np.float64)
    if "crs x" in scene and "crs y" in scene:
        off = np.array([scene["crs x"], scene["crs y"], scene.get("pointao crs z", 0.0)], np.float64)
        return (off, False) if np.abs(origin).max() >= GEOREF_DISTANCE else (np.zeros(3), False)
    if np.abs(origin).max() < GEOREF_DISTANCE:
        return np.zeros(3), False
    z = origin[2] if abs(origin[2]) >= GEOREF_DISTANCE else 0.0
    return np.array([origin[0], origin[1], z], np.float64), True


def point_material():
    """The shared material that shows the points' colours in Cycles and EEVEE (the node
    group hands 'color' on as 'pointao_color': Cycles 4.5 does not pass an attribute named
    'color' of a point cloud to its shaders); points without colours (colour None) take the
    object colour, as in the PointAO engine and Workbench. A material made by an older
    version (without that fallback) is rebuilt in place. Returns (material, made now)."""
    mat = bpy.data.materials.get(MATERIAL)
    if mat is not None and mat.node_tree is not None and HAS_COLOR in mat.node_tree.nodes:
        return mat, False
    made = mat is None
    if made:
        mat = bpy.data.materials.new(MATERIAL)
    if mat.node_tree is None:  # 4.x; from 5.0 a material always has its node tree (use_nodes is deprecated)
        mat.use_nodes = True
    nt = mat.node_tree
    for node in [n for n in nt.nodes if n.type not in ("BSDF_PRINCIPLED", "OUTPUT_MATERIAL")]:
        nt.nodes.remove(node)
    bsdf = next(n for n in nt.nodes if n.type == "BSDF_PRINCIPLED")
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type, attr.attribute_name = "GEOMETRY", RENDER_COLOR
    has = nt.nodes.new("ShaderNodeAttribute")
    has.name, has.attribute_type, has.attribute_name = HAS_COLOR, "GEOMETRY", HAS_COLOR
    info = nt.nodes.new("ShaderNodeObjectInfo")
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    rgba = {s.name: s for s in (*mix.inputs, *mix.outputs) if s.type == "RGBA"}  # the Mix node's colour sockets
    nt.links.new(has.outputs["Fac"], mix.inputs["Factor"])
    nt.links.new(info.outputs["Color"], rgba["A"])
    nt.links.new(attr.outputs["Color"], rgba["B"])
    nt.links.new(rgba["Result"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.6
    for node, xy in ((attr, (-500, 300)), (has, (-500, 500)), (info, (-500, 100)), (mix, (-250, 300))):
        node.location = xy
    return mat, made


def build_object(context, name, pos, radii, colors, attrs, bounds, collection=None, consume=False):
    """Mesh object + Mesh to Points modifier + the colour material; removes everything it
    made if anything fails. The object's origin is the rounded centre of the data, in the
    data's coordinates ``pointao_origin`` (float64, exact); its location is that minus the
    scene's georeference offset (scene_offset), so georeferenced data lie near the world
    origin. ``consume``: ``pos`` is not used again by the caller and may be overwritten."""
    made_mesh = made_ob = None
    made_group = made_mat = False
    scene = context.scene
    try:
        origin = exact_origin(*bounds)
        offset, new_offset = scene_offset(scene, origin)
        made_mesh = bpy.data.meshes.new(name)
        local = local_coordinates(pos, origin, in_place=consume)
        write_points(made_mesh, local, radii, colors, attrs)
        made_ob = bpy.data.objects.new(name, made_mesh)
        made_ob.location = origin - offset  # integers below 2**24: exact in float32
        made_ob["pointao_origin"] = [float(v) for v in origin]
        mat, made_mat = point_material()
        made_mesh.materials.append(mat)
        if "color" in made_mesh.attributes:  # Workbench's Attribute colour mode and the viewport
            made_mesh.color_attributes.active_color_name = "color"
        ng, made_group = mesh_to_points_group()
        mod = made_ob.modifiers.new("PointAO Points", "NODES")
        mod.node_group = ng
        (collection or scene.collection).objects.link(made_ob)
    except Exception:
        if made_ob is not None:
            bpy.data.objects.remove(made_ob)
        if made_mesh is not None:
            bpy.data.meshes.remove(made_mesh)
        if made_group:
            bpy.data.node_groups.remove(bpy.data.node_groups[GN_GROUP])
        if made_mat:
            bpy.data.materials.remove(bpy.data.materials[MATERIAL])
        raise
    if new_offset:
        scene["crs x"], scene["crs y"], scene["pointao crs z"] = (float(v) for v in offset)
    return made_ob


def world_offset(ob) -> np.ndarray:
    """Data coordinates minus world coordinates for an imported object (float64, exact)."""
    return np.array(ob["pointao_origin"], np.float64) - np.array(ob.location, np.float64)


def _store_fixed(ob, fixed):
    st = ob.pointao_import
    st.auto_radius = float(fixed["auto_radius"] or 0.0)
    legend = fixed["legend"]
    for key in ("pointao_colormap", "pointao_color_attribute", "pointao_color_range"):
        if key in ob:
            del ob[key]
    if legend:  # what the colour legend shows
        ob["pointao_colormap"], lo, hi, ob["pointao_color_attribute"] = legend
        ob["pointao_color_range"] = [lo, hi]
        if not st.color_range_user:
            st.color_min, st.color_max = lo, hi


def import_steps(context, filepath, opt: Options | None = None, pointset=None):
    """Generator: yields progress fractions while reading (between chunks), then makes the
    object and returns (object, message). Nothing is added to the scene before the last
    step, so closing the generator early (ESC) leaves the scene as it was. Raises
    ReaderError with a message naming the file; the scene is then exactly as before.
    ``pointset``: the file already read (the command line checks it before Blender starts).
    The options are stored on the object (``ob.pointao_import``) and every frame of a time
    series is made with them."""
    opt = opt or Options()
    path = Path(filepath)
    t0 = time.perf_counter()
    ps = pointset
    if ps is None:
        reading = read_steps(path, opt.every_nth, opt.crop)  # LAS/LAZ thin and crop as they read
        while True:
            try:
                fraction = next(reading)
            except StopIteration as done:
                ps = done.value
                break
            yield 0.8 * fraction
    kept, nonfinite, pos, radii, colors, attrs, bounds, fixed = frame_arrays(ps, opt, path)
    yield 0.9
    # a file this import read itself and does not keep (not a time series): its float32
    # positions become the local coordinates in place
    consume = pointset is None and ps.frame_count == 1
    ob = build_object(context, path.stem, pos, radii, colors, attrs, bounds, consume=consume)
    ob["pointao_source"] = str(path.resolve())
    ob["pointao_frames"] = ps.frame_count
    opt.store(ob.pointao_import)
    set_mesh_spheres(ob, opt.mesh_spheres)
    _store_fixed(ob, fixed)
    note = ps.metadata.get("frames_note")
    if note:
        ob["pointao_frames_note"] = note
    if ps.frame_count > 1:
        ob["pointao_frame_start"] = context.scene.frame_start
        ob["pointao_frame_loaded"] = 0
        _SERIES[str(path.resolve())] = ps
        ensure_frame_handler()
    msg = f"Imported {kept:,} points from {path.name} in {time.perf_counter() - t0:.2f} s"
    if nonfinite:
        msg += f"; dropped {nonfinite:,} non-finite points"
    if ps.frame_count > 1:
        msg += f"; {ps.frame_count} frames follow the scene frame"
    if note:
        msg += f"; {note}"
    return ob, msg


def import_points(context, filepath, opt: Options | None = None, pointset=None):
    """The whole import at once, with the window manager's progress indicator."""
    wm = context.window_manager
    wm.progress_begin(0, 100)
    steps = import_steps(context, filepath, opt, pointset)
    try:
        while True:
            try:
                wm.progress_update(int(100 * next(steps)))
            except StopIteration as done:
                return done.value
    finally:
        wm.progress_end()


# ------------------------------------------------------------------ time series, settings edited after the import
def _first_frame(ob):
    src = ob["pointao_source"]
    first = _SERIES.get(src)
    if first is None:
        first = _SERIES[src] = read(src)
    return first


def rewrite_points(ob, pos, radii, colors, attrs):
    """Replace the points of an imported object (its origin stays)."""
    mesh = ob.data
    local = local_coordinates(pos, np.array(ob["pointao_origin"], np.float64))
    mesh.clear_geometry()
    for a in [a.name for a in mesh.attributes if not a.name.startswith(".") and a.name != "position"]:
        mesh.attributes.remove(mesh.attributes[a])
    write_points(mesh, local, radii, colors, attrs)


def load_frame(ob, index: int):
    """Frame ``index`` of a time series, read from disk now and made with the object's import
    settings (the automatic radius and the colour range of frame 0 kept)."""
    st = ob.pointao_import
    opt = Options.from_settings(st)
    first = _first_frame(ob)
    ps = first if index == 0 else first.load_frame(index)
    legend = (st.color_min, st.color_max)
    _, _, pos, radii, colors, attrs, _, fixed = frame_arrays(
        ps, opt, ob["pointao_source"], st.auto_radius or None, legend
    )
    rewrite_points(ob, pos, radii, colors, attrs)
    ob["pointao_frame_loaded"] = index
    if "pointao_frame_error" in ob:
        del ob["pointao_frame_error"]


def apply_settings(ob):
    """Make an imported object again from its file with its (edited) import settings: frame 0
    gives the automatic radius and, unless the user set one, the colour range; then the
    current frame is loaded. Raises ReaderError; the object is then unchanged."""
    st = ob.pointao_import
    opt = Options.from_settings(st)
    src = ob["pointao_source"]
    if int(ob.get("pointao_frames", 1)) > 1:
        first = _first_frame(ob)
    else:
        reading = read_steps(src, opt.every_nth, opt.crop)
        while True:
            try:
                next(reading)
            except StopIteration as done:
                first = done.value
                break
    _, _, pos, radii, colors, attrs, _, fixed = frame_arrays(first, opt, src)
    if int(ob.get("pointao_frames", 1)) > 1:
        _store_fixed(ob, fixed)
        ob["pointao_frame_loaded"] = -1
        load_frame(ob, _frame_index(bpy.context.scene, ob))
    else:
        rewrite_points(ob, pos, radii, colors, attrs)
        _store_fixed(ob, fixed)
    ob.data.update()


def _frame_index(scene, ob) -> int:
    n = int(ob.get("pointao_frames", 1))
    return min(max(scene.frame_current - int(ob.get("pointao_frame_start", 1)), 0), n - 1)


@bpy.app.handlers.persistent
def _on_frame_change(scene, depsgraph=None):
    for ob in scene.objects:
        if "pointao_source" not in ob or ob.type != "MESH" or int(ob.get("pointao_frames", 1)) < 2:
            continue
        index = _frame_index(scene, ob)
        if index != ob.get("pointao_frame_loaded"):
            try:
                load_frame(ob, index)
            except (ReaderError, OSError, IndexError) as exc:
                ob["pointao_frame_error"] = f"frame {index + 1} could not be read: {exc}"
                ob["pointao_frame_loaded"] = index  # one message per frame, not one per redraw
                print(f"PointAO: {ob.name}: frame {index + 1} could not be read ({exc})")


def ensure_frame_handler():
    if _on_frame_change not in bpy.app.handlers.frame_change_pre:
        bpy.app.handlers.frame_change_pre.append(_on_frame_change)


# ------------------------------------------------------------------ operator, menu, drag and drop
RADIUS_ITEMS = (
    (
        "AUTO",
        "Automatic",
        "From the file (radius column, van der Waals radius of the element), else from the "
        "point spacing (0.7 x the median nearest-neighbour distance)",
    ),
    ("CONSTANT", "Constant", "The same radius for every point (0: from the point spacing)"),
    ("ATTRIBUTE", "Attribute", "Take the radius from a named column"),
    ("TYPES", "Per Type", "Radii per species or type ('O=1.52, H=1.2' or '1=0.5 2=0.3'); other types automatic"),
)
COLOR_ITEMS = (
    (
        "AUTO",
        "Automatic",
        "The file's colours; without them (or all black) CPK colours for elements, elevation "
        "for LIDaR scans, categories by species/type/classification",
    ),
    ("ATTRIBUTE", "Attribute", "Colour by a named attribute (or x, y, z) through a colour map"),
    ("ELEVATION", "Elevation", "Colour by z through a colour map"),
    ("CONSTANT", "Constant", "One colour for every point"),
    ("NONE", "None", "Use the object colour"),
)
AXIS_ITEMS = tuple((a, a.replace("NEGATIVE_", "-"), "") for a in AXES)


def _mesh_spheres_changed(settings, context):
    """An object's Mesh Spheres switch takes effect at once (no new read of the file)."""
    ob = settings.id_data
    if isinstance(ob, bpy.types.Object):
        set_mesh_spheres(ob, settings.mesh_spheres)


def option_properties() -> dict:
    """The import options as Blender properties: the import operator's and every imported
    object's (``ob.pointao_import``) are the same."""
    D = IMPORT_DEFAULTS
    return {
        "radius_mode": EnumProperty(name="Radius", items=RADIUS_ITEMS, default=D["radius_mode"]),
        "radius": FloatProperty(name="Constant Radius", default=D["radius"], min=0.0, soft_max=10.0),
        "radius_attribute": StringProperty(name="Radius Attribute", default=D["radius_attribute"]),
        "radius_scale": FloatProperty(name="Radius Scale", default=D["radius_scale"], min=0.0, soft_max=10.0),
        "type_radii": StringProperty(
            name="Type Radii",
            default=D["type_radii"],
            description="label=radius pairs for the Per Type radius, such as 'O=1.52, H=1.2' or '1=0.5 2=0.3' "
            "(species, type, element or classification)",
        ),
        "color_mode": EnumProperty(name="Colour", items=COLOR_ITEMS, default=D["color_mode"]),
        "color_attribute": StringProperty(name="Colour Attribute", default=D["color_attribute"]),
        "colormap": EnumProperty(
            name="Colour Map", items=[(n, n.title(), "") for n in colormaps.NAMES], default=D["colormap"]
        ),
        "color_constant": FloatVectorProperty(
            name="Point Colour",
            subtype="COLOR",
            size=4,
            min=0.0,
            max=1.0,
            default=D["color_constant"],
            description="The Constant colour",
        ),
        "color_range_user": BoolProperty(
            name="Own Colour Range", default=False, description="Map the colours over this range (else frame 0's range)"
        ),
        "color_min": FloatProperty(name="Colour Min", default=0.0),
        "color_max": FloatProperty(name="Colour Max", default=1.0),
        "every_nth": IntProperty(name="Every Nth", default=D["every_nth"], min=1),
        "fraction": FloatProperty(name="Random Fraction", default=D["fraction"], min=0.0, max=1.0, subtype="FACTOR"),
        "max_count": IntProperty(name="Maximum Count", description="0: no limit", default=D["max_count"], min=0),
        "use_crop": BoolProperty(
            name="Crop", default=False, description="Keep the points inside a box (the file's coordinates)"
        ),
        "crop_min": FloatVectorProperty(name="Crop Min", size=3, default=(-1e9, -1e9, -1e9)),
        "crop_max": FloatVectorProperty(name="Crop Max", size=3, default=(1e9, 1e9, 1e9)),
        "forward_axis": EnumProperty(
            name="Forward Axis",
            items=AXIS_ITEMS,
            default=D["forward_axis"],
            description="The file's axis that becomes Blender's Y (forward)",
        ),
        "up_axis": EnumProperty(
            name="Up Axis",
            items=AXIS_ITEMS,
            default=D["up_axis"],
            description="The file's axis that becomes Blender's Z (up); Y for a Y-up scan",
        ),
        "mesh_spheres": BoolProperty(
            name="Mesh Spheres",
            default=D["mesh_spheres"],
            update=_mesh_spheres_changed,
            description="Make each point a small sphere mesh (12 vertices, 20 triangles) so that Workbench's "
            "Attribute colour (Solid shading) shows the colours; Blender's Workbench draws point "
            "clouds in one colour. Cycles, EEVEE and PointAO render true spheres without it",
        ),
    }


class PointAOImportSettings(bpy.types.PropertyGroup):
    """An imported object's import options: used for every frame of a time series, and
    editable after the import (Apply makes the object again from its file)."""

    __annotations__ = {
        **option_properties(),
        "auto_radius": FloatProperty(
            name="Automatic Radius", default=0.0, precision=5, description="From frame 0's point spacing (0: not used)"
        ),
    }


# the field each radius and colour mode uses
RADIUS_FIELD = {"CONSTANT": "radius", "ATTRIBUTE": "radius_attribute", "TYPES": "type_radii"}
COLOR_FIELD = {"ATTRIBUTE": "color_attribute", "CONSTANT": "color_constant"}


def draw_options(layout, st, auto_radius=0.0):
    """The import options, grouped and shown as the chosen modes need them: the import
    operator's (in the file browser) and an imported object's (its PointAO Import panel)."""
    col = layout.column()
    for name in ("radius_mode", RADIUS_FIELD.get(st.radius_mode), "radius_scale"):
        if name:
            col.prop(st, name)
    if auto_radius > 0:
        col.label(text=f"Automatic radius {auto_radius:.4g} (from the point spacing)")
    col = layout.column()
    for name in ("color_mode", COLOR_FIELD.get(st.color_mode)):
        if name:
            col.prop(st, name)
    if st.color_mode in ("ATTRIBUTE", "ELEVATION", "AUTO"):
        col.prop(st, "colormap")
        col.prop(st, "color_range_user")
        sub = col.column(align=True)
        sub.enabled = st.color_range_user
        sub.prop(st, "color_min")
        sub.prop(st, "color_max")
    col = layout.column()
    col.prop(st, "every_nth")
    col.prop(st, "fraction")
    col.prop(st, "max_count")
    col.prop(st, "use_crop")
    if st.use_crop:
        col.prop(st, "crop_min")
        col.prop(st, "crop_max")
    col = layout.column()
    col.prop(st, "forward_axis")
    col.prop(st, "up_axis")
    col.prop(st, "mesh_spheres")


class IMPORT_SCENE_OT_pointao_points(bpy.types.Operator, ImportHelper):
    """Import particles or a point cloud as spheres (PLY, LAS/LAZ, E57, PCD, XYZ/extended XYZ, PTS, CSV,
    LAMMPS dump, HOOMD GSD, NumPy)"""

    bl_idname = "import_scene.pointao_points"
    bl_label = "Import Points (PointAO)"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    __annotations__ = {
        "filter_glob": StringProperty(default=";".join(f"*{e}" for e in supported_extensions()), options={"HIDDEN"}),
        **option_properties(),
    }

    def import_options(self) -> Options:
        return Options(
            **{f: getattr(self, f) for f in OPTION_FIELDS},
            crop=(tuple(self.crop_min), tuple(self.crop_max)) if self.use_crop else None,
            color_range=(self.color_min, self.color_max) if self.color_range_user else None,
        )

    def draw(self, context):
        self.layout.use_property_split = True
        self.layout.use_property_decorate = False
        draw_options(self.layout, self)

    def execute(self, context):
        try:
            ob, msg = import_points(context, self.filepath, self.import_options())
        except ReaderError as exc:
            self.report({"ERROR"}, f"PointAO import: {exc}")
            return {"CANCELLED"}
        except (OSError, MemoryError) as exc:
            self.report({"ERROR"}, f"PointAO import: {Path(self.filepath).name}: {exc}")
            return {"CANCELLED"}
        return self.done(context, ob, msg)

    def done(self, context, ob, msg):
        for other in context.view_layer.objects:
            other.select_set(False)
        ob.select_set(True)
        context.view_layer.objects.active = ob
        frame_new_object(context, ob)
        self.report({"INFO"}, msg)
        return {"FINISHED"}

    def invoke(self, context, event):
        if self.filepath:  # dropped on the viewport: the FileHandler gives the path
            return self.start_modal(context)
        return ImportHelper.invoke(self, context, event)

    # The file browser calls execute(); a drop calls invoke(). Both run in the UI, where a
    # long read should not freeze Blender: the modal path reads chunk by chunk on a timer and
    # ESC stops it (nothing is in the scene until the last step).
    def start_modal(self, context):
        self._steps = import_steps(context, self.filepath, self.import_options())
        self._timer = context.window_manager.event_timer_add(0.01, window=context.window)
        context.window_manager.progress_begin(0, 100)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._steps.close()
            self.finish(context)
            self.report({"WARNING"}, f"PointAO import of {Path(self.filepath).name} cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            context.window_manager.progress_update(int(100 * next(self._steps)))
            return {"RUNNING_MODAL"}
        except StopIteration as done:
            self.finish(context)
            return self.done(context, *done.value)
        except (ReaderError, OSError, MemoryError) as exc:
            self.finish(context)
            self.report({"ERROR"}, f"PointAO import: {exc}")
            return {"CANCELLED"}

    def finish(self, context):
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()


class POINTAO_FH_import(bpy.types.FileHandler):
    bl_idname = "POINTAO_FH_import"
    bl_label = "PointAO points"
    bl_import_operator = "import_scene.pointao_points"
    bl_file_extensions = ";".join(supported_extensions())

    @classmethod
    def poll_drop(cls, context):
        return context.area is not None and context.area.type == "VIEW_3D"


MENU_FORMATS = (  # File > Import entries: label, file filter
    ("LIDaR LAS/LAZ (PointAO)", "*.las;*.laz"),
    ("Point Cloud PLY (PointAO)", "*.ply"),
    ("Point Cloud PCD (PointAO)", "*.pcd"),
    ("Point Cloud E57 (PointAO)", "*.e57"),
    ("Point Table XYZ/PTS/TXT/CSV (PointAO)", "*.xyz;*.pts;*.txt;*.csv;*.gz;*.bz2;*.xz"),
    ("Particles LAMMPS Dump (PointAO)", "*.lammpstrj;*.dump;*.lammps;*.gz;*.bz2;*.xz"),
    ("Particles XYZ/Extended XYZ (PointAO)", "*.xyz;*.extxyz;*.gz;*.bz2;*.xz"),
    ("Particles HOOMD GSD (PointAO)", "*.gsd"),
    ("Points NumPy (PointAO)", "*.npy"),
)


def menu_import(self, context):
    for label, glob in MENU_FORMATS:
        self.layout.operator(IMPORT_SCENE_OT_pointao_points.bl_idname, text=label).filter_glob = glob


class OBJECT_OT_pointao_apply_import(bpy.types.Operator):
    """Make the points again from their file with the edited import settings"""

    bl_idname = "object.pointao_apply_import"
    bl_label = "Apply Import Settings"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        ob = context.object
        return ob is not None and "pointao_source" in ob

    def execute(self, context):
        ob = context.object
        try:
            apply_settings(ob)
        except (ReaderError, IndexError) as exc:
            self.report({"ERROR"}, f"PointAO: {exc}")
            return {"CANCELLED"}
        except OSError as exc:
            self.report({"ERROR"}, f"PointAO: {Path(ob['pointao_source']).name}: {exc.strerror or exc}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"{ob.name}: {len(ob.data.vertices):,} points")
        return {"FINISHED"}


class OBJECT_PT_pointao_import(bpy.types.Panel):
    """Object properties: the import settings of a PointAO import, editable after it."""

    bl_label = "PointAO Import"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return context.object is not None and "pointao_source" in context.object

    def draw(self, context):
        ob = context.object
        st = ob.pointao_import
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.label(text=Path(ob["pointao_source"]).name, icon="FILE")
        if int(ob.get("pointao_frames", 1)) > 1:
            layout.label(text=f"{ob['pointao_frames']} frames, from scene frame {ob.get('pointao_frame_start', 1)}")
        for key in ("pointao_frames_note", "pointao_frame_error"):
            if key in ob:
                layout.label(text=str(ob[key]), icon="ERROR")
        draw_options(layout, st, st.auto_radius)
        layout.operator(OBJECT_OT_pointao_apply_import.bl_idname, icon="FILE_REFRESH")


def frame_new_object(context, ob):
    """Frame ``ob`` in every 3D view of the window and fit the views' clip start to it (the
    clip end only grows, so the rest of the scene stays in view). Does nothing without a
    window (the bpy module, background mode)."""
    screen = getattr(context, "screen", None)
    if getattr(context, "window", None) is None or screen is None:
        return False
    size = float(np.linalg.norm(np.array(ob.dimensions)))
    start, end = view_clip_range(size)
    for area in screen.areas:
        if area.type != "VIEW_3D":
            continue
        space = area.spaces.active
        space.clip_start = start
        space.clip_end = max(space.clip_end, end)
        region = next((r for r in area.regions if r.type == "WINDOW"), None)
        if region is not None:
            with context.temp_override(window=context.window, area=area, region=region):
                bpy.ops.view3d.view_selected()
    return True


classes = (
    PointAOImportSettings,
    IMPORT_SCENE_OT_pointao_points,
    POINTAO_FH_import,
    OBJECT_OT_pointao_apply_import,
    OBJECT_PT_pointao_import,
)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.Object.pointao_import = bpy.props.PointerProperty(type=PointAOImportSettings)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)
    ensure_frame_handler()


def unregister():
    if _on_frame_change in bpy.app.handlers.frame_change_pre:
        bpy.app.handlers.frame_change_pre.remove(_on_frame_change)
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    del bpy.types.Object.pointao_import
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
