"""``pointao`` command line: headless renders with the bpy module.

    pointao render [INPUT] [--demo NAME] --output OUT.png [--width W] [--height H]
                   [--method phong|ssao|gtao|pointao] [--preset draft|medium|high|ultra]
                   [--antialias N] [--filter-size PX] [--passes DIR] [--stats FILE.json] [--repeat N]
                   [--demo-size N] [--frames A-B]
                   [--radius R] [--radius-scale S] [--color-by NAME] [--colormap MAP]
                   [--color-range MIN MAX] [--color COLOUR] [--forward-axis AXIS] [--up-axis AXIS]
                   [--view NAME] [--azimuth DEG] [--elevation DEG] [--zoom Z]

Bad input exits with code 2 and one line on stderr naming the file and the problem.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import os
import re
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

from .core import colormaps, contract, demos, settings
from .core.frame import THREE_QUARTER
from .core.reference import FILM_MAX_WIDTH, FILM_MIN_WIDTH, film_width

AXIS_CHOICES = ("X", "Y", "Z", "-X", "-Y", "-Z")
VIEWS = {  # name: (azimuth, elevation) in degrees, as three_quarter_view takes them
    "front": (0.0, 0.0),
    "back": (180.0, 0.0),
    "right": (90.0, 0.0),
    "left": (-90.0, 0.0),
    "top": (0.0, 90.0),
    "bottom": (0.0, -90.0),
    "three-quarter": THREE_QUARTER,
}
POINT_OPTIONS = ("radius", "radius_scale", "color_by", "colormap", "color_range", "color", "forward_axis", "up_axis")


class InputError(Exception):
    """Bad input: reported as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise InputError(message)


def point_formats() -> str:
    """The file name endings the readers take, for --help."""
    from ..importers import READERS

    base = sorted({e for m in READERS for e in m.EXTENSIONS})
    return " ".join(base) + " (the text formats also as .gz, .bz2, .xz)"


