"""What accuracy costs in time: every AO method against a ray-traced reference.

    .venv/bin/python benchmarks/accuracy_vs_time.py [--width 320 --height 180] [--quick]

Reference: Cycles' Ambient Occlusion pass (CPU, denoising off, many samples) of the same
scene, the points as true spheres through the importer's Mesh to Points modifier, with the
world's AO distance set to the reach of PointAO's Medium preset at the front of the scene,
R = radius_scale * D/100 * (L^2 + L r0) with L = 3, r0 = 1.5, D the scene diameter. Cycles' AO
pass is the cosine-weighted share of the hemisphere free of geometry within R, which is what
PointAO estimates from the depth buffer (strength 1 is that normalisation), so it is a fair
target for every screen-space method; each method gets its best parameters by a small MSE
search on the first scene and keeps them on the others.

Methods: Phong (AO = 1), Crytek SSAO at a few radii, PointAO presets and an L x S sweep,
EEVEE's AO pass at 1, 4 and 16 samples (same distance; its first render, which compiles the
shaders, is not timed), and Cycles AO at 1, 4, 16, 64 samples per pixel. Metrics on foreground pixels: RMSE, MAE and
SSIM of the AO buffer; time per frame (median of 5 warm frames; Cycles: wall time of a render).
Writes docs/accuracy/README.md, pareto.png, grid.png and pointao_addon/measured_presets.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "accuracy"
REACH_LEVELS, REACH_R0 = 3, 1.5


# ------------------------------------------------------------------ metrics (pure NumPy)
def _gauss(img, sigma=1.5, radius=3):
    x = np.arange(-radius, radius + 1)
    k = np.exp(-(x**2) / (2 * sigma**2))
    k /= k.sum()
    pad = np.pad(img, radius, mode="reflect")
    tmp = sum(k[i] * pad[:, i : i + img.shape[1]] for i in range(len(k)))
    return sum(k[i] * tmp[i : i + img.shape[0], :] for i in range(len(k)))


def ssim_map(a, b, data_range=1.0):
    """Structural similarity (Wang et al. 2004), Gaussian window sigma 1.5."""
    c1, c2 = (0.01 * data_range) ** 2, (0.03 * data_range) ** 2
    mu_a, mu_b = _gauss(a), _gauss(b)
    va = _gauss(a * a) - mu_a**2
    vb = _gauss(b * b) - mu_b**2
    cov = _gauss(a * b) - mu_a * mu_b
    return ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a**2 + mu_b**2 + c1) * (va + vb + c2))


def metrics(ao, ref, fg):
    d = (ao - ref)[fg]
    return {"rmse": float(np.sqrt(np.mean(d**2))), "mae": float(np.mean(np.abs(d))),
            "ssim": float(np.mean(ssim_map(np.where(fg, ao, 1.0), np.where(fg, ref, 1.0))[fg]))}  # fmt: skip


# ------------------------------------------------------------------ scenes
def build_scene(name, width, height, size=None):
    """A Blender scene with the points as the importer makes them (Mesh to Points) and the
    demo's surfaces; returns the scene diameter."""
    import bpy

    from pointao.pointao_addon import blender_scene as bs
    from pointao.pointao_addon import demos, headless, importer

    scene = headless.empty_scene(width, height)
    if name == "autzen (real LIDaR)":
        from pointao.importers import read

        ps = read(ROOT / "tests" / "data" / "laspy" / "autzen_trim.laz")
        idx, _ = importer.select(ps)
        pos, radii, colors, attrs, bounds, _ = importer.point_values(ps, idx, importer.Options(), "autzen")
        importer.build_object(bpy.context, "autzen", pos, radii, colors, {}, bounds)
        surfaces, view = [], (-35.0, 35.0)
    else:
        d = demos.make(name, size)
        bounds = (d.positions.min(0), d.positions.max(0))
        importer.build_object(bpy.context, name, d.positions, d.radii, d.colors, {}, bounds)
        for s in d.surfaces:
            bs.surface_object(s.name, s.positions, s.color)
        pos, radii, surfaces, view = d.positions, d.radii, [s.positions for s in d.surfaces], (d.azimuth, d.elevation)
    lo, hi = bs.bounds_of(pos, radii, surfaces)
    bs.frame_camera(scene, lo, hi, *view)
    return scene, float(np.linalg.norm(hi - lo))


