"""What PointAO's occupancy grid (core/occupancy.py) costs: the grid's build per point set
(NumPy + upload) and the far-shell stages per frame with and without it, on the accuracy
study's scenes, as a final render draws them (anti-aliased at the default 3 x 3).

    .venv/bin/python benchmarks/occupancy_cost.py [--width 960 --height 540] [--repeat 3]
        [--scenes 'argon,vortex'] [--set thickness=6]

Prints per scene: points, grid size, build ms, and the median ms of the AO stages
(pointao_outer and pointao) and of the whole frame, grid off and on.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import accuracy_vs_time as study  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--height", type=int, default=540)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenes", default=",".join(study.SCENES))
    ap.add_argument("--set", action="append", default=[], help="a ChainConfig field, e.g. thickness=6 (JSON value)")
    args = ap.parse_args(argv)
    import bpy

    import pointao.pointao_addon as addon
    from pointao.pointao_addon.blender.headless import initialise_gpu
    from pointao.pointao_addon.blender.scene_data import frame_from_scene
    from pointao.pointao_addon.core.frame import ChainConfig
    from pointao.pointao_addon.core.settings import FINAL_ANTIALIAS
    from pointao.pointao_addon.gpu.chain import Renderer, render_passes

    changes = {k: json.loads(v) for k, v in (s.split("=", 1) for s in args.set)}
    addon.register()
    try:
        initialise_gpu()
        for name in args.scenes.split(","):
            scene = study.build_scene(name, args.width, args.height, {"argon": 30_000}.get(name))
            scene.render.engine = "POINTAO"
            frame = frame_from_scene(bpy.context.evaluated_depsgraph_get(), args.width, args.height)
            row = {}
            for occ in (False, True):
                cfg = dataclasses.replace(
                    ChainConfig.from_preset("MEDIUM", antialias=FINAL_ANTIALIAS), occupancy=occ, **changes
                )
                r = Renderer()
                try:
                    ao_ms, total_ms = [], []
                    for _ in range(args.repeat + 1):  # the first: upload, shaders, contact term, grid
                        _, stages = render_passes(r, frame, cfg, ("Combined", "AO"), 16384, timing=True)
                        ao_ms.append(sum(ms for s, ms in stages if s.startswith("pointao")))
                        total_ms.append(sum(ms for s, ms in stages if s != "upload"))
                    row[occ] = (float(np.median(ao_ms[1:])), float(np.median(total_ms[1:])))
                    if occ:
                        lay = r.grid.layout
                        build = r.grid.build_ms
                finally:
                    r.free()
            print(
                f"{name}: {frame.point_count} points, grid {lay.dims} (h {lay.h:.4g}), build {build:.0f} ms; "
                f"AO stages {row[False][0]:.0f} -> {row[True][0]:.0f} ms, frame {row[False][1]:.0f} -> "
                f"{row[True][1]:.0f} ms",
                flush=True,
            )
    finally:
        addon.unregister()


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers (as in the study)