def _axis(text: str) -> str:
    """'-z', 'NEGATIVE_Z' (the import operator's name) -> '-Z'."""
    return text.strip().upper().replace("NEGATIVE_", "-")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="pointao", description="PointAO for Blender, headless.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("render", help="render a .blend, a point file or a built-in demo")
    r.add_argument("input", nargs="?", help=".blend file or point file: " + point_formats())
    r.add_argument("--demo", choices=sorted(demos.GENERATORS), help="built-in demo (default: argon)")
    r.add_argument("--demo-size", type=int, help="number of points of the demo")
    r.add_argument("--output", "-o", required=True, help=".png (8-bit) or .exr (multilayer, every pass) to write")
    r.add_argument(
        "--width",
        type=int,
        help="image width in pixels (default: a .blend's own; else from --height at 16:9, or 960)",
    )
    r.add_argument(
        "--height", type=int, help="image height in pixels (default: a .blend's own; else from --width at 16:9, or 540)"
    )
    r.add_argument(
        "--method",
        choices=[m.lower() for m in settings.METHOD_NAMES],
        help="shading: PointAO, or Phong, SSAO, GTAO to compare (default: the scene's, pointao for a new one)",
    )
    r.add_argument(
        "--preset",
        choices=[p.lower() for p in settings.PRESETS],
        help="PointAO's quality: levels x samples, and so its AO distance, which --stats writes "
        f"(default: the scene's, {settings.DEFAULT_PRESET.lower()} for a new one)",
    )
    r.add_argument(
        "--antialias",
        type=int,
        choices=range(1, settings.MAX_ANTIALIAS + 1),
        metavar="N",
        help="N x N sub-pixels per pixel "
        f"(1 = off; default: the scene's setting, {settings.FINAL_ANTIALIAS} for a new scene)",
    )
    r.add_argument(
        "--filter-size",
        type=float,
        metavar="PX",
        help="anti-aliasing's pixel filter: how far (pixels) from a pixel's centre its sub-pixels are weighed "
        "in, a Blackman-Harris window as Cycles' Filter Size; 0 = the plain mean of the pixel's own "
        f"sub-pixels, else 0.5..3; no effect with --antialias 1 (default: the scene's Filter Size, "
        f"{settings.FILM_FILTER_SIZE} for a new scene)",
    )
    r.add_argument("--passes", help="folder for Combined/AO/Depth/Normal .npy and .png")
    r.add_argument(
        "--stats",
        help="JSON file with the frame's and each stage's timings, the settings used (ao_distance, in "
        "scene units, for a Cycles AO pass to compare with) and the point count",
    )
    r.add_argument("--repeat", type=int, default=0, help="timed frames after one warm-up frame")
    r.add_argument(
        "--frames",
        help="A-B or A: render these scene frames (time series follow them); '#' in "
        "--output become the zero-padded frame number",
    )
    pts = r.add_argument_group("point files", "as the import operator's options (a point file INPUT only)")
    pts.add_argument(
        "--radius",
        type=float,
        metavar="R",
        help="constant radius of every point (default: the file's radii, "
        "van der Waals radii of elements, else from the point spacing)",
    )
    pts.add_argument("--radius-scale", type=float, metavar="S", help="multiply every radius by this")
    pts.add_argument(
        "--color-by",
        metavar="NAME",
        help="colour by an attribute (see 'pointao info'), x, y, z or 'elevation', through --colormap",
    )
    pts.add_argument(
        "--colormap",
        choices=colormaps.NAMES,
        help="colour map of --color-by and of the automatic elevation colours (default viridis)",
    )
    pts.add_argument(
        "--color-range",
        nargs=2,
        type=float,
        metavar=("MIN", "MAX"),
        help="values mapped to the colour map's ends (default: the data's range, frame 0's)",
    )
    pts.add_argument(
        "--color",
        metavar="COLOUR",
        help="one colour for every point: #rrggbb or r,g,b in 0..1 (sRGB, as a colour picker shows it)",
    )
    pts.add_argument(
        "--forward-axis",
        type=_axis,
        choices=AXIS_CHOICES,
        help="the file's axis that becomes Blender's Y (default Y; write a negative one as --forward-axis=-Z)",
    )
    pts.add_argument(
        "--up-axis",
        type=_axis,
        choices=AXIS_CHOICES,
        help="the file's axis that becomes Blender's Z (default Z; Y for a Y-up scan)",
    )
    v = r.add_argument_group(
        "view", "where the camera looks from; it frames everything (not for a .blend with a camera unless given)"
    )
    v.add_argument(
        "--view",
        choices=sorted(VIEWS),
        help="a named view (Blender's numpad views; "
        f"default three-quarter: azimuth {THREE_QUARTER[0]:g}, elevation {THREE_QUARTER[1]:g})",
    )
    v.add_argument(
        "--azimuth", type=float, metavar="DEG", help="degrees about Z from the front view (90: from +X, the right)"
    )
    v.add_argument("--elevation", type=float, metavar="DEG", help="degrees above the horizon (90: from the top)")
    v.add_argument(
        "--zoom", type=float, metavar="Z", help="1 fits everything in the frame (default); 2 is twice as close"
    )
    r.set_defaults(func=cmd_render)
    i = sub.add_parser("info", help="what a point file holds (no Blender needed)")
    i.add_argument("input", help="point file: " + point_formats())
    i.add_argument("--json", action="store_true", help="print one JSON object")
    i.set_defaults(func=cmd_info)
    return p


def cmd_info(args) -> int:
    """Format, point count, frames, bounds (original coordinates, frame 0) and attributes."""
    from ..importers import ReaderError, read

    path = Path(args.input)
    try:
        ps = read(path)
    except ReaderError as exc:
        raise InputError(f"{path}: {exc.problem}") from None
    names = list(ps.attributes)
    names += [n for n, v in (("radius", ps.radii), ("color", ps.colors)) if v is not None]
    info = {
        "format": ps.metadata.get("format", path.suffix.lstrip(".")),
        "points": ps.count,
        "frames": ps.frame_count,
        "bounds": [[_short(v) for v in row] for row in ps.bounds()],
        "attributes": names,
    }
    note = ps.metadata.get("frames_note")
    if note:  # a cut last frame was left out: say so, as the import report does
        info["frames_note"] = note
    if args.json:
        print(json.dumps(info))
    else:
        lo, hi = info["bounds"]
        print(f"{path}: {info['format']}, {ps.count:,} points, {ps.frame_count} frame(s)")
        if note:
            print(f"  note: {note}")
        print(f"  bounds {lo} .. {hi}")
        print(f"  attributes: {', '.join(names) or '(none)'}")
    return 0