def read_pass_exr(bpy, scene, pass_name, path):
    """Render with the scene's engine, the pass wired to the compositor output, as EXR."""
    from pointao.pointao_addon.compositor import compositor_tree, render_layers_node

    tree = compositor_tree(scene)
    rl = render_layers_node(scene)
    out = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if out is None:
        out = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None) or tree.nodes.new(
            "NodeGroupOutput"
        )
        if not tree.interface.items_tree:
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    # Blender 5.0 names Cycles' and EEVEE's AO socket "Ambient Occlusion" (4.x: "AO")
    names = [pass_name] + (["Ambient Occlusion"] if pass_name == "AO" else [])
    socket = next(rl.outputs[n] for n in names if n in rl.outputs and rl.outputs[n].enabled)
    tree.links.new(socket, out.inputs[0])
    st = scene.render.image_settings
    st.file_format, st.color_depth, st.exr_codec = "OPEN_EXR", "32", "NONE"
    scene.render.filepath, scene.render.use_file_extension = str(path), False
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    seconds = time.perf_counter() - t
    from pointao.pointao_addon.headless import read_image

    return read_image(path)[..., 0], seconds


def cycles_ao(bpy, scene, spp, distance, tmp):
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = spp
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    if scene.world is None:
        scene.world = bpy.data.worlds.new("AO study")
    scene.world.light_settings.distance = distance
    scene.view_layers[0].use_pass_ambient_occlusion = True
    return read_pass_exr(bpy, scene, "AO", tmp / f"cycles_{spp}.exr")


def eevee_ao(bpy, scene, samples, distance, tmp):
    """EEVEE's AO pass (what a Blender user would pick), same AO distance; the engine name is
    chosen by what this Blender offers (BLENDER_EEVEE_NEXT in 4.2-4.5, BLENDER_EEVEE in 5.0)."""
    names = [e.identifier for e in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items]
    scene.render.engine = next(n for n in ("BLENDER_EEVEE_NEXT", "BLENDER_EEVEE") if n in names)
    scene.eevee.gtao_distance = distance
    scene.eevee.taa_render_samples = samples
    scene.view_layers[0].use_pass_ambient_occlusion = True
    return read_pass_exr(bpy, scene, "AO", tmp / f"eevee_{samples}.exr")


# ------------------------------------------------------------------ the study
def run_methods(frame, methods, frames=5):
    """AO and median chain time (ms) of each (label, ChainConfig) on a FrameInput."""
    from pointao.pointao_addon.chain import Renderer

    out = {}
    r = Renderer()
    try:
        r.upload(frame)
        r.geometry_key = frame.geometry_key
        for label, cfg in methods:
            times = []
            for i in range(frames + 1):
                t = time.perf_counter()
                r.render(frame, cfg, timing=True, reuse=False)
                ao = r.read_passes(frame, ("AO",))["AO"]
                if i:
                    times.append((time.perf_counter() - t) * 1e3)
            out[label] = (ao.copy(), statistics.median(times) if times else float("nan"))  # row 0 = bottom
    finally:
        r.free()
    return out


