"""File > Import for point files: one object per file whose vertices carry every attribute,
a Geometry Nodes "Mesh to Points" modifier so Cycles and EEVEE render true spheres, time
series that follow the scene frame (read from disk frame by frame), and no trace in the scene
when something goes wrong."""

from __future__ import annotations

import re
import time
from pathlib import Path

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..importers import ReaderError, read, read_steps, supported_extensions
from ..importers.pointset import column_bounds
from . import colormaps

GN_GROUP = "PointAO Mesh to Points"
_SERIES: dict = {}  # source path -> PointSet of frame 0 (holds the frame index, not the frames)


# ------------------------------------------------------------------ selection (pure NumPy)
def select(ps, every_nth=1, fraction=1.0, max_count=0, crop=None, seed=0):
    """Indices of the points to keep: finite ones, inside the crop box (original coordinates),
    every Nth, a random fraction, at most max_count. Returns (indices, non-finite count);
    indices is None when every point is kept (no index array, no copies)."""
    n = ps.count
    pts = ps.stored_positions  # float32 where the file is (same values, no float64 copy)
    everything = crop is None and every_nth <= 1 and fraction >= 1.0 and not (max_count and n > max_count)
    if everything:
        lo, hi = ps.column_bounds()  # finite bounds: every coordinate is finite
        if np.isfinite(lo).all() and np.isfinite(hi).all():
            return None, 0
    finite = np.all(np.isfinite(pts), axis=1)
    keep = finite.copy()
    if crop is not None:
        lo, hi = np.asarray(crop[0], float), np.asarray(crop[1], float)
        keep &= np.all((pts >= lo) & (pts <= hi), axis=1)
    idx = np.flatnonzero(keep)
    if every_nth > 1:
        idx = idx[:: int(every_nth)]
    rng = np.random.default_rng(seed)
    if fraction < 1.0:
        idx = np.sort(rng.choice(idx, size=int(round(len(idx) * max(fraction, 0.0))), replace=False))
    if max_count and len(idx) > max_count:
        idx = np.sort(rng.choice(idx, size=int(max_count), replace=False))
    return idx, int(np.count_nonzero(~finite))


def exact_origin(lo, hi) -> np.ndarray:
    """Rounded centre of the bounds [lo, hi], representable in float32, so that the object's
    location (float32) holds it exactly and local + location gives back the original
    coordinates."""
    return (
        np.round(0.5 * (np.asarray(lo, np.float64) + np.asarray(hi, np.float64))).astype(np.float32).astype(np.float64)
    )


def local_coordinates(pos, origin, in_place=False) -> np.ndarray:
    """float32 (N, 3) positions relative to ``origin`` (float32-exact). float64 input: the
    difference is taken in float64, then rounded once. float32 input: float32 subtraction
    rounds the exact difference once too, so both give the correctly rounded local value.
    Contiguous input is subtracted as rows of 1,024 points (a 3,072-wide broadcast, which
    NumPy vectorises; a 3-wide one it does not). ``in_place``: a float32 ``pos`` that the
    caller will not use again becomes the result (no second copy of a big cloud)."""
    pos = np.asarray(pos)
    own = in_place and pos.dtype == np.float32 and pos.flags.writeable and pos.flags.c_contiguous
    local = pos if own else np.empty(pos.shape, np.float32)
    origin = np.asarray(origin, np.float32 if pos.dtype == np.float32 else np.float64)
    n = len(pos)
    rows = n // 1024
    if pos.flags.c_contiguous and rows:
        wide = np.tile(origin, 1024)
        np.subtract(pos[: rows * 1024].reshape(rows, 3072), wide, out=local[: rows * 1024].reshape(rows, 3072),
                    casting="same_kind")  # fmt: skip
        np.subtract(pos[rows * 1024 :], origin, out=local[rows * 1024 :], casting="same_kind")
    else:
        np.subtract(pos, origin, out=local, casting="same_kind")
    return local