def _short(v: float) -> float:
    """A bound as the file holds it, without float noise: a value that is exactly a float32
    (a float32 file, or an E57 scan read through float64) as the shortest decimal of that
    float32 (0.094689, not 0.0946889966726), any other as 12 significant digits (848935.2,
    not 848935.2000000001)."""
    v = float(v)
    return float(str(np.float32(v))) if np.isfinite(v) and float(np.float32(v)) == v else float(f"{v:.12g}")


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except InputError as exc:
        message = str(exc)
    except MemoryError:
        message = "not enough memory"
    except OSError as exc:  # writing an output the checks could not foresee (a full disk)
        words = os_words(exc)
        message = (
            f"{exc.filename}: {words}" if exc.filename else f"cannot write the output: {words[:1].lower()}{words[1:]}"
        )
    print(f"pointao: {one_line(message)}", file=sys.stderr)
    return 2


def one_line(text: str) -> str:
    """A message as one line: a newline or other control character in a file name (or in a
    library's message) is shown escaped, never breaking the line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def os_words(exc: OSError) -> str:
    if isinstance(exc, FileNotFoundError):
        return "no such folder"
    if isinstance(exc, PermissionError):
        return "permission denied"
    if isinstance(exc, (NotADirectoryError, FileExistsError)):
        return "a part of the path is a file, not a folder"
    if isinstance(exc, IsADirectoryError):
        return "is a folder"
    if exc.errno == errno.EROFS:
        return "read-only file system"
    return exc.strerror or str(exc)


def save_words(message: str) -> str:
    """The reason in Blender's message about an image it could not save, in lower case."""
    import re

    reason = re.search(r"\(([^()]+)\)\s*cannot save", message)
    return reason.group(1).lower() if reason else message.removeprefix("Error: ").strip()