def study(scenes, width, height, ref_spp, spp_list, tune, sizes, frames=5, out=OUT, eevee_samples=()):
    import bpy

    from pointao.pointao_addon.frame import PRESETS, ChainConfig
    from pointao.pointao_addon.scene_data import frame_from_scene

    tmp = Path(out) / "_tmp"
    tmp.mkdir(parents=True, exist_ok=True)
    results = {}
    best = {"pointao": None, "ssao": None}
    for si, name in enumerate(scenes):
        scene, diameter = build_scene(name, width, height, sizes.get(name))
        reach = diameter / 2 * 2 / 100 * (REACH_LEVELS**2 + REACH_LEVELS * REACH_R0)  # D/100 (L^2 + L r0)
        ref, ref_s = cycles_ao(bpy, scene, ref_spp, reach, tmp)
        scene.render.engine = "POINTAO"
        dg = bpy.context.evaluated_depsgraph_get()
        frame = frame_from_scene(dg, width, height)
        fg_probe = run_depth(frame)
        fg = fg_probe & np.isfinite(ref)
        rows = []
        if si == 0 and tune:  # small MSE search on the first scene
            cands = [(f"s{s}_r{r}", ChainConfig(method="POINTAO", strength=s, radius_scale=r))
                     for s in (0.75, 1.0, 1.5, 2.0, 3.0, 4.0) for r in (0.5, 1.0, 1.5, 2.0)]  # fmt: skip
            res = run_methods(frame, cands, frames=0)
            best["pointao"] = min(cands, key=lambda c: metrics(res[c[0]][0], ref, fg)["rmse"])[1]
            cands = [(f"s{s}_r{r}", ChainConfig(method="SSAO", ssao_strength=s, ssao_radius=r, samples=16))
                     for s in (0.5, 1.0, 1.5, 2.0) for r in (0.02, 0.05, 0.1, 0.135)]  # fmt: skip
            res = run_methods(frame, cands, frames=0)
            best["ssao"] = min(cands, key=lambda c: metrics(res[c[0]][0], ref, fg)["rmse"])[1]
        pa = best["pointao"] or ChainConfig(method="POINTAO", strength=1.0)
        ss = best["ssao"] or ChainConfig(method="SSAO", samples=16)
        methods = [("Phong", "Phong", ChainConfig(method="PHONG"))]
        for r in (0.5, 1.0, 2.0):
            c = ChainConfig(**ss.__dict__)
            c.ssao_radius = ss.ssao_radius * r
            methods.append(("SSAO", f"SSAO radius x{r}", c))
        for p, (lv, sm) in PRESETS.items():
            c = ChainConfig(**pa.__dict__)
            c.levels, c.samples = lv, sm
            methods.append(("PointAO presets", f"PointAO {p.title()}", c))
        for lv in (1, 2, 3, 4, 5):
            for sm in (4, 8, 16, 32):
                c = ChainConfig(**pa.__dict__)
                c.levels, c.samples = lv, sm
                methods.append(("PointAO L x S", f"PointAO L{lv} S{sm}", c))
        res = run_methods(frame, [(label, cfg) for _, label, cfg in methods], frames=frames)
        for family, label, _ in methods:
            ao, ms = res[label]
            rows.append(dict(family=family, label=label, ms=ms, **metrics(ao, ref, fg)))
        cyc = {}
        for spp in spp_list:
            ao, s = cycles_ao(bpy, scene, spp, reach, tmp)
            cyc[spp] = ao
            rows.append(dict(family="Cycles", label=f"Cycles {spp} spp", ms=s * 1e3, **metrics(ao, ref, fg)))
        if eevee_samples:
            eevee_ao(bpy, scene, 1, reach, tmp)  # warm-up: EEVEE compiles its shaders on the first render
        for smp in eevee_samples:
            ao, s = eevee_ao(bpy, scene, smp, reach, tmp)
            rows.append(dict(family="EEVEE", label=f"EEVEE AO {smp} samples", ms=s * 1e3, **metrics(ao, ref, fg)))
        results[name] = dict(rows=rows, ref=ref, fg=fg, reach=reach, diameter=diameter, ref_seconds=ref_s,
                             points=frame.point_count, images={k: res[k][0] for k in ("Phong", "SSAO radius x1.0",
                             "PointAO Medium")}, cycles16=cyc.get(16))  # fmt: skip
        print(name, [(r["label"], round(r["rmse"], 4), round(r["ms"], 1)) for r in rows if "L" not in r["label"][8:9]],
              flush=True)  # fmt: skip
    return results, best


def run_depth(frame):
    from pointao.pointao_addon.chain import Renderer
    from pointao.pointao_addon.frame import ChainConfig

    r = Renderer()
    try:
        r.render(frame, ChainConfig(method="PHONG"))
        depth = r.read_passes(frame, ("Depth",))["Depth"]
    finally:
        r.free()
    return depth < 1e9  # row 0 = bottom, as Blender's images


