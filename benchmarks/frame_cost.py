"""Frame cost of Phong, Crytek SSAO, GTAO and every PointAO preset, side by side in one run.

    .venv/bin/python benchmarks/frame_cost.py [--width 1920 --height 1080 --frames 7]

Runs the real GPU chain (Mesa llvmpipe here) on the vortex and argon demos. Every frame is
timed with the GPU finished after each stage; configurations are interleaved frame by frame
so that load on a shared machine hits them alike; medians over the timed frames after one
warm-up frame. Writes docs/benchmarks/frame_cost.md and docs/benchmarks/frame_cost.png.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "benchmarks"


def configs():
    from pointao.pointao_addon.core.frame import ChainConfig
    from pointao.pointao_addon.core.settings import PRESETS

    out = [
        ("Phong", ChainConfig(method="PHONG")),
        ("SSAO", ChainConfig(method="SSAO", samples=16)),
        ("GTAO Medium", ChainConfig.from_preset("MEDIUM", method="GTAO")),
    ]
    for name in PRESETS:
        out.append((f"PointAO {name.title()}", ChainConfig.from_preset(name, method="POINTAO")))
    return out


def demo_frame(name, width, height):
    from pointao.pointao_addon.core import demos
    from pointao.pointao_addon.core.frame import FrameInput, perspective, three_quarter_view

    d = demos.make(name)
    pts = np.column_stack([d.positions, d.radii])
    tri = np.concatenate([s.positions for s in d.surfaces]) if d.surfaces else np.zeros((0, 3))
    nor = np.concatenate([s.normals for s in d.surfaces]) if d.surfaces else np.zeros((0, 3))
    col = np.concatenate([np.tile(s.color, (len(s.positions), 1)) for s in d.surfaces]) if d.surfaces else None
    probe = FrameInput(width, height, np.eye(4), np.eye(4), 0.1, 1.0, False, pts, d.colors, tri)
    fov = 0.4
    _, view, near, far = three_quarter_view(*probe.box(), fov, width / height, d.azimuth, d.elevation)
    return FrameInput(
        width,
        height,
        view,
        perspective(fov, width / height, near, far),
        near,
        far,
        False,
        pts,
        d.colors,
        tri,
        nor,
        col if col is not None else np.zeros((0, 4)),
    )


def init_gpu():
    import pointao.pointao_addon as addon
    from pointao.pointao_addon.blender.headless import initialise_gpu

    addon.register()
    initialise_gpu()
    return addon


def measure(frame, cfgs, n_frames):
    from pointao.pointao_addon.gpu.chain import Renderer

    r = Renderer()
    t0 = time.perf_counter()
    r.upload(frame)
    upload_ms = (time.perf_counter() - t0) * 1e3
    times = {name: [] for name, _ in cfgs}
    stages = {name: {} for name, _ in cfgs}
    readback = []
    try:
        for rep in range(n_frames + 1):  # frame 0 warms up (shader compiles, allocations)
            for name, cfg in cfgs:
                st = r.render(frame, cfg, timing=True, upload=False, reuse=False)
                chain_ms = sum(ms for _, ms in st)
                if rep == 0:
                    continue
                times[name].append(chain_ms)
                for stage, ms in st:
                    stages[name].setdefault(stage, []).append(ms)
            if rep:
                t = time.perf_counter()
                r.read_passes(frame, ("Combined", "AO"))
                readback.append((time.perf_counter() - t) * 1e3)
    finally:
        r.free()
    med = {k: statistics.median(v) for k, v in times.items()}
    stage_med = {k: {s: statistics.median(v) for s, v in d.items()} for k, d in stages.items()}
    return med, stage_med, upload_ms, statistics.median(readback)


def chart(results, path, width, height):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(results)
    names = list(results[scenes[0]]["median"])
    fig, ax = plt.subplots(figsize=(9, 4.2), dpi=110)
    x = np.arange(len(names))
    w = 0.8 / len(scenes)
    for i, s in enumerate(scenes):
        vals = [results[s]["median"][n] for n in names]
        bars = ax.bar(x + (i - (len(scenes) - 1) / 2) * w, vals, w, label=f"{s} ({results[s]['points']:,} points)")
        ax.bar_label(bars, fmt="%.0f", fontsize=7, padding=1)
    ax.set_xticks(x, names, rotation=15)
    ax.set_ylabel("ms per frame (median)")
    ax.set_title(f"Frame cost at {width} x {height}, Mesa llvmpipe (software OpenGL, 2 cores)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--frames", type=int, default=7)
    ap.add_argument("--scenes", default="vortex,argon")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    addon = init_gpu()
    try:
        import gpu

        renderer_name = gpu.platform.renderer_get()
        cfgs = configs()
        results = {}
        for scene in args.scenes.split(","):
            frame = demo_frame(scene, args.width, args.height)
            med, stage_med, upload_ms, readback_ms = measure(frame, cfgs, args.frames)
            results[scene] = dict(
                median=med, stages=stage_med, upload=upload_ms, readback=readback_ms, points=frame.point_count
            )
            print(scene, {k: round(v, 1) for k, v in med.items()}, flush=True)
    finally:
        addon.unregister()

    lines = [
        "# Frame cost",
        "",
        f"Command: `.venv/bin/python benchmarks/frame_cost.py --width {args.width} --height {args.height} "
        f"--frames {args.frames}`  ",
        f"Machine: {platform.machine()}, {renderer_name}, Python {platform.python_version()}; "
        f"run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        "",
        f"Median of {args.frames} frames after one warm-up frame; configurations interleaved frame by frame. "
        "A frame is the chain from the G-buffer draw to the shaded image, with the GPU finished after "
        "every stage (a one-pixel read back), so stage times are honest. Scene upload (once per scene) and "
        "read back of Combined + AO (final renders only) are listed apart.",
        "",
    ]
    for scene, r in results.items():
        lines += [
            f"## {scene} ({r['points']:,} points)",
            "",
            "| method | ms / frame | x Phong | x SSAO | stages (ms) |",
            "|---|---:|---:|---:|---|",
        ]
        ph, ss = r["median"]["Phong"], r["median"]["SSAO"]
        for name, ms in r["median"].items():
            st = ", ".join(f"{k} {v:.1f}" for k, v in r["stages"][name].items())
            lines.append(f"| {name} | {ms:.1f} | {ms / ph:.2f} | {ms / ss:.2f} | {st} |")
        lines += ["", f"Upload {r['upload']:.1f} ms once; read back {r['readback']:.1f} ms per final frame.", ""]
    lines += [
        "## Targets",
        "",
        "| scene | PointAO Medium / Phong (target <= 2.5) | PointAO Medium / SSAO (target <= 1.3) |",
        "|---|---:|---:|",
    ]
    for scene, r in results.items():
        m = r["median"]
        lines.append(f"| {scene} | {m['PointAO Medium'] / m['Phong']:.2f} | {m['PointAO Medium'] / m['SSAO']:.2f} |")
    lines += [
        "",
        "The paper measured 3.65 and 1.45 on a GeForce GTX 480 at 1920 x 1080 (81,554 particles).",
        "",
        "![frame cost](frame_cost.png)",
        "",
    ]
    (out / "frame_cost.md").write_text("\n".join(lines))
    try:
        chart(results, out / "frame_cost.png", args.width, args.height)
    except ImportError:
        print("matplotlib is not installed: no chart (pip install matplotlib)", file=sys.stderr)
    print(f"wrote {out / 'frame_cost.md'}")


if __name__ == "__main__":
    main()
