"""Imported points made ready for Blender, without Blender: which points are kept, their
local coordinates, radii, colours and attributes by the import options (the operator in
blender/importer.py writes them into an object)."""

from __future__ import annotations

import re

import numpy as np

from ...importers import ReaderError
from ...importers.elements import element_color
from ...importers.pointset import column_bounds, srgb_to_linear
from ...importers.spacing import automatic_radius
from . import colormaps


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
        np.subtract(
            pos[: rows * 1024].reshape(rows, 3072),
            wide,
            out=local[: rows * 1024].reshape(rows, 3072),
            casting="same_kind",
        )
        np.subtract(pos[rows * 1024 :], origin, out=local[rows * 1024 :], casting="same_kind")
    else:
        np.subtract(pos, origin, out=local, casting="same_kind")
    return local


OPTION_FIELDS = (
    "radius_mode",
    "radius",
    "radius_attribute",
    "radius_scale",
    "type_radii",
    "color_mode",
    "color_attribute",
    "colormap",
    "color_constant",
    "every_nth",
    "fraction",
    "max_count",
    "forward_axis",
    "up_axis",
    "mesh_spheres",
)


AXES = ("X", "Y", "Z", "NEGATIVE_X", "NEGATIVE_Y", "NEGATIVE_Z")


# Every import option and its default: the import operator's and an object's import settings
# (blender/importer.py) take theirs from here too.
IMPORT_DEFAULTS = {
    "radius_mode": "AUTO",  # AUTO | CONSTANT | ATTRIBUTE | TYPES
    "radius": 0.0,  # CONSTANT; 0 = from the point spacing
    "radius_attribute": "radius",  # ATTRIBUTE
    "radius_scale": 1.0,
    "type_radii": "",  # TYPES: "label=radius, ..."
    "color_mode": "AUTO",  # AUTO | ATTRIBUTE | ELEVATION | CONSTANT | NONE
    "color_attribute": "intensity",  # ATTRIBUTE
    "colormap": "viridis",
    "color_constant": (0.8, 0.8, 0.8, 1.0),  # CONSTANT: linear RGBA
    "forward_axis": "Y",  # the file's axes (Blender's: Y forward, Z up)
    "up_axis": "Z",
    "mesh_spheres": False,  # a sphere mesh per point (Workbench colours)
    "every_nth": 1,
    "fraction": 1.0,
    "max_count": 0,
}


class Options:
    """Import options (the operator's properties, an object's import settings, or keyword
    arguments from scripts). ``color_range``: the user's (min, max) for colour by attribute,
    None for frame 0's range."""

    def __init__(self, **kw):
        unknown = set(kw) - set(IMPORT_DEFAULTS) - {"crop", "color_range"}
        if unknown:
            raise TypeError(f"unknown import options: {', '.join(sorted(unknown))}")
        for name, default in IMPORT_DEFAULTS.items():
            setattr(self, name, kw.get(name, default))
        self.color_constant = tuple(self.color_constant)
        self.mesh_spheres = bool(self.mesh_spheres)
        self.crop = kw.get("crop")  # ((x, y, z) min, max) in the file's coordinates, or None
        self.color_range = kw.get("color_range")

    @classmethod
    def from_settings(cls, st) -> Options:
        """The options an object's import settings (``ob.pointao_import``) hold."""
        kw = {f: getattr(st, f) for f in OPTION_FIELDS}
        kw["crop"] = (tuple(st.crop_min), tuple(st.crop_max)) if st.use_crop else None
        kw["color_range"] = (st.color_min, st.color_max) if st.color_range_user else None
        return cls(**kw)

    def store(self, st):
        """Write these options into an object's import settings."""
        for f in OPTION_FIELDS:
            setattr(st, f, getattr(self, f))
        st.use_crop = self.crop is not None
        if self.crop is not None:
            st.crop_min, st.crop_max = self.crop
        st.color_range_user = self.color_range is not None
        if self.color_range is not None:
            st.color_min, st.color_max = self.color_range


def spacing_radius(points) -> float:
    """The automatic radius of points without one: from their nearest-neighbour spacing
    (importers.spacing; 0.5 when there is no spacing, such as a single point)."""
    r = automatic_radius(points)
    return 0.5 if r is None or not np.isfinite(r) or r <= 0 else r


CATEGORY_KEYS = ("species", "element", "type", "typeid", "classification")