def writable(path: Path, is_folder=False) -> Path:
    """An output's folder made (if missing) and checked for writing before anything is
    rendered: a bad --output, --passes or --stats is one line, not a traceback at the end."""
    import os
    import tempfile

    folder = path if is_folder else path.parent
    try:
        if not is_folder and path.is_dir():
            raise InputError(f"cannot write {path}: is a folder")
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {os_words(exc)}") from None
    # a file made and removed first: its error tells a read-only mount from permissions (os.access
    # says 'no' to both) and sees what os.access cannot (root in /proc)
    try:
        handle, probe = tempfile.mkstemp(dir=folder, prefix=".pointao-probe-")
        os.close(handle)
        os.unlink(probe)
    except OSError as exc:
        words = "the folder takes no new files" if isinstance(exc, FileNotFoundError) else os_words(exc)
        raise InputError(f"cannot write {path}: {words}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"cannot write {path}: permission denied")
    return path


# --------------------------------------------------------------------------- input
MAX_DEMO_SIZE = 50_000_000  # points: about 2 GB of scene data


def load_input(args):
    """Check the input before Blender starts: ('blend', path) | ('points', PointSet, name)."""
    if args.input and args.demo:
        raise InputError("give either INPUT or --demo, not both")
    if args.width is not None and not 1 <= args.width <= 16384:
        raise InputError(f"--width must be in 1..16384, got {args.width}")
    if args.height is not None and not 1 <= args.height <= 16384:
        raise InputError(f"--height must be in 1..16384, got {args.height}")
    if args.repeat < 0:
        raise InputError(f"--repeat must be >= 0, got {args.repeat}")
    lo, hi = FILM_MIN_WIDTH, FILM_MAX_WIDTH
    if args.filter_size is not None and not (args.filter_size == 0.0 or lo <= args.filter_size <= hi):
        raise InputError(f"--filter-size must be 0 or in {lo:g}..{hi:g} pixels, got {args.filter_size:g}")
    check_view(args)
    given = [o for o in POINT_OPTIONS if getattr(args, o, None) is not None]
    if given and (not args.input or Path(args.input).suffix.lower() == ".blend"):
        names = ", ".join("--" + o.replace("_", "-") for o in given)
        raise InputError(f"{names}: for a point file INPUT only (not a .blend or a demo)")
    if given:
        import_options(args)  # bad values end here, before Blender starts
    if args.demo_size is not None and not 1 <= args.demo_size <= MAX_DEMO_SIZE:
        raise InputError(f"--demo-size must be in 1..{MAX_DEMO_SIZE:,}, got {args.demo_size:,}")
    if not args.input:
        try:
            return ("demo", demos.make(args.demo or "argon", args.demo_size))
        except ValueError as exc:
            raise InputError(str(exc)) from None
    path = Path(args.input)
    if path.suffix.lower() == ".blend":
        if not path.exists():
            raise InputError(f"{path}: file not found")
        head = _head(path)
        # plain, gzip- or zstd-compressed .blend
        if not (head.startswith(b"BLENDER") or head[:2] == b"\x1f\x8b" or head[:4] == b"\x28\xb5\x2f\xfd"):
            raise InputError(f"{path}: not a Blender file")
        return ("blend", path)
    from ..importers import ReaderError, read

    try:
        return ("points", read(path))
    except ReaderError as exc:
        raise InputError(f"{path}: {exc.problem}") from None


def _head(path: Path) -> bytes:
    """The first 8 bytes of a regular file (b"" for a folder, a pipe, an unreadable file)."""
    import stat

    try:
        if not stat.S_ISREG(path.stat().st_mode):
            return b""
        with open(path, "rb") as f:
            return f.read(8)
    except OSError:
        return b""


def parse_color(text: str) -> tuple:
    """'#ff8000', 'ff8000' or '1,0.5,0' (sRGB, 0..1) -> linear RGBA, as Blender's colours hold."""
    from ..importers.pointset import srgb_to_linear

    t = text.strip()
    try:
        if "," in t:
            rgb = [float(v) for v in t.split(",")]
            if len(rgb) != 3 or not all(0.0 <= v <= 1.0 for v in rgb):
                raise ValueError
        else:
            h = t.lstrip("#")
            if len(h) != 6:
                raise ValueError
            rgb = [int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4)]
    except ValueError:
        raise InputError(f"--color must be #rrggbb or r,g,b with values in 0..1, got {text!r}") from None
    return (*(float(v) for v in srgb_to_linear(rgb)), 1.0)


def import_options(args) -> dict:
    """The import operator's options (core.points.Options keywords) that the flags give."""
    kw = {}
    if args.radius is not None:
        if not args.radius > 0:
            raise InputError(f"--radius must be > 0, got {args.radius}")
        kw.update(radius_mode="CONSTANT", radius=args.radius)
    if args.radius_scale is not None:
        if not args.radius_scale > 0:
            raise InputError(f"--radius-scale must be > 0, got {args.radius_scale}")
        kw["radius_scale"] = args.radius_scale
    if args.color is not None and (args.color_by or args.colormap or args.color_range):
        raise InputError(
            "--color is one colour for every point: give it without --color-by, --colormap or --color-range"
        )
    if args.color is not None:
        kw.update(color_mode="CONSTANT", color_constant=parse_color(args.color))
    if args.color_by:
        if args.color_by.lower() == "elevation":
            kw["color_mode"] = "ELEVATION"
        else:
            kw.update(color_mode="ATTRIBUTE", color_attribute=args.color_by)
    if args.colormap:
        kw["colormap"] = args.colormap
    if args.color_range:
        lo, hi = args.color_range
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            raise InputError(f"--color-range needs MIN < MAX, got {lo:g} {hi:g}")
        kw["color_range"] = (lo, hi)
    fwd, up = args.forward_axis or "Y", args.up_axis or "Z"
    if fwd[-1] == up[-1]:
        raise InputError(f"--forward-axis {fwd} and --up-axis {up}: the forward and up axes must differ")
    kw["forward_axis"], kw["up_axis"] = (a.replace("-", "NEGATIVE_") for a in (fwd, up))
    return kw


