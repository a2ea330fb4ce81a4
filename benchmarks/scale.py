"""G-buffer and whole-frame cost against point count and resolution, beside a bare sprite baseline.

    .venv/bin/python benchmarks/scale.py [--sizes 100000,1000000,3500000] [--res 480,1080] [--reps 3]

For the argon demo (demos.make("argon", n)) and n random spheres in a cube (the argon demo's
density and radius, uniform positions), at each size and resolution (16:9), on the real GPU
chain (Mesa llvmpipe here), every repetition runs side by side, in this order:
- the G-buffer stage alone (Renderer.render of a Phong frame with ``timing=True``: its
  "gbuffer" stage, the GPU finished);
- the same with the point sprites off (``Renderer.use_sprites = False``): one instanced quad
  per point, the G-buffer as it was before the sprites (``--no-quads`` leaves it out);
- a whole PointAO Medium frame (every stage from the G-buffer to the shaded image, the GPU
  finished after each; read back not included);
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
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "benchmarks"
RESOLUTIONS = {480: (854, 480), 720: (1280, 720), 1080: (1920, 1080), 2160: (3840, 2160)}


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
    from pointao.pointao_addon import demos

    d = demos.make(name, n)
    return d.positions, d.radii, d.colors, (d.azimuth, d.elevation)


def make_frame(pts, width, height, view_angles):
    from pointao.pointao_addon.frame import FrameInput, perspective, three_quarter_view

    fov = 0.4
    lo, hi = pts[:, :3].min(0) - pts[:, 3].max(), pts[:, :3].max(0) + pts[:, 3].max()
    _, view, near, far = three_quarter_view(lo, hi, fov, width / height, *view_angles)
    return FrameInput(width, height, view, perspective(fov, width / height, near, far), near, far, False, pts)


class SpriteBaseline:
    """The bare sprite G-buffer (see the module docstring)."""

    def __init__(self, renderer, frame):
        from gpu_extras.batch import batch_for_shader

        from pointao.pointao_addon import shader_lib

        self.shader = shader_lib.build(
            "bench_sprite", "bench_sprite_vert.glsl", "bench_sprite_frag.glsl",
            vertex_in=(("VEC4", "pos_r"), ("VEC4", "col")),
            flat=(("FLOAT", "v_center_z"), ("FLOAT", "v_radius"), ("VEC4", "v_color")),
            outputs=(("VEC4", "out_color"), ("VEC4", "out_geo"), ("VEC2", "out_thick")),
            depth_write=True,
        )  # fmt: skip
        pos_r = np.column_stack([frame.points[:, :3] - frame.origin(), frame.points[:, 3]]).astype(np.float32)
        self.batch = batch_for_shader(self.shader, "POINTS", {"pos_r": pos_r, "col": frame.colors})
        self.renderer = renderer

    def draw(self):
        import gpu

        r = self.renderer
        t = r.target("sprite", r.full_size, ("RGBA16F", "RGBA32F", "RG32F"), depth=True)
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


def measure(frame, reps: int, quads: bool = True) -> dict:
    from pointao.pointao_addon.chain import Renderer
    from pointao.pointao_addon.frame import ChainConfig

    phong = ChainConfig(method="PHONG")
    medium = ChainConfig.from_preset("MEDIUM", method="POINTAO")
    r = Renderer()
    runs = {"gbuffer": [], "frame": [], "frame_gbuffer": [], "sprite": [], "quads": []}
    stages: dict[str, list] = {}
    try:
        t0 = time.perf_counter()
        r.upload(frame)
        upload_ms = (time.perf_counter() - t0) * 1e3
        base = None
        for rep in range(reps + 1):  # repetition 0 warms up
            st = dict(r.render(frame, phong, timing=True, upload=False, reuse=False))
            if quads:  # the instanced quads alone, as before the sprites
                r.use_sprites = False
                quad_ms = dict(r.render(frame, phong, timing=True, upload=False, reuse=False))["gbuffer"]
                r.use_sprites = True
            full = r.render(frame, medium, timing=True, upload=False, reuse=False)
            if base is None:
                base = SpriteBaseline(r, frame)
            sprite = base.draw()
            if rep == 0:
                continue
            runs["gbuffer"].append(st["gbuffer"])
            runs["frame"].append(sum(ms for _, ms in full))
            runs["frame_gbuffer"].append(dict(full)["gbuffer"])
            runs["sprite"].append(sprite)
            if quads:
                runs["quads"].append(quad_ms)
            for name, ms in full:
                stages.setdefault(name, []).append(ms)
    finally:
        r.free()
    out = {k: statistics.median(v) if v else float("nan") for k, v in runs.items()}
    out["ratio"] = statistics.median(g / s for g, s in zip(runs["gbuffer"], runs["sprite"], strict=True))
    out["stages"] = {k: statistics.median(v) for k, v in stages.items()}
    out["upload"] = upload_ms
    return out


def chart(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res_list = sorted({r["res"] for r in results})
    fig, axes = plt.subplots(1, len(res_list), figsize=(5.2 * len(res_list), 4.2), dpi=110, squeeze=False)
    styles = {"frame": ("PointAO Medium frame", "-"), "gbuffer": ("G-buffer", "--"), "sprite": ("sprite baseline", ":")}
    for ax, res in zip(axes[0], res_list, strict=True):
        for scene, marker in (("argon", "o"), ("cube", "s")):
            rows = sorted((r for r in results if r["res"] == res and r["scene"] == scene), key=lambda r: r["points"])
            if not rows:
                continue
            n = [r["points"] for r in rows]
            for key, (label, ls) in styles.items():
                ax.plot(n, [r[key] for r in rows], ls, marker=marker, label=f"{scene}: {label}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("points")
        ax.set_ylabel("ms (median)")
        ax.set_title(f"{res}p, Mesa llvmpipe (2 cores)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)


def write_report(results, args, renderer_name, out: Path):
    lines = [
        "# G-buffer and frame cost against point count",
        "",
        f"Command: `.venv/bin/python benchmarks/scale.py --sizes {args.sizes} --res {args.res} --reps {args.reps}`  ",
        f"Machine: {platform.machine()}, {renderer_name}, Python {platform.python_version()}; "
        f"run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} (2 cores shared with other work: noisy).",
        "",
        f"Median of {args.reps} repetitions after one warm-up; in each repetition the G-buffer alone (a Phong "
        "frame's gbuffer stage), a whole PointAO Medium frame and the bare sprite baseline run one after "
        "the other, so load on the machine hits them alike; *x sprite* is the median of the per-repetition "
        "ratios. us/point = G-buffer time / points. The frame excludes the upload (once per scene) and the "
        "read back. See the docstring of benchmarks/scale.py for what the baseline is.",
        "",
        "| scene | points | image | G-buffer ms | us/point | quads only ms | quads us/point | sprite baseline ms "
        "| baseline us/point | G-buffer / baseline | PointAO Medium frame ms | its G-buffer ms |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        w, h = r["size"]
        lines.append(
            f"| {r['scene']} | {r['points']:,} | {w} x {h} | {r['gbuffer']:.0f} | {r['gbuffer'] * 1e3 / r['points']:.2f} "
            f"| {r['quads']:.0f} | {r['quads'] * 1e3 / r['points']:.2f} "
            f"| {r['sprite']:.0f} | {r['sprite'] * 1e3 / r['points']:.2f} | {r['ratio']:.2f} | {r['frame']:.0f} "
            f"| {r['frame_gbuffer']:.0f} |"
        )
    lines += ["", "![scale](scale.png)", ""]
    (out / "scale.md").write_text("\n".join(lines))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="100000,1000000,3500000")
    ap.add_argument("--res", default="480,1080", help=f"comma-separated heights, of {sorted(RESOLUTIONS)}")
    ap.add_argument("--scenes", default="argon,cube")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--json", default=str(ROOT / "out" / "scale.json"))
    ap.add_argument("--no-quads", action="store_true", help="leave out the instanced-quads-only G-buffer")
    ap.add_argument("--no-report", action="store_true", help="print only (no scale.md / scale.png)")
    args = ap.parse_args(argv)
    import pointao.pointao_addon as addon
    from pointao.pointao_addon.headless import initialise_gpu

    addon.register()
    results = []
    try:
        initialise_gpu()
        import gpu

        renderer_name = gpu.platform.renderer_get()
        for scene in args.scenes.split(","):
            for n in (int(float(s)) for s in args.sizes.split(",")):
                pos, radii, cols, angles = scene_points(scene, n)
                pts = np.column_stack([pos, radii])
                for res in (int(s) for s in args.res.split(",")):
                    w, h = RESOLUTIONS[res]
                    frame = make_frame(pts, w, h, angles)
                    frame.colors = np.ascontiguousarray(cols, np.float32)
                    m = measure(frame, args.reps, quads=not args.no_quads)
                    m.update(scene=scene, points=frame.point_count, res=res, size=(w, h))
                    results.append(m)
                    print(json.dumps({k: (round(v, 2) if isinstance(v, float) else v) for k, v in m.items()
                                      if k != "stages"}), flush=True)  # fmt: skip
    finally:
        addon.unregister()
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=1))
    if args.no_report:
        return
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_report(results, args, renderer_name, out)
    try:
        chart(results, out / "scale.png")
    except ImportError:
        print("matplotlib is not installed: no chart (pip install -r requirements-bench.txt)", file=sys.stderr)
    print(f"wrote {out / 'scale.md'}")


if __name__ == "__main__":
    main()