POSITION_COLUMNS = {"x": 0, "y": 1, "z": 2, "elevation": 2}  # colour by a coordinate (original coordinates)


LIDAR_FORMATS = ("las", "laz", "e57")


def category_names(ps, key):
    return ps.metadata.get(f"{key}_names") or (ps.metadata.get("type_names") if key == "typeid" else None)


def type_radii(ps, attrs, radii, spec: str, path):
    """Radii with some species/types set by 'label=radius' pairs. A label is a category's
    name (the reader's ``<key>_names``, e.g. 'O') or its number (a LAMMPS type, a LAS class)."""
    key = next((k for k in CATEGORY_KEYS if k in attrs), None)
    if key is None:
        raise ReaderError(path, "no species, element, type or classification column for per-type radii")
    codes = np.asarray(attrs[key])
    names = category_names(ps, key)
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


def color_source(ps, attrs, pos, opt: Options, path):
    """What the points are coloured by: ('rgb', colours) | ('map', values, attribute name) |
    ('cpk', colours) | ('categories', codes) | None (the object colour)."""
    if opt.color_mode == "NONE":
        return None
    name = "z" if opt.color_mode == "ELEVATION" else opt.color_attribute
    if opt.color_mode in ("ATTRIBUTE", "ELEVATION"):
        if name in attrs:
            v = attrs[name]
            return "map", (v if v.ndim == 1 else np.linalg.norm(v, axis=1)), name
        if name.lower() in POSITION_COLUMNS:
            return "map", pos[:, POSITION_COLUMNS[name.lower()]], name
        raise ReaderError(
            path, f"no attribute {name!r} to colour by (there are: {', '.join(list(attrs) + ['x', 'y', 'z'])})"
        )
    if opt.color_mode == "CONSTANT":
        return "rgb", np.broadcast_to(np.asarray(opt.color_constant, np.float32), (len(pos), 4))
    # AUTO: the file's colours unless they are all black (unset RGB), then CPK colours for
    # elements, elevation for LIDaR, categories for species/types/classes
    if ps.colors is not None:
        c = ps.colors if len(ps.colors) == len(pos) else None
        if c is not None and np.any(c[:, :3] > 0):
            return "rgb", c
    key = next((k for k in CATEGORY_KEYS if k in attrs), None)
    names = category_names(ps, key) if key else None
    if names and all(element_color(n) is not None for n in names):
        table = np.ones((len(names), 4), np.float32)
        table[:, :3] = srgb_to_linear([element_color(n) for n in names])
        return "cpk", table[np.asarray(attrs[key], np.int64)]
    if str(ps.metadata.get("format", "")).split(" ")[0] in LIDAR_FORMATS:
        return "map", pos[:, 2], "z"
    if key is not None:
        return "categories", attrs[key]
    return None


def axis_matrix(opt: Options, path):
    """The rotation from the file's axes (forward, up) to Blender's (Y forward, Z up), the
    matrix Blender's importers build from their axis options (bpy_extras.io_utils.
    axis_conversion; tests/test_import_blender.py checks all 24 pairs against it); None for
    Blender's own axes. Its rows are the file's right (forward x up), forward and up axes."""
    fwd, up = opt.forward_axis, opt.up_axis
    if (fwd, up) == ("Y", "Z"):
        return None
    if fwd not in AXES or up not in AXES:
        raise ReaderError(path, f"axes must be one of {', '.join(AXES)} (got forward {fwd}, up {up})")
    if fwd[-1] == up[-1]:
        raise ReaderError(path, f"the forward and up axes must differ (both {fwd[-1]})")

    def unit(a):
        v = np.zeros(3)
        v["XYZ".index(a[-1])] = -1.0 if a.startswith("NEGATIVE_") else 1.0
        return v

    f, u = unit(fwd), unit(up)
    return np.array([np.cross(f, u), f, u], np.float64)


def _finite_range(v):
    f = np.asarray(v, np.float64)
    f = f[np.isfinite(f)]
    return (float(f.min()), float(f.max())) if len(f) else (0.0, 1.0)