# ------------------------------------------------------------------ Blender data
def mesh_to_points_group():
    """The shared node group: Mesh to Points with the 'radius' attribute as radius."""
    ng = bpy.data.node_groups.get(GN_GROUP)
    if ng is not None:
        return ng, False
    ng = bpy.data.node_groups.new(GN_GROUP, "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi, go = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    m2p = ng.nodes.new("GeometryNodeMeshToPoints")
    na = ng.nodes.new("GeometryNodeInputNamedAttribute")
    na.data_type = "FLOAT"
    na.inputs["Name"].default_value = "radius"
    ng.links.new(gi.outputs[0], m2p.inputs["Mesh"])
    ng.links.new(na.outputs["Attribute"], m2p.inputs["Radius"])
    ng.links.new(m2p.outputs["Points"], go.inputs[0])
    gi.location, na.location, m2p.location, go.location = (-400, 0), (-400, -150), (-150, 0), (100, 0)
    return ng, True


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
    if colors is not None:
        c = mesh.attributes.new("color", "FLOAT_COLOR", "POINT")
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


class Options:
    """Import options (the operator's properties, or keyword arguments from scripts)."""

    def __init__(self, **kw):
        self.radius_mode = kw.get("radius_mode", "AUTO")  # AUTO | CONSTANT | ATTRIBUTE | TYPES
        self.radius = kw.get("radius", 0.0)  # 0 = from the point spacing
        self.radius_attribute = kw.get("radius_attribute", "")
        self.radius_scale = kw.get("radius_scale", 1.0)
        self.type_radii = kw.get("type_radii", "")  # TYPES: "label=radius, ..."
        self.color_mode = kw.get("color_mode", "AUTO")  # AUTO | ATTRIBUTE | NONE
        self.color_attribute = kw.get("color_attribute", "")
        self.colormap = kw.get("colormap", "viridis")
        self.every_nth = kw.get("every_nth", 1)
        self.fraction = kw.get("fraction", 1.0)
        self.max_count = kw.get("max_count", 0)
        self.crop = kw.get("crop")


def spacing_radius(lo, hi, count) -> float:
    """Half the mean point spacing in the bounding box: a radius for files without one."""
    if count < 2:
        return 0.5
    ext = np.asarray(hi, np.float64) - np.asarray(lo, np.float64)
    ext = ext[ext > 0]
    if len(ext) == 0:
        return 0.5
    return float(0.5 * (np.prod(ext) / count) ** (1.0 / len(ext)))


CATEGORY_KEYS = ("species", "element", "type", "typeid", "classification")


def type_radii(ps, attrs, radii, spec: str, path):
    """Radii with some species/types set by 'label=radius' pairs. A label is a category's
    name (the reader's ``<key>_names``, e.g. 'O') or its number (a LAMMPS type, a LAS class)."""
    key = next((k for k in CATEGORY_KEYS if k in attrs), None)
    if key is None:
        raise ReaderError(path, "no species, element, type or classification column for per-type radii")
    codes = np.asarray(attrs[key])
    names = ps.metadata.get(f"{key}_names") or ps.metadata.get("type_names" if key == "typeid" else "")
    out = np.array(radii, np.float32, copy=True)
    for pair in [w for w in re.split(r"[,;\s]+", spec.strip()) if w]:
        label, _, value = pair.partition("=")
        try:
            r = float(value)
        except ValueError:
            raise ReaderError(path, f"per-type radius {pair!r} is not 'label=radius'") from None
        if names and label in names:
            hit = codes == names.index(label)
        elif label.lstrip("-").isdigit() and not names:
            hit = codes == int(label)
        else:
            have = names or sorted({int(c) for c in np.unique(codes)})
            raise ReaderError(
                path, f"no {key} {label!r} for a per-type radius (there are: {', '.join(map(str, have))})"
            )
        out[hit] = r
    return out


def point_values(ps, idx, opt: Options, path):
    """Radii, colours and attributes of the kept points, by the options; plus their bounds
    and, when coloured by an attribute, the legend (colour map, min, max, attribute)."""
    if idx is None or len(idx) == ps.count:
        idx = slice(None)  # everything kept: views, not copies (a LIDaR tile is gigabytes)
    attrs = {k: np.asarray(v)[idx] for k, v in ps.attributes.items() if len(v) == ps.count}
    pos = ps.stored_positions[idx]
    count = len(pos)
    lo, hi = ps.column_bounds() if isinstance(idx, slice) else column_bounds(pos)  # the kept points are finite
    if opt.radius_mode == "ATTRIBUTE":
        if opt.radius_attribute not in ps.attributes:
            raise ReaderError(path, f"no attribute {opt.radius_attribute!r} for the radius "
                                    f"(there are: {', '.join(ps.attributes) or 'none'})")  # fmt: skip
        radii = np.asarray(ps.attributes[opt.radius_attribute], np.float64)[idx]
    elif opt.radius_mode == "CONSTANT" or ps.radii is None:
        radii = np.full(count, opt.radius if opt.radius > 0 else spacing_radius(lo, hi, count), np.float32)
    else:
        radii = ps.radii[idx]
    if opt.radius_mode == "TYPES":
        radii = type_radii(ps, attrs, radii, opt.type_radii, path)
    radii = np.asarray(radii, np.float32) * np.float32(opt.radius_scale)
    colors = legend = None
    if opt.color_mode == "ATTRIBUTE":
        if opt.color_attribute not in attrs:
            raise ReaderError(path, f"no attribute {opt.color_attribute!r} to colour by "
                                    f"(there are: {', '.join(attrs) or 'none'})")  # fmt: skip
        v = attrs[opt.color_attribute]
        v = v if v.ndim == 1 else np.linalg.norm(v, axis=1)
        colors = colormaps.apply(v, opt.colormap)
        finite = np.asarray(v, np.float64)[np.isfinite(v)]
        legend = (opt.colormap, float(finite.min()) if len(finite) else 0.0,
                      float(finite.max()) if len(finite) else 1.0, opt.color_attribute)  # fmt: skip
    elif opt.color_mode == "AUTO":
        if ps.colors is not None:
            colors = ps.colors[idx]
        elif any(k in attrs for k in CATEGORY_KEYS):  # species, element, type, GSD typeid, LAS class
            key = next(k for k in CATEGORY_KEYS if k in attrs)
            colors = colormaps.apply(attrs[key], "categorical")
    return pos, radii, colors, attrs, (lo, hi), legend


def build_object(context, name, pos, radii, colors, attrs, bounds, collection=None, consume=False):
    """Mesh object + Mesh to Points modifier; removes everything it made if anything fails.
    ``consume``: ``pos`` is not used again by the caller and may be overwritten."""
    made_mesh = made_ob = None
    made_group = False
    try:
        origin = exact_origin(*bounds)
        made_mesh = bpy.data.meshes.new(name)
        local = local_coordinates(pos, origin, in_place=consume)
        write_points(made_mesh, local, radii, colors, attrs)
        made_ob = bpy.data.objects.new(name, made_mesh)
        made_ob.location = origin
        made_ob["pointao_origin"] = [float(v) for v in origin]
        ng, made_group = mesh_to_points_group()
        mod = made_ob.modifiers.new("PointAO Points", "NODES")
        mod.node_group = ng
        (collection or context.scene.collection).objects.link(made_ob)
        return made_ob
    except Exception:
        if made_ob is not None:
            bpy.data.objects.remove(made_ob)
        if made_mesh is not None:
            bpy.data.meshes.remove(made_mesh)
        if made_group:
            bpy.data.node_groups.remove(bpy.data.node_groups[GN_GROUP])
        raise


def import_steps(context, filepath, opt: Options | None = None, pointset=None):
    """Generator: yields progress fractions while reading (between chunks), then makes the
    object and returns (object, message). Nothing is added to the scene before the last
    step, so closing the generator early (ESC) leaves the scene as it was. Raises
    ReaderError with a message naming the file; the scene is then exactly as before.
    ``pointset``: the file already read (the command line checks it before Blender starts)."""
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
    thinned = "thinned" in ps.metadata  # every Nth and the crop already applied by the reader
    idx, nonfinite = select(ps, 1 if thinned else opt.every_nth, opt.fraction, opt.max_count,
                            None if thinned else opt.crop)  # fmt: skip
    kept = ps.count if idx is None else len(idx)
    if kept == 0:
        raise ReaderError(path, "no points left to import" + (f" ({nonfinite} not finite)" if nonfinite else ""))
    pos, radii, colors, attrs, bounds, legend = point_values(ps, idx, opt, path)
    if not np.any(np.isfinite(radii) & (radii > 0)):
        raise ReaderError(path, "no point has a finite radius > 0")
    yield 0.9
    # a file this import read itself and does not keep (not a time series): its float32
    # positions become the local coordinates in place
    consume = pointset is None and ps.frame_count == 1
    ob = build_object(context, path.stem, pos, radii, colors, attrs, bounds, consume=consume)
    if legend:  # what the colour legend shows
        ob["pointao_colormap"], lo, hi, ob["pointao_color_attribute"] = legend
        ob["pointao_color_range"] = [lo, hi]
    if ps.frame_count > 1:
        ob["pointao_source"] = str(path.resolve())
        ob["pointao_frames"] = ps.frame_count
        ob["pointao_frame_start"] = context.scene.frame_start
        ob["pointao_frame_loaded"] = 0
        _SERIES[str(path.resolve())] = ps
        ensure_frame_handler()
    msg = f"Imported {kept:,} points from {path.name} in {time.perf_counter() - t0:.2f} s"
    if nonfinite:
        msg += f"; dropped {nonfinite:,} non-finite points"
    if ps.frame_count > 1:
        msg += f"; {ps.frame_count} frames follow the scene frame"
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


# ------------------------------------------------------------------ time series
def load_frame(ob, index: int):
    """Positions (and the file's attributes) of frame ``index``, read from disk now."""
    src = ob["pointao_source"]
    first = _SERIES.get(src)
    if first is None:
        first = _SERIES[src] = read(src)
    ps = first if index == 0 else first.load_frame(index)
    pts = ps.stored_positions
    finite = np.all(np.isfinite(pts), axis=1)
    origin = np.array(ob["pointao_origin"], np.float64)
    mesh = ob.data
    radius = mesh.attributes["radius"].data[0].value if len(mesh.vertices) else 0.5
    radii = ps.radii[finite] if ps.radii is not None else np.full(int(finite.sum()), radius)
    colors = mesh.attributes.get("color")
    keep_colors = None
    if colors is not None and len(colors.data) == int(finite.sum()):
        keep_colors = np.empty(len(colors.data) * 4, np.float32)
        colors.data.foreach_get("color", keep_colors)
        keep_colors = keep_colors.reshape(-1, 4)
    attrs = {k: np.asarray(v)[finite] for k, v in ps.attributes.items() if len(v) == ps.count}
    mesh.clear_geometry()
    for a in [a.name for a in mesh.attributes if not a.name.startswith(".") and a.name != "position"]:
        mesh.attributes.remove(mesh.attributes[a])
    write_points(mesh, local_coordinates(pts[finite], origin), radii, keep_colors, attrs)
    ob["pointao_frame_loaded"] = index


@bpy.app.handlers.persistent
def _on_frame_change(scene, depsgraph=None):
    for ob in scene.objects:
        if "pointao_source" not in ob or ob.type != "MESH":
            continue
        n = int(ob.get("pointao_frames", 1))
        index = min(max(scene.frame_current - int(ob.get("pointao_frame_start", 1)), 0), n - 1)
        if index != ob.get("pointao_frame_loaded"):
            try:
                load_frame(ob, index)
            except (ReaderError, OSError, IndexError) as exc:
                print(f"PointAO: {ob.name}: frame {index} could not be read ({exc})")


def ensure_frame_handler():
    if _on_frame_change not in bpy.app.handlers.frame_change_pre:
        bpy.app.handlers.frame_change_pre.append(_on_frame_change)


# ------------------------------------------------------------------ operator, menu, drag and drop
RADIUS_ITEMS = (
    ("AUTO", "Automatic", "From the file (radius column, van der Waals radius of the element), else constant"),
    ("CONSTANT", "Constant", "The same radius for every point (0: half the mean point spacing)"),
    ("ATTRIBUTE", "Attribute", "Take the radius from a named column"),
    ("TYPES", "Per Type", "Radii per species or type ('O=1.52, H=1.2' or '1=0.5 2=0.3'); other types automatic"),
)
COLOR_ITEMS = (
    ("AUTO", "Automatic", "The file's colours, else categories by species/type/classification"),
    ("ATTRIBUTE", "Attribute", "Colour by a named attribute through a colour map"),
    ("NONE", "None", "Use the object colour"),
)


class IMPORT_SCENE_OT_pointao_points(bpy.types.Operator, ImportHelper):
    """Import particles or a point cloud as spheres (PLY, LAS/LAZ, XYZ, PTS, CSV, LAMMPS, NPY)"""

    bl_idname = "import_scene.pointao_points"
    bl_label = "Import Points (PointAO)"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filter_glob: StringProperty(default=";".join(f"*{e}" for e in supported_extensions()), options={"HIDDEN"})
    radius_mode: EnumProperty(name="Radius", items=RADIUS_ITEMS, default="AUTO")
    radius: FloatProperty(name="Constant Radius", default=0.0, min=0.0, soft_max=10.0)
    radius_attribute: StringProperty(name="Radius Attribute", default="radius")
    radius_scale: FloatProperty(name="Radius Scale", default=1.0, min=0.0, soft_max=10.0)
    type_radii: StringProperty(name="Type Radii", default="",
                               description="label=radius pairs for the Per Type radius, such as 'O=1.52, H=1.2' "
                                           "or '1=0.5 2=0.3' (species, type, element or classification)")  # fmt: skip
    color_mode: EnumProperty(name="Colour", items=COLOR_ITEMS, default="AUTO")
    color_attribute: StringProperty(name="Colour Attribute", default="intensity")
    colormap: EnumProperty(name="Colour Map", items=[(n, n.title(), "") for n in colormaps.NAMES], default="viridis")
    every_nth: IntProperty(name="Every Nth", default=1, min=1)
    fraction: FloatProperty(name="Random Fraction", default=1.0, min=0.0, max=1.0, subtype="FACTOR")
    max_count: IntProperty(name="Maximum Count", description="0: no limit", default=0, min=0)
    use_crop: BoolProperty(name="Crop", default=False)
    crop_min: FloatVectorProperty(name="Crop Min", size=3, default=(-1e9, -1e9, -1e9))
    crop_max: FloatVectorProperty(name="Crop Max", size=3, default=(1e9, 1e9, 1e9))

    def import_options(self) -> Options:
        return Options(
            radius_mode=self.radius_mode, radius=self.radius, radius_attribute=self.radius_attribute,
            radius_scale=self.radius_scale, type_radii=self.type_radii, color_mode=self.color_mode, color_attribute=self.color_attribute,
            colormap=self.colormap, every_nth=self.every_nth, fraction=self.fraction, max_count=self.max_count,
            crop=(tuple(self.crop_min), tuple(self.crop_max)) if self.use_crop else None,
        )  # fmt: skip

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


classes = (IMPORT_SCENE_OT_pointao_points, POINTAO_FH_import)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)
    ensure_frame_handler()


def unregister():
    if _on_frame_change in bpy.app.handlers.frame_change_pre:
        bpy.app.handlers.frame_change_pre.remove(_on_frame_change)
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
