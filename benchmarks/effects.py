"""What each effect costs, and what reuse saves: frame times per configuration in one run.

    .venv/bin/python benchmarks/effects.py [--frames 7]

On the vortex demo: Phong; PointAO Medium with blur on and off and at strength 0; reading
back all passes against Combined only; a parameter-only change (the G-buffer is reused)
against a full redraw; and navigation at 1280 x 720 (camera moving every frame) in the
viewport's preview mode (half size, Draft) against full quality. Medians over the timed
frames after one warm-up frame. Writes docs/benchmarks/effects.md.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from frame_cost import demo_frame, init_gpu

ROOT = Path(__file__).resolve().parent.parent


def timed(fn, frames):
    fn()  # warm-up
    out = []
    for _ in range(frames):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1e3)
    return statistics.median(out)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=7)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    args = ap.parse_args(argv)
    addon = init_gpu()
    from pointao.pointao_addon.core.frame import ChainConfig, FrameInput, look_at, preview_config
    from pointao.pointao_addon.gpu.chain import Renderer

    rows = []
    try:
        frame = demo_frame("vortex", args.width, args.height)
        r = Renderer()
        r.upload(frame)
        r.geometry_key = frame.geometry_key

        def full(cfg, passes=("Combined",)):
            def run():
                r.render(frame, cfg, timing=True, reuse=False)
                r.read_passes(frame, passes)

            return run

        medium = ChainConfig.from_preset("MEDIUM")
        configs = [
            ("Phong", ChainConfig(method="PHONG")),
            ("PointAO Medium, blur on", medium),
            ("PointAO Medium, blur off", ChainConfig.from_preset("MEDIUM", blur=False)),
            ("PointAO Medium, strength 0", ChainConfig.from_preset("MEDIUM", strength=0.0)),
        ]
        for name, cfg in configs:
            rows.append((name, timed(full(cfg), args.frames), "full frame, Combined read back"))
        rows.append(
            (
                "PointAO Medium, all four passes read back",
                timed(full(medium, ("Combined", "AO", "Depth", "Normal")), args.frames),
                "Combined, AO, Depth, Normal",
            )
        )

        strengths = iter(np.linspace(0.5, 2.0, 1000))

        def param_change():
            medium.strength = float(next(strengths))
            r.render(frame, medium, timing=True)  # G-buffer and pyramid reused

        r.render(frame, medium)
        rows.append(("parameter-only change (strength)", timed(param_change, args.frames), "AO, blur, shade re-run"))
        rows.append(
            ("unchanged redraw", timed(lambda: r.render(frame, medium, timing=True), args.frames), "nothing re-runs")
        )
        r.free()

        # navigation at 1280 x 720: the camera orbits a little every frame
        nav = demo_frame("vortex", 1280, 720)
        centre = 0.5 * (nav.box()[0] + nav.box()[1])
        eye0 = np.linalg.inv(nav.view)[:3, 3]
        angles = iter(np.linspace(0, 0.5, 1000))
        for label, half, cfg in [
            ("navigating, preview (640 x 360, Draft)", True, preview_config(medium)),
            ("navigating, full quality (1280 x 720, Medium)", False, medium),
        ]:
            rn = Renderer()
            w, h = (640, 360) if half else (1280, 720)

            def step(rn=rn, w=w, h=h, cfg=cfg):
                a = float(next(angles))
                rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
                eye = centre + rot @ (eye0 - centre)
                f = FrameInput(
                    w,
                    h,
                    look_at(eye, centre),
                    nav.proj,
                    nav.near,
                    nav.far,
                    False,
                    nav.points,
                    nav.colors,
                    nav.tri_positions,
                    nav.tri_normals,
                    nav.tri_colors,
                    geometry_key=nav.geometry_key,
                )
                rn.render(f, cfg, timing=True)

            rows.append((label, timed(step, args.frames), "camera moves every frame; target <= 100 ms"))
            rn.free()
    finally:
        addon.unregister()

    lines = [
        "# Effects and reuse",
        "",
        f"Command: `.venv/bin/python benchmarks/effects.py --frames {args.frames}` "
        f"(vortex demo, 81,554 points, {args.width} x {args.height} unless stated; Mesa llvmpipe, 2 cores; "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}).",
        "",
        "Medians of the timed frames after one warm-up frame; every stage finished on the GPU before the clock stops.",
        "",
        "| configuration | ms | note |",
        "|---|---:|---|",
    ]
    lines += [f"| {n} | {ms:.1f} | {note} |" for n, ms, note in rows]
    lines += [
        "",
        "These are the pass chain alone in the bpy module (Blender 4.5, the G-buffer drawn from an "
        "already-built frame). What a user waits for in the real viewport is more: the whole redraw in "
        "Blender 4.3.2 under Xvfb, with Blender's own share and the slower G-buffer there, is in "
        "[viewport.md](viewport.md) (`make bench-viewport`).",
    ]
    out = ROOT / "docs" / "benchmarks" / "effects.md"
    out.write_text("\n".join(lines) + "\n")
    for n, ms, _ in rows:
        print(f"{ms:8.1f} ms  {n}")
    print("wrote", out)


if __name__ == "__main__":
    main()