# ------------------------------------------------------------------ reporting
def pareto(rows):
    """Points of a family's curve that nothing faster beats in error."""
    best, out = np.inf, []
    for r in sorted(rows, key=lambda r: r["ms"]):
        if r["rmse"] < best:
            best = r["rmse"]
            out.append(r)
    return out


def write_report(results, best, args, out=OUT, presets_path=ROOT / "pointao_addon" / "measured_presets.json"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    OUT_ = Path(out)
    OUT_.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.8), dpi=110, squeeze=False)
    colors = {"Phong": "k", "SSAO": "tab:orange", "PointAO presets": "tab:blue", "PointAO L x S": "tab:cyan",
              "Cycles": "tab:red", "EEVEE": "tab:green"}  # fmt: skip
    summary = []
    lines = ["# Accuracy against time", "", f"Command: `.venv/bin/python benchmarks/accuracy_vs_time.py "
             f"--width {args.width} --height {args.height}` ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
             "Mesa llvmpipe and Cycles on the CPU, 2 cores).", "", __doc__.split("\n\n", 1)[1].split("\n\nMethods")[0],
             "", f"Tuned on the first scene by RMSE: PointAO strength {best['pointao'].strength}, radius scale "
             f"{best['pointao'].radius_scale}; SSAO radius {best['ssao'].ssao_radius} D, strength "
             f"{best['ssao'].ssao_strength}.", ""]  # fmt: skip
    for ax, (name, res) in zip(axes[0], results.items(), strict=True):
        rows = res["rows"]
        for fam, col in colors.items():
            fr = [r for r in rows if r["family"] == fam]
            if not fr:
                continue
            pts = pareto(fr) if fam != "PointAO L x S" else fr
            ax.plot([r["ms"] for r in pts], [r["rmse"] for r in pts], "o-" if fam != "PointAO L x S" else "o",
                    color=col, label=fam, ms=3 if fam == "PointAO L x S" else 4, alpha=0.5 if fam == "PointAO L x S" else 1)  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlabel("ms per frame")
        ax.set_ylabel("AO RMSE vs Cycles reference")
        ax.set_title(f"{name} ({res['points']:,} points)", fontsize=9)
        ax.legend(fontsize=6)
        lines += [f"## {name}", "", f"{res['points']:,} points; AO distance {res['reach']:.4g} "
                  f"(scene diameter {res['diameter']:.4g}); reference {args.ref_spp} spp took {res['ref_seconds']:.1f} s.",
                  "", "| method | ms | RMSE | MAE | SSIM |", "|---|---:|---:|---:|---:|"]  # fmt: skip
        for r in rows:
            if r["family"] == "PointAO L x S" and r["label"] not in (
                "PointAO L3 S16",
                "PointAO L5 S32",
                "PointAO L1 S8",
            ):
                continue
            lines.append(f"| {r['label']} | {r['ms']:.1f} | {r['rmse']:.4f} | {r['mae']:.4f} | {r['ssim']:.3f} |")
        med = next(r for r in rows if r["label"] == "PointAO Medium")
        c16 = next((r for r in rows if r["label"] == "Cycles 16 spp"), None)
        ss = [r for r in rows if r["family"] == "SSAO"]
        ss_best = min(ss, key=lambda r: r["rmse"])

        def below(family, rows=rows):
            rivals = [r for r in rows if r["family"] == family]
            return bool(rivals) and all(
                min((p["rmse"] for p in rows if p["family"].startswith("PointAO") and p["ms"] <= s["ms"] * 1.05),
                    default=np.inf) <= s["rmse"] for s in rivals)  # fmt: skip

        txt = (f"{name}: PointAO Medium RMSE {med['rmse']:.4f} in {med['ms']:.0f} ms; best SSAO {ss_best['rmse']:.4f}; "
               f"PointAO at or below SSAO at equal time: {'yes' if below('SSAO') else 'no'}")  # fmt: skip
        ee = [r for r in rows if r["family"] == "EEVEE"]
        if ee:
            eb = min(ee, key=lambda r: r["rmse"])
            txt += (f"; best EEVEE AO {eb['rmse']:.4f} in {eb['ms']:.0f} ms, PointAO at or below EEVEE at equal "
                    f"time: {'yes' if below('EEVEE') else 'no'}")  # fmt: skip
        if c16:
            txt += (f"; Cycles 16 spp RMSE {c16['rmse']:.4f} in {c16['ms']:.0f} ms (PointAO Medium takes "
                    f"{med['ms'] / c16['ms']:.3f} of its time)")  # fmt: skip
        summary.append(txt)
        lines.append("")
    fig.tight_layout()
    fig.savefig(OUT_ / "pareto.png")
    plt.close(fig)
    # image grid: reference, methods, error of PointAO Medium
    names = list(results)
    fig, axes = plt.subplots(len(names), 6, figsize=(15, 1.9 * len(names) + 0.4), dpi=100, squeeze=False)
    for i, name in enumerate(names):
        res = results[name]
        fg = res["fg"]
        panels = [("Cycles reference", res["ref"]), ("Cycles 16 spp", res["cycles16"]), ("Phong", res["images"]["Phong"]),
                  ("SSAO", res["images"]["SSAO radius x1.0"]), ("PointAO Medium", res["images"]["PointAO Medium"])]  # fmt: skip
        for j, (label, img) in enumerate(panels):
            if img is None:
                axes[i, j].set_axis_off()
                continue
            axes[i, j].imshow(np.where(fg, img, 1.0), cmap="gray", vmin=0, vmax=1, origin="lower")
            axes[i, j].set_title(f"{name}: {label}" if j == 0 else label, fontsize=7)
        err = np.where(fg, np.abs(res["images"]["PointAO Medium"] - res["ref"]), 0)
        axes[i, 5].imshow(err, cmap="magma", vmin=0, vmax=0.5, origin="lower")
        axes[i, 5].set_title("|PointAO Medium - reference|", fontsize=7)
        for a in axes[i]:
            a.set_axis_off()
    fig.tight_layout()
    fig.savefig(OUT_ / "grid.png")
    plt.close(fig)
    head = (
        ["", "## Summary", ""]
        + [f"- {s}" for s in summary]
        + ["", "![pareto](pareto.png)", "", "![grid](grid.png)", ""]
    )
    (OUT_ / "README.md").write_text("\n".join(lines[:9] + head + lines[9:]))
    # measured cost and error class per preset, for the panel (first scene)
    first = results[names[0]]
    npx = args.width * args.height
    table = {}
    for r in first["rows"]:
        if r["family"] == "PointAO presets":
            key = r["label"].split()[-1].upper()
            table[key] = {"ms_per_megapixel": r["ms"] / npx * 1e6, "rmse": r["rmse"],
                          "points": first["points"], "scene": names[0]}  # fmt: skip
    Path(presets_path).write_text(json.dumps(table, indent=2))
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=180)
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--scenes", default="argon,vortex,lidar,autzen (real LIDaR)")
    ap.add_argument("--quick", action="store_true", help="tiny run: two scenes, 64 spp reference")
    args = ap.parse_args(argv)
    import pointao.pointao_addon as addon
    from pointao.pointao_addon.headless import initialise_gpu

    addon.register()
    try:
        initialise_gpu()
        scenes = args.scenes.split(",")
        sizes = {"argon": 30_000, "lidar": 300_000}
        spp = [1, 4, 16, 64]
        if args.quick:
            scenes, args.ref_spp, spp = scenes[:2], 64, [1, 4]
        results, best = study(scenes, args.width, args.height, args.ref_spp, spp, True, sizes,
                              eevee_samples=() if args.quick else (1, 4, 16))  # fmt: skip
        summary = write_report(results, best, args)
    finally:
        addon.unregister()
    print("\n".join(summary))
    print("wrote", OUT / "README.md")


if __name__ == "__main__":
    main()