def check_view(args):
    if args.view and (args.azimuth is not None or args.elevation is not None):
        raise InputError("give either --view or --azimuth/--elevation, not both")
    if args.elevation is not None and not -90.0 <= args.elevation <= 90.0:
        raise InputError(f"--elevation must be in -90..90 degrees, got {args.elevation:g}")
    if args.azimuth is not None and not np.isfinite(args.azimuth):
        raise InputError(f"--azimuth must be a number of degrees, got {args.azimuth}")
    if args.zoom is not None and not (np.isfinite(args.zoom) and args.zoom > 0):
        raise InputError(f"--zoom must be > 0, got {args.zoom:g}")


def view_of(args, default):
    """(azimuth, elevation) in degrees: the named view, the flags, else ``default``."""
    if args.view:
        return VIEWS[args.view]
    az, el = default
    return (az if args.azimuth is None else args.azimuth, el if args.elevation is None else args.elevation)


def view_given(args) -> bool:
    return bool(args.view) or any(getattr(args, k) is not None for k in ("azimuth", "elevation", "zoom"))


# --------------------------------------------------------------------------- scene
def build_scene(source, args):
    import bpy

    from .blender import blender_scene as bs

    kind = source[0]
    if kind == "blend":
        try:
            bpy.ops.wm.open_mainfile(filepath=str(source[1]), load_ui=False)
        except RuntimeError as exc:
            raise InputError(
                f"{source[1]}: cannot be opened by Blender ({str(exc).strip().splitlines()[-1]})"
            ) from None
        scene = bpy.context.scene
    else:
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.resolution_x, scene.render.resolution_y = 960, 540
        scene.render.resolution_percentage = 100
        if kind == "demo":
            d = source[1]
            ob = bs.points_object(d.name, d.positions, d.radii, d.colors)
            extra = []
            for s in d.surfaces:
                bs.surface_object(s.name, s.positions, s.color)
                extra.append(s.positions)
            bs.set_world_color(scene, d.background)
            view = (d.azimuth, d.elevation)
            positions, radii = d.positions, d.radii
        else:  # a point file: through the importer, so time series follow the frame
            from ..importers import ReaderError
            from .blender.importer import import_points
            from .core.points import Options

            opt = Options(**import_options(args))
            try:
                ob, _ = import_points(bpy.context, args.input, opt, pointset=source[1])  # read once, in load_input
            except ReaderError as exc:
                raise InputError(f"{args.input}: {exc.problem}") from None
            bs.set_world_color(scene, (0.9, 0.9, 0.9))
            view, extra = THREE_QUARTER, []
            positions, radii = bs.world_points(ob)  # georeferenced data lie near 0; the axes applied
        scene.view_settings.view_transform = "Standard"
        if args.width or args.height:
            _set_size(scene, args)
        bs.frame_camera(scene, *bs.bounds_of(positions, radii, extra), *view_of(args, view), zoom=args.zoom or 1.0)
    scene.render.engine = "POINTAO"
    if args.passes:  # a PNG holds Combined only: the other passes are neither made nor read back
        from .blender.headless import enable_passes

        enable_passes(scene)
    if kind == "blend":
        if args.width or args.height:
            _set_size(scene, args)
        if scene.camera is None or view_given(args):  # frame everything (from a three-quarter view)
            from .blender.scene_data import collect_geometry

            pts, _, tris, _, _ = collect_geometry(bpy.context.evaluated_depsgraph_get(), scene.pointao.default_radius)
            bs.frame_camera(
                scene,
                *bs.bounds_of(pts[:, :3], pts[:, 3], [tris]),
                *view_of(args, THREE_QUARTER),
                zoom=args.zoom or 1.0,
            )
    s = scene.pointao
    if args.method:
        s.method = args.method.upper()
    if args.preset:
        s.preset = args.preset.upper()
    if args.antialias:
        s.antialias = str(args.antialias)
    if args.filter_size is not None:
        scene.render.filter_size = args.filter_size
    return scene


def _set_size(scene, args):
    r = scene.render
    w, h = args.width, args.height
    if w and not h:
        h = max(1, round(w * r.resolution_y / r.resolution_x))
    if h and not w:
        w = max(1, round(h * r.resolution_x / r.resolution_y))
    r.resolution_x, r.resolution_y, r.resolution_percentage = w, h, 100


