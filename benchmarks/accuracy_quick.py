"""PointAO alone against the accuracy study's cached Cycles references, in seconds instead of
the study's minutes: for trying a change on all five scenes before running the study.

    .venv/bin/python benchmarks/accuracy_quick.py [--width 320 --height 180] [--set thickness=2]
        [--scenes 'argon,vortex'] [--png DIR] [--npz DIR]

Renders PointAO Medium at the defaults (anti-aliased as a final render is; ``--set`` replaces
ChainConfig fields) on each study scene and compares it, on the study's pixels and by its
metrics, with Cycles' AO at the Medium distance from the study's cache (docs/accuracy/_tmp at
320 x 180: 1024 spp; docs/accuracy/960/_tmp at 960 x 540: 256 spp). Run the study once to make
them, or pass ``--make-refs`` to render just these (about 4 min at 320 x 180, 12 min at 960 x
540). Also prints the correlation after both images are smoothed (Gaussian, sigma 1 and 2
px): what is left when pixel-scale noise is taken out. No timing (the study times). With
``--png``: reference | PointAO | PointAO - reference (red: too bright) per scene; with ``--npz``
the three arrays (reference, PointAO, compared pixels) per scene, to study the error further.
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


def smoothed_correlation(a, b, mask, sigma):
    w = np.maximum(study.gauss(mask.astype(np.float64), sigma), 1e-6)
    sa = study.gauss(np.where(mask, a, 0.0), sigma) / w
    sb = study.gauss(np.where(mask, b, 0.0), sigma) / w
    return float(np.corrcoef(sa[mask], sb[mask])[0, 1])


def panels(ref, ao, mask):
    """Reference, PointAO and the signed error as one RGB strip (top row first)."""
    grey = [np.repeat(np.where(mask, img, 1.0)[..., None], 3, -1) for img in (ref, ao)]
    e = np.where(mask, ao - ref, 0.0)
    err = np.stack([1 + 2 * np.minimum(e, 0), 1 - 2 * np.abs(e), 1 - 2 * np.maximum(e, 0)], -1)
    strip = np.concatenate(grey + [err], axis=1)
    return (np.clip(strip, 0, 1)[::-1] * 255).astype(np.uint8)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=180)
    ap.add_argument("--scenes", default=",".join(study.SCENES))
    ap.add_argument("--set", action="append", default=[], help="a ChainConfig field, e.g. thickness=2 (JSON value)")
    ap.add_argument("--png", default="", help="a folder for one comparison PNG per scene")
    ap.add_argument("--npz", default="", help="a folder for the reference, PointAO and mask arrays per scene")
    ap.add_argument("--make-refs", action="store_true", help="render a missing Cycles reference (minutes per scene)")
    args = ap.parse_args(argv)
    import bpy

    import pointao.pointao_addon as addon
    from pointao.pointao_addon.blender.headless import initialise_gpu
    from pointao.pointao_addon.blender.scene_data import frame_from_scene
    from pointao.pointao_addon.core.frame import ChainConfig
    from pointao.pointao_addon.core.settings import FINAL_ANTIALIAS

    changes = {k: json.loads(v) for k, v in (s.split("=", 1) for s in args.set)}
    out = study.OUT if args.width == 320 else study.OUT / str(args.width)
    tmp = out / "_tmp"
    spp = 1024 if args.width == 320 else 256
    addon.register()
    try:
        initialise_gpu()
        for name in args.scenes.split(","):
            scene = study.build_scene(name, args.width, args.height, {"argon": 30_000}.get(name))
            scene.render.engine = "POINTAO"
            frame = frame_from_scene(bpy.context.evaluated_depsgraph_get(), args.width, args.height)
            medium = frame.ao_params(ChainConfig.from_preset("MEDIUM")).ao_distance
            key = tmp / f"ref_{name.split()[0]}_{args.width}_{medium:.6g}_{spp}.npz"
            if args.make_refs and not key.exists():
                tmp.mkdir(parents=True, exist_ok=True)
                study.cycles_ao(bpy, scene, spp, medium, tmp, tag=name)
                scene.render.engine = "POINTAO"
            if not key.exists():
                print(f"{name}: no cached reference {key} (run the study at this size first)")
                continue
            alpha = study.cycles_alpha(bpy, scene, tmp, tag=name)
            ref = study.surface_ao(np.load(key)["ao"], alpha, 0.0)
            mask = study.compared_pixels(frame, alpha) & np.isfinite(ref)
            cfg = dataclasses.replace(ChainConfig.from_preset("MEDIUM", antialias=FINAL_ANTIALIAS), **changes)
            ao = study.chain_ao(frame, cfg)
            m = study.metrics(ao, ref, mask)
            s1, s2 = (smoothed_correlation(ao, ref, mask, s) for s in (1.0, 2.0))
            print(
                f"{name}: RMSE {m['rmse']:.4f}, correlation {m['corr']:.3f} (smoothed sigma 1: {s1:.3f}, 2: "
                f"{s2:.3f}), bias {m['bias']:+.4f}, where Cycles < 0.5: {m['dark_mean']:.3f} vs "
                f"{m['dark_ref']:.3f}",
                flush=True,
            )
            if args.npz:
                Path(args.npz).mkdir(parents=True, exist_ok=True)
                np.savez(Path(args.npz) / f"{name.split()[0]}_{args.width}.npz", ref=ref, ao=ao, mask=mask)
            if args.png:
                from PIL import Image

                Path(args.png).mkdir(parents=True, exist_ok=True)
                Image.fromarray(panels(ref, ao, mask)).save(Path(args.png) / f"{name.split()[0]}_{args.width}.png")
    finally:
        addon.unregister()


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # the bpy module can hang in its exit handlers (as in the study)
