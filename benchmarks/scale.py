"""G-buffer and whole-frame cost against point count and resolution, beside a bare sprite baseline.

    .venv/bin/python benchmarks/scale.py [--sizes 100000,1000000,3500000] [--res 480,1080] [--reps 3]

For the argon demo (demos.make("argon", n)) and n random spheres in a cube (the argon demo's
density and radius, uniform positions), at each size and resolution (16:9), on the real GPU
chain (Mesa llvmpipe here), every repetition runs side by side, in this order:
- the G-buffer stage alone (Renderer.render of a Phong frame with ``timing=True``: its
  "gbuffer" stage, the GPU finished);
- the same with the point sprites off (``Renderer.use_sprites = False``): one instanced quad
  per point (with the culling and the fragment shader of now; ``--no-quads`` leaves it out);
- with ``--before REV``, the G-buffer of git revision REV (its chain.py and shaders);
- a whole PointAO Medium frame (every stage from the G-buffer to the shaded image, the GPU
  finished after each; read back not included);
- the viewport while it moves: the same view at half the width and height with the Draft
  preset and the point budget (core.frame.preview_config, PREVIEW_POINT_BUDGET points), on a
  renderer of its own as the engine keeps one for it (every stage, the GPU finished);
- a bare point-sprite baseline of this script's own (shaders/bench_sprite_*.glsl): one POINTS
  vertex per sphere with position, radius and colour as vertex attributes, gl_PointSize the
  diameter at the centre's depth, the sphere shaded from gl_PointCoord, depth written, into a
  target of the G-buffer's formats. It is approximate (no exact silhouette, depth or normal):
  a floor for what one vertex per point costs, not a renderer.
Medians over ``--reps`` repetitions after one warm-up (shader compiles, upload, the contact
coefficients). Writes docs/benchmarks/scale.md, scale.png and out/scale.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "benchmarks"
RESOLUTIONS = {480: (854, 480), 720: (1280, 720), 1080: (1920, 1080), 2160: (3840, 2160)}
# --sizes paper: the paper's data sizes (issue 15): 3,529,344 argon atoms, 14,614,901 LIDaR points
PAPER_SIZES = {"argon": 3_529_344, "lidar": 14_614_901, "cube": 3_500_000}


def rss_mb(field: str = "VmRSS") -> float:
    """This process's resident memory (VmRSS) or its peak since the last reset_peak (VmHWM), MB."""
    for line in open("/proc/self/status"):
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