# --------------------------------------------------------------------------- render
EGL_NOISE = b"EGL Error (0x3009): EGL_BAD_MATCH"  # Mesa's EGL as Blender's GPU starts, harmless


@contextlib.contextmanager
def without_egl_noise():
    """Hold back the EGL_BAD_MATCH lines Blender's GPU start prints on Mesa (3 per run), and pass
    every other line written to stderr on unchanged."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            held.seek(0)
            rest = [line for line in held.read().splitlines(keepends=True) if not line.startswith(EGL_NOISE)]
            if rest:
                sys.stderr.buffer.write(b"".join(rest))
                sys.stderr.flush()


def cmd_render(args) -> int:
    source = load_input(args)
    out = Path(args.output)
    if out.suffix.lower() not in (".png", ".exr"):
        raise InputError(f"{out}: --output must be a .png or .exr (multilayer, every pass) file")
    frames = parse_frames(args.frames)
    writable(out)
    if args.passes:
        writable(Path(args.passes), is_folder=True)
    if args.stats:
        writable(Path(args.stats))
    held = [source]  # render_frames lets go of it once the scene holds the points
    del source
    with without_egl_noise():
        return render_frames(args, held, out, frames)


def render_frames(args, held: list, out: Path, frames) -> int:
    """The renders of ``pointao render`` once its input and outputs are checked; ``held`` is
    [load_input's source], emptied when the scene is built: the demo's or the file's arrays
    are not kept through the render (0.7 GB for the lidar demo at 14.6 M points)."""
    import bpy

    from .. import pointao_addon as addon
    from .blender import engine

    source = held.pop()
    if source[0] == "points" and source[1].metadata.get("frames_note"):
        print(f"pointao: {args.input}: {source[1].metadata['frames_note']}")
    addon.register()
    stack = contextlib.ExitStack()
    try:
        scene = build_scene(source, args)
        del source
        cap = stack.enter_context(engine.capture(repeat=args.repeat, timing=bool(args.stats)))
        set_output_format(scene, out.suffix.lower())
        scene.render.use_file_extension = False
        for f in frames or [scene.frame_current]:
            if frames:
                scene.frame_set(f)
            scene.render.filepath = str(frame_path(out, f) if frames else out.resolve())
            cap.last = None
            try:
                bpy.ops.render.render(write_still=True)
            except RuntimeError as exc:  # "Error: Render error (No space left on device) cannot save: '...'"
                raise InputError(f"cannot write {scene.render.filepath}: {save_words(str(exc))}") from None
            if frames:
                print(f"pointao: frame {f} -> {scene.render.filepath}")
        last = cap.last
        if last is None:
            raise InputError(f"{args.input or 'demo'}: the render produced no image")
        if args.passes:
            write_passes(Path(args.passes), last.passes)
        if args.stats:
            write_stats(Path(args.stats), last, scene)
        w, h = last.frame.width, last.frame.height
        skipped = f", {last.skipped:,} skipped" if last.skipped else ""
        what = f"{len(frames)} frames, {frame_path(out, frames[0])} .. {frame_path(out, frames[-1])}" if frames else out
        print(f"pointao: {what} ({w} x {h}, {last.points:,} points{skipped}, {last.config.method.lower()})")
    finally:
        stack.close()
        addon.unregister()
    return 0


def parse_frames(text):
    """'3-7' -> [3, 4, 5, 6, 7]; '5' -> [5]; None -> None."""
    if not text:
        return None
    try:
        a, _, b = text.partition("-")
        lo, hi = int(a), int(b or a)
    except ValueError:
        raise InputError(f"--frames must be A-B or A, got {text!r}") from None
    if hi < lo:
        raise InputError(f"--frames {text}: the end comes before the start")
    if not -MAX_FRAME <= lo <= hi <= MAX_FRAME:
        raise InputError(f"--frames {text}: Blender's frames run from {-MAX_FRAME:,} to {MAX_FRAME:,}")
    if hi - lo >= MAX_FRAMES:
        raise InputError(f"--frames {text}: {hi - lo + 1:,} frames; at most {MAX_FRAMES:,} in one run")
    return list(range(lo, hi + 1))


MAX_FRAME = 1_048_574  # Blender's frame range (MAXFRAME)
MAX_FRAMES = 100_000


def frame_path(out: Path, frame: int) -> Path:
    """OUT with its run of '#' replaced by the zero-padded frame (or _NNNN added)."""
    name = out.name
    run = max((len(m) for m in re.findall(r"#+", name)), default=0)
    if run:
        name = name.replace("#" * run, f"{frame:0{run}d}", 1)
    else:
        name = f"{out.stem}_{frame:04d}{out.suffix}"
    return (out.parent / name).resolve()


def set_output_format(scene, suffix: str):
    """PNG (RGB, or RGBA with transparent film) or multilayer OpenEXR with every pass,
    through Blender's own image settings (so colour management applies as usual)."""
    st = scene.render.image_settings
    if suffix == ".exr":
        if hasattr(st, "media_type"):  # 5.0: the multilayer choice moved to media_type
            st.media_type = "MULTI_LAYER_IMAGE"
        else:
            st.file_format = "OPEN_EXR_MULTILAYER"
        st.color_depth = "32"
        from .blender.headless import enable_passes

        enable_passes(scene)
    else:
        if hasattr(st, "media_type"):
            st.media_type = "IMAGE"
        st.file_format = "PNG"
        st.color_mode = "RGBA" if scene.render.film_transparent else "RGB"


def write_passes(folder: Path, passes: dict):
    """Combined (H x W x 4), AO, Depth (H x W), Normal (H x W x 3), float32, row 0 = top."""
    from .core.images import to_uint8, write_png

    folder.mkdir(parents=True, exist_ok=True)
    for name in ("Combined", "AO", "Depth", "Normal"):
        arr = np.ascontiguousarray(passes[name][::-1], np.float32)
        if name == "AO" and arr.ndim == 3:
            arr = arr[..., 0]
        np.save(folder / f"{name}.npy", arr)
        if name == "Combined":
            preview = to_uint8(arr)
        elif name == "AO":
            preview = to_uint8(arr, srgb=False)
        elif name == "Depth":
            fg = arr < contract.PASS_BACKGROUND_DEPTH
            lo, hi = (arr[fg].min(), arr[fg].max()) if fg.any() else (0.0, 1.0)
            preview = to_uint8(np.where(fg, 1 - (arr - lo) / max(hi - lo, 1e-30), 0), srgb=False)
        else:
            preview = to_uint8(arr * 0.5 + 0.5, srgb=False)
        write_png(folder / f"{name}.png", preview)


def write_stats(path: Path, last, scene):
    frames = last.frames
    timed = frames[1:] if len(frames) > 1 else frames
    names = [n for n, _ in timed[0]["stages"]]
    stages = [
        {"name": n, "ms_median": statistics.median(f["stages"][i][1] for f in timed)} for i, n in enumerate(names)
    ]
    cfg = last.config
    stats = {
        "width": last.frame.width,
        "height": last.frame.height,
        "points": last.points,
        "skipped": last.skipped,
        "method": cfg.method.lower(),
        "preset": scene.pointao.preset.lower(),
        "levels": cfg.levels,
        "samples": cfg.samples,
        "antialias": cfg.antialias,  # sub-pixels per pixel side
        # how far (px) the pixel filter weighed sub-pixels in (the scene's Filter Size as used); None: no sub-pixels
        "filter_size": round(film_width(cfg.filter_size), 6) if cfg.antialias > 1 else None,
        # the Cycles AO distance the settings correspond to, in scene units (PointAO, GTAO)
        "ao_distance": last.frame.ao_params(cfg).ao_distance if cfg.method in ("POINTAO", "GTAO") else None,
        "strength": cfg.strength,
        "frames": len(timed),
        "frame_ms_median": statistics.median(f["ms"] for f in timed),
        "sync_ms": last.sync_ms,
        "upload_ms": next((ms for n, ms in frames[0]["stages"] if n == "upload"), 0.0),
        "stages": stages,  # summed over the tiles when there are tiles
        "tiles": last.tiles,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(stats, indent=2))


if __name__ == "__main__":
    sys.exit(main())
