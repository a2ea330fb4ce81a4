"""What accuracy costs in time: every AO method against a ray-traced reference.

    .venv/bin/python benchmarks/accuracy_vs_time.py [--width 320 --height 180] [--quick] [--tune]
        [--fast] [--medium-only --out DIR]

The full run is described here; --fast and --medium-only (what the committed pages ran: see the
command at the top of each) leave parts out: --fast renders references only at the presets' own
distances and the scene diameter, no EEVEE, Cycles at 1, 4 and 16 spp; --medium-only (for 960 x
540) also only the Medium distance, its reference at 256 spp.

Reference: Cycles' Ambient Occlusion pass (CPU, denoising off, 1024 samples per pixel at the
reference distance, 256 at the others) of the same scene, the points as true spheres through
the importer's Mesh to Points modifier. Cycles' AO pass is the cosine-weighted share of the
hemisphere free of geometry within the world's AO distance, which is what PointAO estimates
(strength 1), so the reference for a configuration is Cycles at that configuration's own
`ao_distance` (what `pointao render --stats` writes and the panel shows); the study also
renders Cycles at 0.25x, 0.5x, 2x and 4x the Medium preset's distance and at the scene
diameter, to show which distance each preset matches best.

Pixels compared: foreground pixels whose 3 x 3 neighbourhood is foreground too (no
silhouettes) and which are at least half covered in Cycles (its filtered alpha, rendered
once per scene) and in PointAO's anti-aliased render. Both sides are compared as the AO of
the surface alone: Cycles' AO pass is premultiplied by the pixel's coverage and divided by
it here; a screen-space method's AO pass has AO 1 on the background and is unmixed by its
own coverage (Combined's alpha). Every screen-space method is anti-aliased as a final render
is by default (3 x 3 sub-pixels weighed by the Film's Filter Size, 1.5 px Blackman-Harris, the
pixel filter Cycles applies to its reference too); the rows "AA off" show what that costs and
buys (one sample at each pixel's centre, no pixel filter).

Metrics: RMSE; RMSE after the best affine fit a*AO + b (what no strength or offset can fix);
correlation; low-pass and high-pass error (Gaussian, sigma 2 px, split of the error image);
the mean AO where Cycles reads < 0.5 (dark pixels), against Cycles' mean there. Time: wall
time of one render through the engine (scene sync, upload and read-back included, as Cycles'
includes its BVH), median of 3, measured in the same run as Cycles' renders.

Methods: Phong (AO = 1), Crytek SSAO and GTAO (each tuned by `--tune` across all scenes: SSAO
radius x strength x offset, GTAO strength x offset, the offset added after the method), the
PointAO presets at the defaults, EEVEE's AO pass (same distance), Cycles at 1, 4, 16, 64 spp.
Writes docs/accuracy/README.md, pareto.png, grid.png, tuning.json (--tune) and
pointao_addon/core/measured_presets.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "accuracy"
SCENES = ("cluster + sphere", "cavity on floor", "argon", "autzen (real LIDaR)", "vortex")
DISTANCE_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)
TUNING = OUT / "tuning.json"  # written by --tune: the best SSAO and GTAO parameters across all scenes


def tuned(method):
    """The parameters --tune found for SSAO or GTAO (untuned defaults before a tuning run)."""
    if TUNING.exists():
        return json.loads(TUNING.read_text())[method]["params"]
    return {"SSAO": dict(key=0.03, strength=1.0, offset=0.0), "GTAO": dict(key="MEDIUM", strength=1.0, offset=0.0)}[
        method
    ]


# ------------------------------------------------------------------ metrics (pure NumPy)
def gauss(img, sigma=2.0):
    radius = int(np.ceil(3 * sigma))
    x = np.arange(-radius, radius + 1)
    k = np.exp(-(x**2) / (2 * sigma**2))
    k /= k.sum()
    pad = np.pad(img, radius, mode="reflect")
    tmp = sum(k[i] * pad[:, i : i + img.shape[1]] for i in range(len(k)))
    return sum(k[i] * tmp[i : i + img.shape[0], :] for i in range(len(k)))


def interior(fg):
    """Foreground pixels whose 3 x 3 neighbourhood is foreground (no silhouette pixels)."""
    p = np.pad(fg, 1, constant_values=False)
    h, w = fg.shape
    out = np.ones_like(fg)
    for dy in range(3):
        for dx in range(3):
            out &= p[dy : dy + h, dx : dx + w]
    return out


def compared_pixels(frame, cycles_alpha):
    """Pixels every method is compared on: foreground pixels whose 3 x 3 neighbourhood is
    foreground too (no silhouettes, which Cycles' 1.5-pixel filter blends with the
    background) and that are at least half covered both in Cycles (its filtered alpha) and in
    PointAO's anti-aliased render, so that dividing by the coverage (``surface_ao``) is well
    conditioned where points leave holes smaller than a pixel (autzen at 320 px)."""
    from pointao.pointao_addon.core.frame import ChainConfig
    from pointao.pointao_addon.core.settings import FINAL_ANTIALIAS as AA
    from pointao.pointao_addon.gpu.chain import Renderer, render_passes

    r = Renderer()
    try:
        r.render(frame, ChainConfig(method="PHONG"))
        fg = r.read_passes(frame, ("Depth",))["Depth"] < 1e9
        alpha = render_passes(
            r, frame, ChainConfig(method="PHONG", antialias=AA, transparent=True), ("Combined",), limit=1 << 30
        )[0]["Combined"][..., 3]
    finally:
        r.free()
    return interior(fg) & (alpha >= 0.5) & (cycles_alpha >= 0.5)


def surface_ao(ao, alpha, background):
    """The AO of the surface alone in a partly covered pixel: ``ao`` mixes it with the
    background's value (Cycles' AO pass: 0, premultiplied; PointAO's: 1) in proportion to the
    pixel's coverage ``alpha``."""
    a = np.maximum(alpha, 1e-6)
    return np.where(alpha > 0, (ao - background * (1 - alpha)) / a, ao).astype(np.float32)


