"""README figures: Phong / SSAO / GTAO / PointAO side by side for each built-in demo, at the
defaults of a final render (anti-aliased).

    .venv/bin/python benchmarks/figures.py [--width 640 --height 360]

Renders through the real engine chain (the same code as `pointao render`) and writes
docs/images/<demo>_methods.png (needs matplotlib for the labels: requirements-bench.txt).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from frame_cost import demo_frame, init_gpu

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--demos", default="argon,vortex,lidar")
    args = ap.parse_args(argv)
    out = ROOT / "docs" / "images"
    out.mkdir(parents=True, exist_ok=True)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    addon = init_gpu()  # imports bpy, which provides the gpu module
    from pointao.pointao_addon.core import demos
    from pointao.pointao_addon.core.frame import ChainConfig
    from pointao.pointao_addon.core.images import linear_to_srgb
    from pointao.pointao_addon.core.settings import FINAL_ANTIALIAS
    from pointao.pointao_addon.gpu.chain import Renderer, render_passes

    try:
        for name in args.demos.split(","):
            frame = demo_frame(name, args.width, args.height)
            bg = demos.make(name, 1).background
            panels = []
            for label, cfg in [
                ("Phong", ChainConfig(method="PHONG")),
                ("SSAO", ChainConfig(method="SSAO")),
                ("GTAO (Medium)", ChainConfig.from_preset("MEDIUM", method="GTAO")),
                ("PointAO (Medium)", ChainConfig.from_preset("MEDIUM")),
            ]:
                cfg.background = bg
                cfg.antialias = FINAL_ANTIALIAS  # a final render's default
                r = Renderer()
                try:
                    p = render_passes(r, frame, cfg, ("Combined", "AO"), limit=1 << 30)[0]
                finally:
                    r.free()
                panels.append((label, linear_to_srgb(p["Combined"][::-1, :, :3]), p["AO"][::-1]))
            fig, axes = plt.subplots(2, 4, figsize=(4 * args.width / 100, 2 * args.height / 100 + 0.5), dpi=100)
            for col, (label, rgb, ao) in enumerate(panels):
                axes[0, col].imshow(rgb)
                axes[0, col].set_title(label, fontsize=11)
                axes[1, col].imshow(ao, cmap="gray", vmin=0, vmax=1)
                axes[1, col].set_title(f"{label}: AO pass", fontsize=9)
            for a in axes.ravel():
                a.set_axis_off()
            fig.suptitle(f"{name}: {frame.point_count:,} points", fontsize=12)
            fig.tight_layout()
            fig.savefig(out / f"{name}_methods.png")
            plt.close(fig)
            print("wrote", out / f"{name}_methods.png", np.round([p[2].mean() for p in panels], 3))
    finally:
        addon.unregister()


if __name__ == "__main__":
    main()