def point_values(ps, idx, opt: Options, path, auto_radius=None, color_range=None):
    """Radii, colours and attributes of the kept points, by the options; plus their bounds
    and the values every later frame keeps: the automatic radius and the colour range (both
    computed here when not given, i.e. on frame 0). Returns (pos, radii, colors, attrs,
    bounds, fixed) with fixed = {'auto_radius', 'legend': (map, lo, hi, attribute) or None}."""
    if idx is None or len(idx) == ps.count:
        idx = slice(None)  # everything kept: views, not copies (a LIDaR tile is gigabytes)
    attrs = {k: np.asarray(v)[idx] for k, v in ps.attributes.items() if len(v) == ps.count}
    pos = ps.stored_positions[idx]
    count = len(pos)
    rot = axis_matrix(opt, path)
    if rot is not None:  # the file's axes to Blender's: positions and 3-vectors (normals, velocities)
        pos = np.asarray(pos, np.float64) @ rot.T
        attrs = {
            k: (v @ rot.T).astype(v.dtype) if v.ndim == 2 and v.shape[1] == 3 and v.dtype.kind == "f" else v
            for k, v in attrs.items()
        }
        lo, hi = column_bounds(pos)
    else:
        lo, hi = ps.column_bounds() if isinstance(idx, slice) else column_bounds(pos)  # the kept points are finite
    if opt.radius_mode == "CONSTANT":
        needs_auto = not opt.radius > 0
    else:
        needs_auto = opt.radius_mode != "ATTRIBUTE" and ps.radii is None
    if needs_auto and not auto_radius:
        auto_radius = spacing_radius(pos)
    if opt.radius_mode == "ATTRIBUTE":
        if opt.radius_attribute not in ps.attributes:
            raise ReaderError(
                path,
                f"no attribute {opt.radius_attribute!r} for the radius "
                f"(there are: {', '.join(ps.attributes) or 'none'})",
            )
        radii = np.asarray(ps.attributes[opt.radius_attribute], np.float64)[idx]
    elif opt.radius_mode == "CONSTANT" or ps.radii is None:
        radii = np.full(
            count, opt.radius if opt.radius > 0 and opt.radius_mode == "CONSTANT" else auto_radius, np.float32
        )
    else:
        radii = ps.radii[idx]
    if opt.radius_mode == "TYPES":
        radii = type_radii(ps, attrs, radii, opt.type_radii, path)
    radii = np.asarray(radii, np.float32) * np.float32(opt.radius_scale)
    colors = legend = None
    source = color_source(ps, attrs, pos, opt, path)
    if source is not None:
        kind = source[0]
        if kind in ("rgb", "cpk"):
            colors = source[1]
        elif kind == "categories":
            colors = colormaps.apply(source[1], "categorical")
        else:  # a colour map over a range fixed across frames: the user's, else frame 0's
            cmap = opt.colormap if opt.colormap != "categorical" or opt.color_mode == "ATTRIBUTE" else "viridis"
            rng = opt.color_range or color_range or _finite_range(source[1])
            colors = colormaps.apply(source[1], cmap, *(rng if cmap != "categorical" else (None, None)))
            legend = (cmap, float(rng[0]), float(rng[1]), source[2])
    return pos, radii, colors, attrs, (lo, hi), {"auto_radius": auto_radius, "legend": legend}


def frame_arrays(ps, opt: Options, path, auto_radius=None, color_range=None):
    """One frame's points by the options: (kept, non-finite, pos, radii, colors, attrs,
    bounds, fixed); see point_values."""
    thinned = "thinned" in ps.metadata  # every Nth and the crop already applied by the reader
    idx, nonfinite = select(
        ps, 1 if thinned else opt.every_nth, opt.fraction, opt.max_count, None if thinned else opt.crop
    )
    kept = ps.count if idx is None else len(idx)
    if kept == 0:
        raise ReaderError(path, "no points left to import" + (f" ({nonfinite} not finite)" if nonfinite else ""))
    pos, radii, colors, attrs, bounds, fixed = point_values(ps, idx, opt, path, auto_radius, color_range)
    if not np.any(np.isfinite(radii) & (radii > 0)):
        raise ReaderError(path, "no point has a finite radius > 0")
    return kept, nonfinite, pos, radii, colors, attrs, bounds, fixed


def view_clip_range(size: float) -> tuple[float, float]:
    """Clip start and end of a 3D view that shows data of bounding-box diagonal ``size``:
    Blender's defaults (0.01 and 1,000) scaled from the 10 m scene they fit. A 24-bit depth
    buffer's step at distance d is about d^2 / (clip start x 2^24), so the start has to follow
    the data's size: a 5 km tile seen from 10 km gets steps of about 600 m under the default
    0.01 and 1.2 m under 5 m (1.2 cm from 1 km)."""
    size = max(float(size), 1e-12)
    return size * 1e-3, size * 100.0