def metrics(ao, ref, mask):
    a, r = ao[mask].astype(np.float64), ref[mask].astype(np.float64)
    d = a - r
    design = np.column_stack([a, np.ones_like(a)])
    coef, *_ = np.linalg.lstsq(design, r, rcond=None)
    fit = design @ coef - r
    err = np.where(mask, ao - ref, 0.0)
    weight = gauss(mask.astype(np.float64))
    low = np.where(weight > 1e-6, gauss(err) / np.maximum(weight, 1e-6), 0.0)
    high = err - low
    dark = r < 0.5
    corr = float(np.corrcoef(a, r)[0, 1]) if a.std() > 1e-9 and r.std() > 1e-9 else 0.0
    return {
        "rmse": float(np.sqrt(np.mean(d**2))),
        "affine": float(np.sqrt(np.mean(fit**2))),
        "corr": corr,
        "low": float(np.sqrt(np.mean(low[mask] ** 2))),
        "high": float(np.sqrt(np.mean(high[mask] ** 2))),
        "bias": float(d.mean()),
        "dark_mean": float(a[dark].mean()) if dark.any() else float("nan"),
        "dark_ref": float(r[dark].mean()) if dark.any() else float("nan"),
    }


def with_offset(ao, strength=1.0, offset=0.0):
    """A tuned variant of a method's AO: occlusion scaled, then shifted (clamped to [0, 1])."""
    return np.clip(1 - strength * (1 - ao) + offset, 0, 1)