def reset_peak() -> None:
    """Start VmHWM again from the present resident set (Linux: clear_refs 5)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def cpu_s() -> float:
    """CPU seconds of this process so far, user + system, every thread (llvmpipe's included)."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def cube_points(n: int, seed: int = 3):
    """n spheres of radius 0.5 uniformly in a cube at the argon demo's number density (0.8)."""
    rng = np.random.default_rng(seed)
    side = (n / 0.8) ** (1 / 3)
    pos = rng.uniform(-side / 2, side / 2, size=(n, 3))
    cols = np.tile(np.array([0.42, 0.58, 0.85, 1.0], np.float32), (n, 1))
    return pos, np.full(n, 0.5), cols, (-45.0, 30.0)


def scene_points(name: str, n: int):
    if name == "cube":
        return cube_points(n)
    from pointao.pointao_addon.core import demos

    d = demos.make(name, n)
    return d.positions, d.radii, d.colors, (d.azimuth, d.elevation)


def make_frame(pts, width, height, view_angles):
    from pointao.pointao_addon.core.frame import FrameInput, perspective, three_quarter_view

    fov = 0.4
    lo, hi = pts[:, :3].min(0) - pts[:, 3].max(), pts[:, :3].max(0) + pts[:, 3].max()
    _, view, near, far = three_quarter_view(lo, hi, fov, width / height, *view_angles)
    return FrameInput(width, height, view, perspective(fov, width / height, near, far), near, far, False, pts)


class SpriteBaseline:
    """The bare sprite G-buffer (see the module docstring)."""

    def __init__(self, renderer, frame):
        from gpu_extras.batch import batch_for_shader

        from pointao.pointao_addon.gpu import shader_lib

        self.shader = shader_lib.build(
            "bench_sprite",
            "bench_sprite_vert.glsl",
            "bench_sprite_frag.glsl",
            vertex_in=(("VEC4", "pos_r"), ("VEC4", "col")),
            flat=(("FLOAT", "v_center_z"), ("FLOAT", "v_radius"), ("VEC4", "v_color")),
            outputs=(("VEC4", "out_color"), ("VEC4", "out_geo"), ("VEC2", "out_thick")),
            depth_write=True,
        )
        pos_r = np.column_stack([frame.points[:, :3] - frame.origin(), frame.points[:, 3]]).astype(np.float32)
        self.batch = batch_for_shader(self.shader, "POINTS", {"pos_r": pos_r, "col": frame.colors})
        self.renderer = renderer

    def draw(self):
        import gpu

        from pointao.pointao_addon.gpu.passes import GBUFFER

        r = self.renderer
        t = r.target("sprite", r.full_size, GBUFFER, depth=True)  # the G-buffer's attachments
        t0 = time.perf_counter()
        with t.fb.bind():
            gpu.state.viewport_set(0, 0, *r.full_size)
            t.fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
            gpu.state.depth_test_set("LESS_EQUAL")
            gpu.state.depth_mask_set(True)
            gpu.state.program_point_size_set(True)
            self.shader.bind()
            r.bind_blocks(self.shader)
            self.batch.draw(self.shader)
            gpu.state.program_point_size_set(False)
            gpu.state.depth_test_set("NONE")
            gpu.state.depth_mask_set(False)
        t.finish()
        return (time.perf_counter() - t0) * 1e3


class Before:
    """The G-buffer of an earlier revision, in this process: its pointao_addon/gpu/chain.py and
    shaders/ read from git (``git show REV:...``), the rest of the package as it is now, so its
    stage runs beside this one's on the same data and load."""

    def __init__(self, rev: str):
        import subprocess
        import types

        from pointao.pointao_addon.gpu import shader_lib

        def show(path):
            return subprocess.run(
                ["git", "-C", str(ROOT), "show", f"{rev}:{path}"], check=True, capture_output=True, text=True
            ).stdout

        self.rev = rev
        self.sources = {}
        self._show = show
        self._lib = shader_lib
        mod = types.ModuleType("pointao.pointao_addon.gpu._chain_before")
        mod.__package__ = "pointao.pointao_addon.gpu"
        try:
            source = show("pointao_addon/gpu/chain.py")
        except subprocess.CalledProcessError:
            raise SystemExit(
                f"--before {rev}: that revision predates pointao_addon/gpu/ (the layers); compare against a later one"
            ) from None
        # names an earlier chain.py read from core/reference.py that now live in core/contract.py
        from pointao.pointao_addon.core import contract
        from pointao.pointao_addon.core import reference as ref

        for name in ("MAX_LEVELS", "MAX_SAMPLES"):
            if not hasattr(ref, name):
                setattr(ref, name, getattr(contract, name))
        exec(compile(source, f"{rev}:pointao_addon/gpu/chain.py", "exec"), mod.__dict__)
        self.module = mod

    def glsl(self, name):
        if name not in self.sources:
            self.sources[name] = self._show(f"shaders/{name}")
        return self.sources[name]

    def run(self, fn):
        """Call fn with the earlier revision's shaders in place (they are compiled lazily)."""
        now = self._lib.glsl
        self._lib.glsl = self.glsl
        try:
            return fn()
        finally:
            self._lib.glsl = now


def measure(frame, reps: int, quads: bool = True, before: Before | None = None) -> dict:
    from pointao.pointao_addon.core.frame import ChainConfig, preview_config
    from pointao.pointao_addon.gpu.chain import Renderer, frame_like

    phong = ChainConfig(method="PHONG")
    medium = ChainConfig.from_preset("MEDIUM", method="POINTAO")
    moving = frame_like(frame, max(1, frame.width // 2), max(1, frame.height // 2), frame.proj)
    r, nav = Renderer(), Renderer()
    old = before.run(before.module.Renderer) if before else None
    keys = ("gbuffer", "frame", "frame_cpu", "frame_gbuffer", "sprite", "quads", "before", "nav", "nav_cpu")
    runs = {k: [] for k in keys}
    stages: dict[str, list] = {}
    mem = {"before": rss_mb()}  # the points and the frame's arrays, in this process
    reset_peak()
    try:
        t0 = time.perf_counter()
        r.upload(frame)
        upload_ms = (time.perf_counter() - t0) * 1e3
        mem["upload"] = rss_mb() - mem["before"]
        if old is not None:
            before.run(lambda: old.upload(frame))
        nav.upload(moving)
        base = None
        for rep in range(reps + 1):  # repetition 0 warms up
            one = {"gbuffer": dict(r.render(frame, phong, timing=True, upload=False, reuse=False))["gbuffer"]}
            chunks = f"{r.chunks_drawn} / {r.chunks_total}"
            if quads:  # the instanced quads alone (use_sprites off)
                r.use_sprites = False
                one["quads"] = dict(r.render(frame, phong, timing=True, upload=False, reuse=False))["gbuffer"]
                r.use_sprites = True
            if old is not None:
                st = before.run(lambda: old.render(frame, phong, timing=True, upload=False, reuse=False))
                one["before"] = dict(st)["gbuffer"]
            c0, m0 = cpu_s(), rss_mb()
            reset_peak()
            # as a final render: each target freed once no later stage reads it (release)
            full = r.render(frame, medium, timing=True, upload=False, reuse=False, release=1)
            one["frame_cpu"] = (cpu_s() - c0) * 1e3
            if rep == 0:  # what the frame adds at its peak: the stages' targets (the grid, shaders)
                mem["frame"] = rss_mb("VmHWM") - m0
            one["frame"] = sum(ms for _, ms in full)
            one["frame_gbuffer"] = dict(full)["gbuffer"]
            c0 = cpu_s()
            one["nav"] = sum(
                ms for _, ms in nav.render(moving, preview_config(medium), timing=True, upload=False, reuse=False)
            )
            one["nav_cpu"] = (cpu_s() - c0) * 1e3
            nav_points = nav.points_drawn
            if base is None:
                base = SpriteBaseline(r, frame)
            one["sprite"] = base.draw()
            if rep == 0:
                continue
            for k, v in one.items():
                runs[k].append(v)
            for name, ms in full:
                stages.setdefault(name, []).append(ms)
    finally:
        r.free()
        nav.free()
        if old is not None:
            before.run(old.free)
    out = {k: statistics.median(v) if v else float("nan") for k, v in runs.items()}
    out["ratio"] = statistics.median(g / s for g, s in zip(runs["gbuffer"], runs["sprite"], strict=True))
    if runs["before"]:
        out["speedup"] = statistics.median(b / g for b, g in zip(runs["before"], runs["gbuffer"], strict=True))
    out["stages"] = {k: statistics.median(v) for k, v in stages.items()}
    out["upload"] = upload_ms
    out["mem"] = mem
    out["chunks"] = chunks
    out["nav_points"] = nav_points
    out["nav_size"] = (moving.width, moving.height)
    return out


def chart(results, path):
    """Log-log: per resolution, the stages against points; last, the frame against pixels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res_list = sorted({r["res"] for r in results})
    res_list = [res for res in res_list if len({r["points"] for r in results if r["res"] == res}) > 1]
    by_pixels = {}  # (scene, points) -> rows at several resolutions
    for r in results:
        by_pixels.setdefault((r["scene"], r["points"]), []).append(r)
    by_pixels = {k: v for k, v in by_pixels.items() if len(v) > 2}
    panels = len(res_list) + bool(by_pixels)
    fig, axes = plt.subplots(1, panels, figsize=(5.2 * panels, 4.4), dpi=110, squeeze=False)
    styles = {
        "frame": ("PointAO Medium frame", "-", "C0"),
        "gbuffer": ("G-buffer", "--", "C1"),
        "before": ("G-buffer before", "-.", "C3"),
        "sprite": ("sprite baseline", ":", "C2"),
        "nav": ("navigating (budget)", (0, (1, 3)), "C4"),
    }
    markers = {"argon": "o", "lidar": "^", "cube": "s"}
    for ax, res in zip(axes[0], res_list, strict=False):
        for scene, marker in markers.items():
            rows = sorted((r for r in results if r["res"] == res and r["scene"] == scene), key=lambda r: r["points"])
            if not rows:
                continue
            n = [r["points"] for r in rows]
            for key, (label, ls, color) in styles.items():
                if not measured(rows, key):
                    continue
                ax.plot(
                    n, [r.get(key) for r in rows], linestyle=ls, color=color, marker=marker, label=f"{scene}: {label}"
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("points")
        ax.set_ylabel("ms (median)")
        ax.set_title(f"{res}p, Mesa llvmpipe (2 cores)")
        ax.grid(True, which="both", alpha=0.3)
    if res_list:
        axes[0][0].legend(fontsize=6)
    if by_pixels:
        ax = axes[0][-1]
        for (scene, n), rows in sorted(by_pixels.items()):
            rows = sorted(rows, key=lambda r: r["size"][0] * r["size"][1])
            px = [r["size"][0] * r["size"][1] for r in rows]
            ax.plot(px, [r["frame"] for r in rows], "-", marker=markers.get(scene, "x"), label=f"{scene} {n:,}: frame")
            ax.plot(
                px, [r["gbuffer"] for r in rows], "--", marker=markers.get(scene, "x"), label=f"{scene} {n:,}: G-buffer"
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("pixels (480p to 4K)")
        ax.set_ylabel("ms (median)")
        ax.set_title("against resolution")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path)


def per_point(ms, n):
    return f"{ms * 1e3 / n:.2f}" if ms == ms else "-"


def measured(results, key) -> bool:
    return any(r.get(key, float("nan")) == r.get(key, float("nan")) for r in results)


def table(results) -> list[str]:
    """The report's table; the columns of what was measured (--before, the quads)."""
    cols = [
        ("scene", lambda r: r["scene"]),
        ("points", lambda r: f"{r['points']:,}"),
        ("image", lambda r: f"{r['size'][0]} x {r['size'][1]}"),
        ("G-buffer ms", lambda r: f"{r['gbuffer']:.0f}"),
        ("us/point", lambda r: per_point(r["gbuffer"], r["points"])),
        ("chunks drawn", lambda r: r.get("chunks", "-")),
    ]
    if measured(results, "before"):
        cols += [
            ("before ms", lambda r: f"{r['before']:.0f}"),
            ("before us/point", lambda r: per_point(r["before"], r["points"])),
            ("speed-up", lambda r: f"{r.get('speedup', float('nan')):.2f}"),
        ]
    if measured(results, "quads"):
        cols += [("quads only us/point", lambda r: per_point(r["quads"], r["points"]))]
    cols += [
        ("baseline ms", lambda r: f"{r['sprite']:.0f}"),
        ("baseline us/point", lambda r: per_point(r["sprite"], r["points"])),
        ("G-buffer / baseline", lambda r: f"{r['ratio']:.2f}"),
        ("PointAO Medium frame ms", lambda r: f"{r['frame']:.0f}"),
        ("its CPU ms", lambda r: f"{r.get('frame_cpu', float('nan')):.0f}"),
        ("its G-buffer ms", lambda r: f"{r['frame_gbuffer']:.0f}"),
        ("navigating ms", lambda r: f"{r.get('nav', float('nan')):.0f}"),
        ("its CPU ms", lambda r: f"{r.get('nav_cpu', float('nan')):.0f}"),
        ("navigating image", lambda r: " x ".join(map(str, r.get("nav_size", ("-",))))),
        ("its points", lambda r: f"{r.get('nav_points', 0):,}"),
        ("upload s", lambda r: f"{r.get('upload', float('nan')) / 1e3:.1f}"),
        ("RSS MB", lambda r: f"{r.get('mem', {}).get('before', float('nan')):.0f}"),
        ("+ upload MB", lambda r: f"{r.get('mem', {}).get('upload', float('nan')):.0f}"),
        ("+ frame MB", lambda r: f"{r.get('mem', {}).get('frame', float('nan')):.0f}"),
        ("load", lambda r: f"{r['load'][0]:.1f}" if "load" in r else "-"),
    ]
    right = {"scene", "image", "navigating image"}
    return [
        "| " + " | ".join(name for name, _ in cols) + " |",
        "|" + "|".join("---" if name in right else "---:" for name, _ in cols) + "|",
        *("| " + " | ".join(str(f(r)) for _, f in cols) + " |" for r in results),
    ]


def write_report(results, args, renderer_name, measured_at, out: Path):
    commands = "  \n".join(f"`{c}`" for c in getattr(args, "commands", None) or [command_line(args)])
    has_before, has_quads = measured(results, "before"), measured(results, "quads")
    lines = [
        "# G-buffer and frame cost against point count and resolution",
        "",
        f"Commands: {commands}  ",
        f"Machine: {platform.machine()}, {renderer_name}, Python {platform.python_version()}; "
        f"run {measured_at} (2 cores shared with other work: noisy).",
        "",
        "Medians of the repetitions (each command's --reps) after one warm-up. In each repetition the G-buffer "
        "alone (a Phong "
        "frame's gbuffer stage: point sprites, quads only where a sprite cannot be drawn, chunks out of view "
        "or hidden skipped; *chunks drawn* of all)"
        + (", the same with instanced quads only (`Renderer.use_sprites = False`)" if has_quads else "")
        + (", the G-buffer of an earlier revision (`--before`: its chain.py and shaders)" if has_before else "")
        + ", a whole PointAO Medium frame and the bare sprite baseline run one after the other, so load on the "
        "machine hits them alike. *G-buffer / baseline*"
        + (" and *speed-up* (before / now) are medians" if has_before else " is the median")
        + " of the per-repetition ratios. us/point = time / points. The frame excludes the upload (once per "
        "scene) and the read back, and frees each target once no later stage reads it, as a final render "
        "does; its G-buffer carries the contact term (up to 2,000,000 points); *its CPU ms* is the process's "
        "CPU time over the frame (user + system, llvmpipe's threads included: up to 2x the wall time on 2 "
        "cores). The baseline is a "
        "floor for one vertex per point, not a renderer (approximate depth and normal; see "
        "benchmarks/scale.py). *Navigating* is the viewport while the view moves: half the width and height, "
        "Draft, the point budget (about the points shown drawn, radii grown where thinned), every stage, on a "
        "renderer of its own. Memory (this process's resident set, which holds llvmpipe's buffers): *RSS* "
        "before the row (Blender, the points in float64 and the other rows' leftovers), *+ upload* what the "
        "upload adds, *+ frame* the PointAO frame's peak over the RSS before it (its targets; first "
        "repetition); the whole `pointao render` process is measured in scale_notes (issue 15's 4 GB).",
        "",
        *table(results),
        "",
        "![scale](scale.png)",
        "",
    ]
    notes = ROOT / "benchmarks" / "scale_notes.md"
    if notes.exists():
        lines += [notes.read_text(encoding="utf-8")]
    (out / "scale.md").write_text("\n".join(lines))


def command_line(args) -> str:
    before = f" --before {args.before}" if args.before else ""
    quads = " --no-quads" if args.no_quads else ""
    return (
        f".venv/bin/python benchmarks/scale.py --scenes {args.scenes} --sizes {args.sizes} --res {args.res} "
        f"--reps {args.reps}{quads}{before}"
    )


def sizes_of(scene: str, sizes: str) -> list[int]:
    """--sizes for a scene: numbers, or 'paper' for the paper's size of it (PAPER_SIZES)."""
    return [PAPER_SIZES[scene] if s == "paper" else int(float(s)) for s in sizes.split(",")]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10000,100000,1000000,paper", help="point counts; 'paper': PAPER_SIZES")
    ap.add_argument("--res", default="480,1080", help=f"comma-separated heights, of {sorted(RESOLUTIONS)}")
    ap.add_argument("--scenes", default="argon,lidar")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--json", default=str(ROOT / "out" / "scale.json"))
    ap.add_argument("--no-quads", action="store_true", help="leave out the instanced-quads-only G-buffer")
    ap.add_argument(
        "--before", metavar="REV", help="also time the G-buffer of git revision REV (its chain.py and shaders)"
    )
    ap.add_argument(
        "--from-json",
        metavar="PATHS",
        help="no measuring: the report and plot from saved --json files (comma-separated: their rows in turn)",
    )
    ap.add_argument("--no-report", action="store_true", help="print and save the --json only (no scale.md / .png)")
    args = ap.parse_args(argv)
    import pointao.pointao_addon as addon
    from pointao.pointao_addon.blender.headless import initialise_gpu

    if args.from_json:
        saved = [json.loads(Path(p).read_text()) for p in args.from_json.split(",")]
        args.commands = [c for one in saved for c in one.get("commands", [])]
        results = [r for one in saved for r in one["results"]]
        write_outputs(results, args, saved[0]["renderer"], ", ".join(one["when"] for one in saved))
        return
    addon.register()
    results = []
    started = when()
    try:
        initialise_gpu()
        import gpu

        renderer_name = gpu.platform.renderer_get()
        before = Before(args.before) if args.before else None
        for scene in args.scenes.split(","):
            for n in sizes_of(scene, args.sizes):
                pos, radii, cols, angles = scene_points(scene, n)
                pts = np.column_stack([pos, radii])
                del pos, radii
                for res in (int(s) for s in args.res.split(",")):
                    w, h = RESOLUTIONS[res]
                    frame = make_frame(pts, w, h, angles)
                    frame.colors = np.ascontiguousarray(cols, np.float32)
                    m = measure(frame, args.reps, quads=not args.no_quads, before=before)
                    del frame
                    m.update(scene=scene, points=len(pts), res=res, size=(w, h), load=os.getloadavg())
                    results.append(m)
                    print(
                        json.dumps(
                            {k: (round(v, 2) if isinstance(v, float) else v) for k, v in m.items() if k != "stages"}
                        ),
                        flush=True,
                    )
                del pts, cols
    finally:
        addon.unregister()
    saved = {"renderer": renderer_name, "when": f"{started} - {when()}", "commands": [command_line(args)]}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({**saved, "results": results}, indent=1))
    if not args.no_report:
        args.commands = saved["commands"]
        write_outputs(results, args, renderer_name, saved["when"])


def when():
    return time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())


def write_outputs(results, args, renderer_name, measured):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scenes = list(dict.fromkeys(r["scene"] for r in results))  # rows by scene, points, image
    results = sorted(results, key=lambda r: (scenes.index(r["scene"]), r["points"], r["size"][0]))
    write_report(results, args, renderer_name, measured, out)
    try:
        chart(results, out / "scale.png")
    except ImportError:
        print("matplotlib is not installed: no chart (pip install -r requirements-bench.txt)", file=sys.stderr)
    print(f"wrote {out / 'scale.md'}")


if __name__ == "__main__":
    main()