# ------------------------------------------------------------------ scenes
def synthetic(name, seed=5):
    """The two study scenes that are not demos: (positions, radii, colors, floor triangles,
    view azimuth, elevation)."""
    rng = np.random.default_rng(seed)
    if name == "cavity on floor":
        # a jittered packing of touching spheres with a bowl-shaped cavity open at the top
        g = np.stack(np.meshgrid(np.arange(22), np.arange(22), np.arange(10), indexing="ij"), -1).reshape(-1, 3)
        pos = (g + 0.5) * 1.0 + rng.normal(scale=0.08, size=g.shape)
        pos = pos[rng.uniform(size=len(pos)) > 0.08]
        centre = np.array([11.0, 11.0, 10.5])
        pos = pos[np.linalg.norm(pos - centre, axis=1) > 6.5]
        pos -= np.array([11.0, 11.0, 0.0])
        floor = 26.0
    else:  # cluster + sphere: a dense random ball of spheres beside one large isolated sphere
        d = rng.normal(size=(2600, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        pos = d * 6.0 * rng.uniform(size=(len(d), 1)) ** (1 / 3) + np.array([-3.0, 0.0, 6.2])
        pos = np.vstack([pos, [9.0, 0.0, 2.0]])
        floor = 22.0
    radii = np.full(len(pos), 0.5, np.float32)
    if name == "cluster + sphere":
        radii[-1] = 2.0
    colors = np.tile(np.array([0.8, 0.8, 0.8, 1.0], np.float32), (len(pos), 1))
    c = [(-floor, -floor, 0.0), (floor, -floor, 0.0), (floor, floor, 0.0), (-floor, floor, 0.0)]
    tris = np.array([c[0], c[1], c[2], c[0], c[2], c[3]], np.float64)
    return pos, radii, colors, tris, -35.0, 35.0


def build_scene(name, width, height, size=None):
    """A Blender scene with the points as the importer makes them (Mesh to Points) and the
    scene's surfaces; returns it and the scene diameter."""
    import bpy

    from pointao.pointao_addon.blender import blender_scene as bs
    from pointao.pointao_addon.blender import headless, importer
    from pointao.pointao_addon.core import demos, points

    scene = headless.empty_scene(width, height)
    if name == "autzen (real LIDaR)":
        from pointao.importers import read

        ps = read(ROOT / "tests" / "data" / "laspy" / "autzen_trim.laz")
        idx, _ = points.select(ps)
        pos, radii, colors, _attrs, bounds, _ = points.point_values(ps, idx, points.Options(), "autzen")
        ob = importer.build_object(bpy.context, "autzen", pos, radii, colors, {}, bounds)
        pos = pos - importer.world_offset(ob)  # where the object lies in the scene
        surfaces, view = [], (-35.0, 35.0)
    elif name in ("cavity on floor", "cluster + sphere"):
        pos, radii, colors, tris, az, el = synthetic(name)
        importer.build_object(bpy.context, name, pos, radii, colors, {}, (pos.min(0), pos.max(0)))
        bs.surface_object("floor", tris, (0.8, 0.8, 0.8, 1.0))
        surfaces, view = [tris], (az, el)
    else:
        d = demos.make(name, size)
        bounds = (d.positions.min(0), d.positions.max(0))
        importer.build_object(bpy.context, name, d.positions, d.radii, d.colors, {}, bounds)
        for s in d.surfaces:
            bs.surface_object(s.name, s.positions, s.color)
        pos, radii, surfaces, view = d.positions, d.radii, [s.positions for s in d.surfaces], (d.azimuth, d.elevation)
    lo, hi = bs.bounds_of(pos, radii, surfaces)
    bs.frame_camera(scene, lo, hi, *view)
    return scene


def read_pass_exr(bpy, scene, pass_name, path):
    """Render with the scene's engine, the pass wired to the compositor output, as EXR."""
    from pointao.pointao_addon.blender.compositor import compositor_tree, render_layers_node
    from pointao.pointao_addon.blender.headless import read_image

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
    return read_image(path)[..., 0], seconds


def cycles_ao(bpy, scene, spp, distance, tmp, cache=True, tag=""):
    """Cycles' AO pass; a reference render is cached by study scene, size, distance and spp."""
    key = tmp / f"ref_{(tag.split() or ['scene'])[0]}_{scene.render.resolution_x}_{distance:.6g}_{spp}.npz"
    if cache and key.exists():
        d = np.load(key)
        return d["ao"], float(d["seconds"])
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = spp
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    if scene.world is None:
        scene.world = bpy.data.worlds.new("AO study")
    scene.world.light_settings.distance = distance
    scene.view_layers[0].use_pass_ambient_occlusion = True
    ao, seconds = read_pass_exr(bpy, scene, "AO", tmp / "cycles.exr")
    if cache:
        np.savez(key, ao=ao, seconds=seconds)
    return ao, seconds


def cycles_alpha(bpy, scene, tmp, tag=""):
    """Cycles' pixel coverage (the transparent film's alpha, 256 spp, through its 1.5-pixel
    filter), cached by study scene and size: what its AO pass is premultiplied by."""
    key = tmp / f"alpha_{(tag.split() or ['scene'])[0]}_{scene.render.resolution_x}.npz"
    if key.exists():
        return np.load(key)["alpha"]
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 256
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    film = scene.render.film_transparent
    scene.render.film_transparent = True
    try:
        alpha, _ = read_pass_exr(bpy, scene, "Alpha", tmp / "cycles_alpha.exr")
    finally:
        scene.render.film_transparent = film
    np.savez(key, alpha=alpha)
    return alpha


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
def chain_ao(frame, cfg):
    """The surface AO of a ChainConfig on a FrameInput (row 0 = bottom), anti-aliased as a
    final render is, divided by the pixel's coverage (``surface_ao``)."""
    from pointao.pointao_addon.gpu.chain import Renderer, render_passes

    r = Renderer()
    try:
        p = render_passes(r, frame, dataclasses.replace(cfg, transparent=True), ("AO", "Combined"), limit=1 << 30)[0]
        return surface_ao(p["AO"], p["Combined"][..., 3], 1.0)
    finally:
        r.free()


def engine_seconds(bpy, scene, cfg, repeats=3):
    """Wall time of a whole render through the PointAO engine with these settings (sync,
    upload, the contact term, chain, read-back, as a user's first render), median of ``repeats``."""
    s = scene.pointao
    scene.render.engine = "POINTAO"
    s.method, s.levels, s.samples, s.strength = cfg.method, cfg.levels, cfg.samples, cfg.strength
    s.thickness, s.radius_scale, s.ssao_radius, s.ssao_strength = (
        cfg.thickness,
        cfg.radius_scale,
        cfg.ssao_radius,
        cfg.ssao_strength,
    )
    s.antialias = str(cfg.antialias)
    scene.render.filepath = "/tmp/pointao_study_timing.png"
    from pointao.pointao_addon.core import contact

    times = []
    for _ in range(repeats):
        contact._cache.clear()  # every timed render pays for the contact term, as a first render does
        t = time.perf_counter()
        bpy.ops.render.render(write_still=False)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def configs(presets=None):
    """(family, label, ChainConfig, post-processing) of every screen-space method studied
    (GTAO and PointAO at ``presets``, default all), anti-aliased as a final render is by
    default, plus GTAO and PointAO Medium without anti-aliasing (what it costs and buys)."""
    from pointao.pointao_addon.core.frame import ChainConfig
    from pointao.pointao_addon.core.settings import FINAL_ANTIALIAS as AA
    from pointao.pointao_addon.core.settings import PRESETS

    out = [("Phong", "Phong", ChainConfig(method="PHONG"), {})]
    ss, gt = tuned("SSAO"), tuned("GTAO")
    out.append(
        (
            "SSAO",
            "SSAO (tuned)",
            ChainConfig(method="SSAO", samples=16, ssao_radius=ss["key"], antialias=AA),
            {"strength": ss["strength"], "offset": ss["offset"]},
        )
    )
    presets = presets or tuple(PRESETS)
    gpost = {"strength": gt["strength"], "offset": gt["offset"]}
    for p in presets:
        out.append(("GTAO", f"GTAO {p.title()}", ChainConfig.from_preset(p, method="GTAO", antialias=AA), gpost))
    # (antialias=1 said explicitly: the settings table's default is the final render's FINAL_ANTIALIAS)
    out.append(("GTAO", "GTAO Medium, AA off", ChainConfig.from_preset("MEDIUM", method="GTAO", antialias=1), gpost))
    for p in presets:
        out.append(("PointAO", f"PointAO {p.title()}", ChainConfig.from_preset(p, antialias=AA), {}))
    out.append(("PointAO", "PointAO Medium, AA off", ChainConfig.from_preset("MEDIUM", antialias=1), {}))
    return out


def study(
    scenes,
    width,
    height,
    spp_list,
    eevee_samples,
    out=OUT,
    repeats=3,
    ref_spp=(1024, 256),
    sizes=None,
    factors=DISTANCE_FACTORS,
    presets=None,
):
    import bpy

    from pointao.pointao_addon.blender.scene_data import frame_from_scene
    from pointao.pointao_addon.core.frame import ChainConfig
    from pointao.pointao_addon.core.settings import PRESETS

    tmp = Path(out) / "_tmp"
    tmp.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in scenes:
        scene = build_scene(name, width, height, (sizes or {"argon": 30_000}).get(name))
        scene.render.engine = "POINTAO"
        frame = frame_from_scene(bpy.context.evaluated_depsgraph_get(), width, height)
        diameter = frame.ao_params(ChainConfig()).diameter
        dist = {p: frame.ao_params(ChainConfig.from_preset(p)).ao_distance for p in PRESETS}
        medium = dist["MEDIUM"]
        if presets == ("MEDIUM",):  # the Medium distance alone (for large images)
            ref_dist = [round(medium, 9)]
        else:
            ref_dist = sorted(
                {round(medium * f, 9) for f in factors} | {round(d, 9) for d in dist.values()} | {round(diameter, 9)}
            )
        alpha = cycles_alpha(bpy, scene, tmp, tag=name)
        refs = {
            d: surface_ao(
                cycles_ao(bpy, scene, ref_spp[0] if abs(d - medium) < 1e-9 else ref_spp[1], d, tmp, tag=name)[0],
                alpha,
                0.0,
            )
            for d in ref_dist
        }
        rows = []
        images = {}
        for family, label, cfg, post in configs(presets):
            ao = chain_ao(frame, cfg)
            if post:
                ao = with_offset(ao, **post)
            images[label] = ao
            preset = label.split()[-1].upper()
            d_own = dist.get(preset, medium)
            rows.append(dict(family=family, label=label, cfg=cfg, distance=d_own, ao=ao))
        mask = compared_pixels(frame, alpha)
        for row in rows:
            ref = refs[min(refs, key=lambda d, row=row: abs(d - row["distance"]))]
            m = mask & np.isfinite(ref)
            row.update(metrics(row["ao"], ref, m))
            row["by_distance"] = {d: metrics(row["ao"], refs[d], m)["rmse"] for d in ref_dist}
            row["ms"] = engine_seconds(bpy, scene, row["cfg"], repeats) * 1e3
        ref_med = refs[min(refs, key=lambda d: abs(d - medium))]
        cyc = {}

        timed = []  # (family, label, AO, seconds) of the other renderers
        for spp in spp_list:
            ao, s = cycles_ao(bpy, scene, spp, medium, tmp, cache=False)
            ao = surface_ao(ao, alpha, 0.0)
            cyc[spp] = ao
            timed.append(("Cycles", f"Cycles {spp} spp", ao, s))
        if eevee_samples:
            eevee_ao(bpy, scene, 1, medium, tmp)  # warm-up: EEVEE compiles its shaders on the first render
        for smp in eevee_samples:
            ao, s = eevee_ao(bpy, scene, smp, medium, tmp)
            timed.append(("EEVEE", f"EEVEE AO {smp} samples", ao, s))
        for family, label, ao, s in timed:
            rows.append(dict(family=family, label=label, ms=s * 1e3, distance=medium, **metrics(ao, ref_med, mask)))
        results[name] = dict(
            rows=rows,
            ref=ref_med,
            mask=mask,
            distances=ref_dist,
            medium=medium,
            diameter=diameter,
            points=frame.point_count,
            images=images,
            cycles16=cyc.get(16),
        )
        print(
            name, [(r["label"], round(r["rmse"], 4), round(r["corr"], 3), round(r["ms"], 1)) for r in rows], flush=True
        )
    return results


def tune(scenes, width, height, out=OUT):
    """Grid searches for SSAO and GTAO (and PointAO's strength and thickness, to check the
    defaults) across all scenes, by the mean RMSE at each scene's Medium distance."""
    import bpy

    from pointao.pointao_addon.blender.scene_data import frame_from_scene
    from pointao.pointao_addon.core.frame import ChainConfig
    from pointao.pointao_addon.core.settings import FINAL_ANTIALIAS as AA

    tmp = Path(out) / "_tmp"
    tmp.mkdir(parents=True, exist_ok=True)
    data = []
    for name in scenes:
        scene = build_scene(name, width, height, {"argon": 30_000}.get(name))
        scene.render.engine = "POINTAO"
        frame = frame_from_scene(bpy.context.evaluated_depsgraph_get(), width, height)
        medium = frame.ao_params(ChainConfig.from_preset("MEDIUM")).ao_distance
        alpha = cycles_alpha(bpy, scene, tmp, tag=name)
        ref = surface_ao(cycles_ao(bpy, scene, 1024, medium, tmp, tag=name)[0], alpha, 0.0)
        mask = compared_pixels(frame, alpha) & np.isfinite(ref)
        data.append((name, frame, ref, mask))
    report = {}

    def search(label, grid, make, posts):
        scores = {}
        for key in grid:
            aos = [chain_ao(frame, make(key, frame)) for _, frame, _, _ in data]
            for post in posts:
                errs = [
                    metrics(with_offset(ao, **post), ref, mask)["rmse"]
                    for ao, (_, _, ref, mask) in zip(aos, data, strict=True)
                ]
                scores[(key, tuple(sorted(post.items())))] = (float(np.mean(errs)), errs)
        best = min(scores, key=lambda k: scores[k][0])
        params = {"key": best[0], **dict(best[1])}
        report[label] = {
            "params": params,
            "mean_rmse": scores[best][0],
            "per_scene": dict(zip(scenes, scores[best][1], strict=True)),
            "grid": {str(k): v[0] for k, v in scores.items()},
        }
        print(label, best, scores[best], flush=True)

    offsets = [
        dict(strength=s, offset=o)
        for s in (0.25, 0.35, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
        for o in (-0.3, -0.2, -0.1, 0.0, 0.1)
    ]
    search(
        "SSAO",
        [0.005, 0.01, 0.02, 0.05, 0.1, 0.2],
        lambda r, f: ChainConfig(method="SSAO", samples=16, ssao_radius=r, antialias=AA),
        offsets,
    )
    search("GTAO", ["MEDIUM"], lambda p, f: ChainConfig.from_preset(p, method="GTAO", antialias=AA), offsets)
    search(
        "PointAO",
        [(s, t) for s in (0.75, 1.0, 1.25, 1.5) for t in (0.5, 1.0, 2.0, 4.0)],
        lambda k, f: ChainConfig.from_preset("MEDIUM", strength=k[0], thickness=k[1], antialias=AA),
        [{}],
    )
    (Path(out) / "tuning.json").write_text(json.dumps(report, indent=1) + "\n")
    return report


# ------------------------------------------------------------------ reporting
def pareto(rows):
    """Points of a family's curve that nothing faster beats in error."""
    best, out = np.inf, []
    for r in sorted(rows, key=lambda r: r["ms"]):
        if r["rmse"] < best:
            best = r["rmse"]
            out.append(r)
    return out


def write_report(results, args, out=OUT, presets_path=ROOT / "pointao_addon" / "core" / "measured_presets.json"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    colors = {
        "Phong": "k",
        "SSAO": "tab:orange",
        "GTAO": "tab:green",
        "PointAO": "tab:blue",
        "Cycles": "tab:red",
        "EEVEE": "tab:olive",
    }
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.8), dpi=110, squeeze=False)
    flags = "".join(f" --{k.replace('_', '-')}" for k in ("fast", "medium_only") if getattr(args, k, False))
    if getattr(args, "medium_only", False):
        flags += f" --scenes '{getattr(args, 'scenes', '')}' --out {Path(args.out).resolve().relative_to(ROOT)}"
    cmd = (
        f"`.venv/bin/python benchmarks/accuracy_vs_time.py --width {args.width} --height {args.height}{flags}`"
        f" ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; Mesa llvmpipe and Cycles on the CPU, 2 cores)"
    )
    from pointao.pointao_addon.core.frame import ChainConfig

    DEFAULTS = ChainConfig()  # noqa: N806 (the settings the study renders PointAO with)
    doc = __doc__.split("\n\n", 1)[1]
    head = [
        "# Accuracy against time",
        "",
        f"Command: {cmd}.",
        "",
        doc,
        "",
        f"SSAO as tuned across all scenes (radius in D, then strength and offset): {tuned('SSAO')}; GTAO: "
        f"{tuned('GTAO')} (tuning.json, `--tune`); PointAO at its defaults (strength {DEFAULTS.strength:g}, "
        f"thickness {DEFAULTS.thickness:g}), no per-scene tuning.",
        "",
    ]
    summary, body = [], []
    for ax, (name, res) in zip(axes[0], results.items(), strict=True):
        rows = res["rows"]
        for fam, col in colors.items():
            fr = [r for r in rows if r["family"] == fam]
            if fr:
                pts = pareto(fr)
                ax.plot([r["ms"] for r in pts], [r["rmse"] for r in pts], "o-", color=col, label=fam, ms=4)
        ax.set_xscale("log")
        ax.set_xlabel("ms per frame (whole render)")
        ax.set_ylabel("AO RMSE vs Cycles AO")
        ax.set_title(f"{name} ({res['points']:,} points)", fontsize=9)
        ax.legend(fontsize=6)
        med = next(r for r in rows if r["label"] == "PointAO Medium")
        best = {f: min((r for r in rows if r["family"] == f), key=lambda r: r["rmse"]) for f in ("SSAO", "GTAO")}
        c16 = next((r for r in rows if r["label"] == "Cycles 16 spp"), None)
        line = (
            f"{name}: PointAO Medium RMSE {med['rmse']:.3f}, correlation {med['corr']:.2f}, {med['ms']:.0f} ms; "
            f"best SSAO {best['SSAO']['rmse']:.3f}, best GTAO {best['GTAO']['rmse']:.3f} ({best['GTAO']['label']}); "
            f"where Cycles < 0.5: PointAO {med['dark_mean']:.2f} vs Cycles {med['dark_ref']:.2f}"
        )
        if c16:
            line += f"; Cycles 16 spp {c16['rmse']:.3f} in {c16['ms']:.0f} ms ({med['ms'] / c16['ms']:.2f} of its time)"
        summary.append(line)
        body += [
            f"## {name}",
            "",
            f"{res['points']:,} points, scene diameter {res['diameter']:.4g}, Medium AO distance "
            f"{res['medium']:.4g}; {int(res['mask'].sum()):,} pixels compared.",
            "",
            "| method | AO distance | ms | RMSE | affine-fit RMSE | correlation | low-pass | high-pass | bias | "
            "mean where Cycles < 0.5 (Cycles) |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for r in rows:
            body.append(
                f"| {r['label']} | {r['distance']:.4g} | {r['ms']:.0f} | {r['rmse']:.3f} | {r['affine']:.3f} | "
                f"{r['corr']:.2f} | {r['low']:.3f} | {r['high']:.3f} | {r['bias']:+.3f} | "
                f"{r['dark_mean']:.2f} ({r['dark_ref']:.2f}) |"
            )
        dists = res["distances"]
        body += [
            "",
            "RMSE against Cycles at other AO distances (x = the Medium distance; D = the scene diameter); "
            "bold: the distance each configuration matches best.",
            "",
            "| method | "
            + " | ".join(f"{d / res['medium']:.2f}x" if abs(d - res["diameter"]) > 1e-6 else "D" for d in dists)
            + " |",
            "|---|" + "---:|" * len(dists),
        ]
        for r in rows:
            if "by_distance" not in r or r["family"] == "Phong":
                continue
            bd = r["by_distance"]
            lo = min(bd.values())
            body.append(
                f"| {r['label']} | "
                + " | ".join(f"**{bd[d]:.3f}**" if bd[d] == lo else f"{bd[d]:.3f}" for d in dists)
                + " |"
            )
        body.append("")
    fig.tight_layout()
    fig.savefig(out / "pareto.png")
    plt.close(fig)
    names = list(results)
    panels = ("Cycles reference", "Cycles 16 spp", "SSAO (tuned)", "GTAO Medium", "PointAO Medium")
    fig, axes = plt.subplots(
        len(names), len(panels) + 1, figsize=(2.6 * (len(panels) + 1), 1.7 * len(names) + 0.4), dpi=110, squeeze=False
    )
    for i, name in enumerate(names):
        res = results[name]
        m = res["mask"]
        imgs = {"Cycles reference": res["ref"], "Cycles 16 spp": res["cycles16"], **res["images"]}
        for j, label in enumerate(panels):
            img = imgs.get(label)
            if img is not None:
                axes[i, j].imshow(np.where(m, img, 1.0), cmap="gray", vmin=0, vmax=1, origin="lower")
            axes[i, j].set_title(f"{name}: {label}" if j == 0 else label, fontsize=6)
        err = np.where(m, res["images"]["PointAO Medium"] - res["ref"], 0)
        axes[i, -1].imshow(err, cmap="RdBu_r", vmin=-0.5, vmax=0.5, origin="lower")
        axes[i, -1].set_title("PointAO Medium - reference (red: too bright)", fontsize=6)
        for a in axes[i]:
            a.set_axis_off()
    fig.tight_layout()
    fig.savefig(out / "grid.png")
    plt.close(fig)
    text = (
        head
        + ["## Summary", ""]
        + [f"- {s}" for s in summary]
        + ["", "![pareto](pareto.png)", "", "![grid](grid.png)", ""]
        + body
    )
    (out / "README.md").write_text("\n".join(text) + "\n")
    # measured cost and error per preset for the panel: medians over the scenes
    npx = args.width * args.height
    table = {}
    from pointao.pointao_addon.core.settings import PRESETS

    for p in PRESETS:
        rs = [r for res in results.values() for r in res["rows"] if r["label"] == f"PointAO {p.title()}"]
        if not rs:
            continue
        table[p] = {
            "ms_per_megapixel": statistics.median(r["ms"] for r in rs) / npx * 1e6,
            "rmse": statistics.median(r["rmse"] for r in rs),
            "scenes": names,
        }
    Path(presets_path).write_text(json.dumps(table, indent=2) + "\n")
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=180)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--quick", action="store_true", help="two scenes, no EEVEE, Cycles at 1 and 4 spp")
    ap.add_argument("--tune", action="store_true", help="grid searches for SSAO, GTAO and PointAO (tuning.json)")
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument(
        "--medium-only",
        action="store_true",
        help="GTAO and PointAO at the Medium preset and "
        "distance only, references at 256 spp, no EEVEE, Cycles at 1, 4, 16 spp (for 960 x 540); use with --out",
    )
    ap.add_argument(
        "--fast",
        action="store_true",
        help="references only at the presets' own distances and D; no EEVEE; Cycles at 1, 4, 16 spp",
    )
    args = ap.parse_args(argv)
    import pointao.pointao_addon as addon
    from pointao.pointao_addon.blender.headless import initialise_gpu

    addon.register()
    try:
        initialise_gpu()
        scenes = args.scenes.split(",")
        if args.tune:
            tune(scenes, args.width, args.height, out=args.out)
            return
        fast = args.fast or args.medium_only
        spp, eevee = ([1, 4], ()) if args.quick else ([1, 4, 16], ()) if fast else ([1, 4, 16, 64], (1, 16))
        presets = ("MEDIUM",) if args.medium_only else None
        results = study(
            scenes[:2] if args.quick else scenes,
            args.width,
            args.height,
            spp,
            eevee,
            out=args.out,
            factors=(1.0,) if args.fast else DISTANCE_FACTORS,
            presets=presets,
            ref_spp=(256, 256) if args.medium_only else (1024, 256),
        )
        own = Path(args.out).resolve() == OUT.resolve()
        table = (
            ROOT / "pointao_addon" / "core" / "measured_presets.json"
            if own
            else Path(args.out) / "measured_presets.json"
        )
        summary = write_report(results, args, out=args.out, presets_path=table)
    finally:
        addon.unregister()
    print("\n".join(summary))
    print("wrote", Path(args.out) / "README.md")


if __name__ == "__main__":
    main()
    # the bpy module can wait forever on its GPU worker threads while exiting (seen after a
    # long run): everything is written, so leave without its exit handlers
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
