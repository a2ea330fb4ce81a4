"""Viewport redraw times in the real Blender program (Debian 13's 4.3.2 under Xvfb, llvmpipe).

    make bench-viewport          # = tools/test_blender.sh --bench [--runs N]

tools/test_blender.sh runs this file with the tree's python3 (the driver). For each scene
(the vortex demo, 81,554 tracers and the seed plane; laspy's autzen_trim.laz LIDaR tile,
110,000 points, imported through the operator, or the LIDaR demo at that size when the file
is missing; ``--scenes lidar_paper``: the LIDaR demo at the paper's 14,614,901 points) it
saves a .blend with a background Blender, then opens it in a window whose 3D viewport fills it
at 1280 x 720 and, in one session, for PointAO Rendered and Blender's own Solid shading (order
alternating between runs):
- rotates the view 2 degrees per step (48 steps), then zooms 2 % per step (32 steps), one step
  per event-loop turn, so the time between two calls of a POST_PIXEL draw handler is the
  redraw time;
- after the last step, the time until the end of the first full-quality view_draw (Rendered).
Writes docs/benchmarks/viewport.md (medians over the runs) and out/viewport.json.
Inside Blender the same file runs as ``blender ... --python viewport.py -- build|gui ...``.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUN = Path(os.environ.get("POINTAO_RUN", HERE.parent))
OUT = RUN / "out"
SIZE = (1280, 720)
ROTATE_STEPS, ZOOM_STEPS = 48, 32
TARGET_MS, TARGET_REFINE_S = 100.0, 0.5
PAUSES_S, PAUSE_MOVES = (0.1, 0.2, 0.3), 6  # pauses in a drag (Rendered): does a refine delay the next move?


# points of the demos: lidar (when the LAZ is missing) at autzen_trim's size, lidar_paper at the
# paper's 14,614,901 points (issue 15: navigating at 1280 x 720 within 150 ms per redraw)
DEMO_SIZES = {"lidar": 110_000, "lidar_paper": 14_614_901}
TARGET_PAPER_MS = 150.0


# ---------------------------------------------------------------- inside Blender: scenes
def build(name: str, blend: str, laz: str | None):
    import importlib

    import bpy
    import numpy as np
    from mathutils import Vector

    ext = "bl_ext.user_default.pointao.pointao_addon"
    demos = importlib.import_module(f"{ext}.core.demos")
    bs = importlib.import_module(f"{ext}.blender.blender_scene")
    importer = importlib.import_module(f"{ext}.blender.importer")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "POINTAO"
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    if name == "lidar" and laz and Path(laz).exists():
        assert bpy.ops.import_scene.pointao_points(filepath=laz) == {"FINISHED"}
        ob = bpy.context.view_layer.objects.active
        corners = np.array([ob.matrix_world @ Vector(c) for c in ob.bound_box])
        lo, hi, az, el = corners.min(0), corners.max(0), -35.0, 32.0
        source = Path(laz).name
    else:
        d = demos.make(name.removesuffix("_paper"), DEMO_SIZES.get(name))
        ob = bs.points_object(name, d.positions, d.radii, d.colors)
        ng, _ = importer.mesh_to_points_group()  # so Solid mode draws the same spheres
        ob.modifiers.new("PointAO Points", "NODES").node_group = ng
        for s in d.surfaces:
            bs.surface_object(s.name, s.positions, s.color)
        lo, hi = bs.bounds_of(d.positions, d.radii)
        az, el = d.azimuth, d.elevation
        bs.set_world_color(scene, d.background)
        source = f"demos.{name}()"
    bs.frame_camera(scene, lo, hi, azimuth=az, elevation=el)
    points = sum(len(o.data.vertices) for o in scene.objects if o.type == "MESH" and not o.data.polygons)
    scene["bench_info"] = json.dumps({"points": points, "source": source})
    bpy.ops.wm.save_as_mainfile(filepath=blend)


# ---------------------------------------------------------------- inside Blender: the window
def gui(result_path: str, order: str, stage_timing: bool = False, overrides: str = ""):
    import bpy

    sys.path.insert(0, str(HERE.parent / "tests_blender"))
    import gui_probe
    from mathutils import Vector

    result = {"modes": {}}

    def look_through_camera(scene, rv3d):
        """A free (non-camera) view from the camera, orbiting the centre of the scene's box."""
        cam = scene.camera.matrix_world
        corners = [ob.matrix_world @ Vector(c) for ob in scene.objects if ob.type == "MESH" for c in ob.bound_box]
        centre = sum(corners, Vector()) / len(corners)
        rot = cam.to_quaternion()
        dist = (centre - cam.translation).length
        rv3d.view_perspective = "PERSP"
        rv3d.view_rotation = rot
        rv3d.view_distance = dist
        rv3d.view_location = cam.translation + rot @ Vector((0.0, 0.0, -dist))

    def steps():
        yield 2.0
        window, area, region, space = gui_probe.view3d()
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.ops.screen.screen_full_area(use_hide_panels=True)
        yield 1.0
        window, area, region, space = gui_probe.view3d()
        scene = bpy.context.scene
        scene.render.engine = "POINTAO"
        space.overlay.show_overlays = False
        space.clip_end = max(space.clip_end, scene.camera.data.clip_end * 2)
        rv3d = space.region_3d
        result["region"] = [region.width, region.height]
        result["info"] = json.loads(scene.get("bench_info", "{}"))
        import gpu

        result["gpu"] = f"{gpu.platform.renderer_get()}, {gpu.platform.version_get()}"
        result["blender"] = bpy.app.version_string
        probe = gui_probe.Probe()
        probe.stage_timing = stage_timing
        # experiments: module globals of the installed extension, "engine.REFINE_DELAY=0.1;chain.OCCLUSION=0"
        modules = {"engine": probe.engine_mod, "chain": probe.chain_mod}
        for item in filter(None, overrides.split(";")):
            name, value = item.split("=")
            mod, attr = name.split(".")
            old = getattr(modules[mod], attr)
            setattr(modules[mod], attr, type(old)(float(value)))
        result["overrides"] = overrides
        result["refine_delay"] = probe.engine_mod.REFINE_DELAY
        for mode in order.split(","):
            look_through_camera(scene, rv3d)
            empty = mode == "EMPTY"  # Blender's own redraw with nothing to draw: the floor
            for ob in scene.objects:
                ob.hide_set(empty)
            space.shading.type = "SOLID" if empty else mode
            area.tag_redraw()
            yield 3.0  # first draws: shaders, upload, the refined picture
            for _ in range(4):  # warm-up moves
                gui_probe.rotate_view(rv3d, 0.5)
                area.tag_redraw()
                yield 0.0
            yield 1.5
            first = len(probe.ticks)
            moves = []
            for i in range(ROTATE_STEPS + ZOOM_STEPS):
                if i < ROTATE_STEPS:
                    gui_probe.rotate_view(rv3d, 2.0)
                else:
                    rv3d.view_distance *= 0.98
                area.tag_redraw()
                moves.append(time.perf_counter())
                yield 0.0
            last_move = moves[-1]
            yield 2.0
            ticks = probe.ticks[first:]
            rotate = [b - a for a, b in zip(ticks, ticks[1:], strict=False) if moves[1] <= b <= moves[ROTATE_STEPS]]
            zoom = [
                b - a
                for a, b in zip(ticks, ticks[1:], strict=False)
                if moves[ROTATE_STEPS + 1] <= b <= last_move + 1e-3
            ]
            entry = {"rotate_ms": [1e3 * x for x in rotate], "zoom_ms": [1e3 * x for x in zoom]}
            if mode == "RENDERED":
                draws = [d for d in probe.draws if d["t0"] >= moves[0]]
                moving = [d for d in draws if d["t0"] <= last_move and not d["full"]]
                refined = [d for d in draws if d["full"] and d["t0"] > last_move]
                entry["preview_view_draw_ms"] = [1e3 * (d["t1"] - d["t0"]) for d in moving]
                entry["preview_collect_ms"] = [1e3 * d["collect"] for d in moving if d["collect"] is not None]
                entry["preview_chain_ms"] = [1e3 * d["chain"] for d in moving if d["chain"] is not None]
                per_stage = {}
                for d in moving:
                    for stage, ms in d["stages"] or ():
                        per_stage.setdefault(stage, []).append(ms)
                entry["preview_stage_ms"] = {k: med(v) for k, v in per_stage.items()}
                if refined:
                    r = refined[0]
                    entry["refined_after_s"] = r["t1"] - last_move
                    entry["full_view_draw_ms"] = 1e3 * (r["t1"] - r["t0"])
                    # where the time from the last move to the refined picture goes
                    last_moved = max((d for d in draws if not d["full"] and d["t0"] < r["t0"]), key=lambda d: d["t0"])
                    entry["refine_timeline_ms"] = {
                        "last_move_to_moved_draw": 1e3 * (last_moved["t0"] - last_move),
                        "moved_draw": 1e3 * (last_moved["t1"] - last_moved["t0"]),
                        "moved_draw_to_refine": 1e3 * (r["t0"] - last_moved["t1"]),
                        # the moved redraw's own rest (its POST_PIXEL call) and from there to the refine
                        "moved_draw_to_tick": 1e3
                        * (min(t for t in probe.ticks if t >= last_moved["t1"]) - last_moved["t1"]),
                        "refine_collect": 1e3 * (r["collect"] or 0.0),
                        "refine_chain": 1e3 * (r["chain"] or 0.0),
                        "refine_stages": dict(r["stages"] or ()),
                    }
                # full-quality draws started while the view was still moving (none wanted)
                entry["refines_while_moving"] = sum(1 for d in draws if d["full"] and d["t0"] <= last_move)
                # a pause in a drag: PAUSE_MOVES moves, a pause of PAUSE_S, then a move; how long that
                # move waits for its picture (from when it was due to the end of its preview view_draw),
                # and whether the pause was long enough for a refine to start
                entry["pauses"] = []
                for pause in PAUSES_S:
                    for _ in range(PAUSE_MOVES):
                        gui_probe.rotate_view(rv3d, 2.0)
                        area.tag_redraw()
                        paused = time.perf_counter()
                        yield 0.0
                    due = paused + pause  # the pause counts from the last move, as a user's would
                    if due > time.perf_counter():  # (else the move comes at once, in this event-loop turn)
                        yield due - time.perf_counter()
                    gui_probe.rotate_view(rv3d, 2.0)
                    area.tag_redraw()
                    resumed = time.perf_counter()
                    yield 0.0
                    yield 1.0
                    after = [d for d in probe.draws if d["t0"] >= resumed and not d["full"]]
                    entry["pauses"].append(
                        {
                            "pause_s": pause,
                            "resume_ms": 1e3 * (after[0]["t1"] - due) if after else float("nan"),
                            "refined_in_pause": bool(after)
                            and any(d["full"] and paused <= d["t0"] < after[0]["t0"] for d in probe.draws),
                        }
                    )
            result["modes"][mode] = entry
        probe.remove()

    gui_probe.run(steps, result_path, result)


# ---------------------------------------------------------------- the driver (tree's python3)
def blender(args, env=None, timeout=900):
    proc = subprocess.run(
        ["blender", *args], capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})}
    )
    if proc.returncode != 0:
        sys.exit(f"blender {' '.join(args)} failed:\n{(proc.stdout + proc.stderr)[-3000:]}")
    return proc


def start_xvfb():
    n = next(n for n in range(90, 130) if not Path(f"/tmp/.X{n}-lock").exists())
    proc = subprocess.Popen(
        ["Xvfb", f":{n}", "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    for _ in range(100):
        if Path(f"/tmp/.X11-unix/X{n}").exists() and Path(f"/tmp/.X{n}-lock").exists():
            return n, proc
        time.sleep(0.1)
    sys.exit("Xvfb did not start")


def stop_xvfb(n, proc):
    lock = Path(f"/tmp/.X{n}-lock")
    try:
        os.kill(int(lock.read_text().strip()), 15)
    except (OSError, ValueError):
        pass
    proc.terminate()
    proc.wait(timeout=10)


def med(values):
    return statistics.median(values) if values else float("nan")


def pause_summary(rendered: list) -> str:
    """Per pause length: the median wait of the next move's picture, and in how many runs a
    refine started in the pause."""
    pauses = [p for r in rendered for p in r.get("pauses", ())]
    parts = []
    for pause in sorted({p["pause_s"] for p in pauses}):
        these = [p for p in pauses if p["pause_s"] == pause]
        each = ", ".join(f"{p['resume_ms']:.0f}" for p in these)
        refines = sum(p["refined_in_pause"] for p in these)
        parts.append(
            f"{pause:g} s: {med([p['resume_ms'] for p in these]):.0f} ms ({each}), {refines}/{len(these)} refined"
        )
    return "; ".join(parts)


def report(runs: dict, machine: str) -> str:
    variants = {}  # runs of --variants with globals set: overrides -> scene -> runs
    for scene, entries in runs.items():
        for e in entries:
            if e.get("overrides"):
                variants.setdefault(e["overrides"], {}).setdefault(scene, []).append(e)
    runs = {scene: [e for e in entries if not e.get("overrides")] for scene, entries in runs.items()}
    first = next(iter(runs.values()))[0]
    machine += f" Blender {first.get('blender')}, {first.get('gpu')}."
    lines = [
        "# Viewport redraw times in the real Blender program",
        "",
        "`make bench-viewport` (`tools/test_blender.sh --bench`, which runs `benchmarks/viewport.py` inside",
        f"Debian 13's Blender 4.3.2 under Xvfb). {machine}",
        "",
        f"A 3D viewport of {SIZE[0]} x {SIZE[1]} (the whole window, panels hidden, overlays off), the view",
        f"rotating 2 degrees per step ({ROTATE_STEPS} steps) and then zooming 2 % per step ({ZOOM_STEPS} steps),",
        "one step per event-loop turn; a redraw is the time between two calls of a POST_PIXEL draw handler",
        "of the viewport (the whole redraw as the user waits for it, not only the engine's `view_draw`).",
        "Refined: from the last step to the end of the first full-quality `view_draw` after it (the",
        f"engine waits until the view has been still for {first.get('refine_delay', 0.25):g} s, then draws at full",
        "size and preset).",
        "Empty viewport: Solid shading with every object hidden, what one redraw of this window costs",
        "Blender itself on this machine before anything is drawn in it.",
        "Medians over the runs (each run is one Blender session with all three, the order",
        "alternating); in brackets the per-run medians.",
        "",
        "| scene | points | shading | rotate ms/redraw | zoom ms/redraw | engine view_draw ms (preview) "
        "| refined after s | full-quality view_draw ms |",
        "|---|---|---|---|---|---|---|---|",
    ]
    verdicts, shares = [], []
    for scene, entries in runs.items():
        info = entries[0]["info"]
        # --modes may leave some out (Solid of lidar_paper: seconds a redraw)
        nan = {"rotate_ms": [], "zoom_ms": []}
        per = {mode: [e["modes"].get(mode, nan) for e in entries] for mode in ("RENDERED", "SOLID", "EMPTY")}
        modes = (("RENDERED", "PointAO Rendered"), ("SOLID", "Blender Solid"), ("EMPTY", "empty viewport (floor)"))
        for mode, label in modes:
            if mode not in entries[0]["modes"]:
                continue
            rows = per[mode]
            rot = [med(r["rotate_ms"]) for r in rows]
            zoom = [med(r["zoom_ms"]) for r in rows]
            cells = [
                f"{med(rot):.0f} ({', '.join(f'{x:.0f}' for x in rot)})",
                f"{med(zoom):.0f} ({', '.join(f'{x:.0f}' for x in zoom)})",
            ]
            if mode == "RENDERED":
                pv = [med(r.get("preview_view_draw_ms", [])) for r in rows]
                ref = [r.get("refined_after_s", float("nan")) for r in rows]
                full = [r.get("full_view_draw_ms", float("nan")) for r in rows]
                cells += [
                    f"{med(pv):.0f}",
                    f"{med(ref):.2f} ({', '.join(f'{x:.2f}' for x in ref)})",
                    f"{med(full):.0f}",
                ]
            else:
                cells += ["", "", ""]
            lines.append(
                f"| {scene} ({info.get('source', '')}) | {info.get('points', 0):,} | {label} | "
                + " | ".join(cells)
                + " |"
            )
        r_nav = med([med(r["rotate_ms"] + r["zoom_ms"]) for r in per["RENDERED"]])
        s_nav = med([med(r["rotate_ms"] + r["zoom_ms"]) for r in per["SOLID"]])
        refine = med([r.get("refined_after_s", float("nan")) for r in per["RENDERED"]])
        if scene == "lidar_paper":
            verdicts.append(
                f"- lidar_paper (issue 15), navigating at <= {TARGET_PAPER_MS:.0f} ms per redraw: {r_nav:.0f} ms, "
                f"{'met' if r_nav <= TARGET_PAPER_MS else 'not met'}."
            )
        if scene == "vortex":
            verdicts.append(
                f"- vortex, navigating at <= {TARGET_MS:.0f} ms per redraw: {r_nav:.0f} ms, "
                f"{'met' if r_nav <= TARGET_MS else 'not met'}."
            )
        if s_nav == s_nav:
            verdicts.append(
                f"- {scene}, no slower than Solid: Rendered {r_nav:.0f} ms against Solid {s_nav:.0f} ms per "
                f"redraw, {'met' if r_nav <= s_nav else 'not met'}."
            )
        verdicts.append(
            f"- {scene}, refined within {TARGET_REFINE_S} s of the last move: {refine:.2f} s, "
            f"{'met' if refine <= TARGET_REFINE_S else 'not met'}."
        )
        pv = med([med(r.get("preview_view_draw_ms", [])) for r in per["RENDERED"]])
        floor = med([med(r["rotate_ms"] + r["zoom_ms"]) for r in per["EMPTY"]])
        shares.append(
            f"- {scene}: of {r_nav:.0f} ms per Rendered redraw, the engine's `view_draw` (half size, Draft) "
            f"is {pv:.0f} ms; an empty viewport redraw costs Blender {floor:.0f} ms here."
        )
        timelines = [r["refine_timeline_ms"] for r in per["RENDERED"] if "refine_timeline_ms" in r]
        if timelines:
            tl = {k: med([t[k] for t in timelines]) for k in ("last_move_to_moved_draw", "moved_draw")}
            tl["gap"] = med([t["moved_draw_to_refine"] for t in timelines])
            full = med([r.get("full_view_draw_ms", float("nan")) for r in per["RENDERED"]])
            shares.append(
                f"- {scene}, refined {refine:.2f} s after the last move: the moved redraw's `view_draw` starts "
                f"{tl['last_move_to_moved_draw']:.0f} ms after the move and takes {tl['moved_draw']:.0f} ms, "
                f"then {tl['gap']:.0f} ms until the full-quality `view_draw` starts (the wait for stillness, "
                f"hidden behind the rest of Blender's redraw as far as it is shorter), which takes {full:.0f} ms."
            )
        if any(r.get("pauses") for r in per["RENDERED"]):
            shares.append(
                f"- {scene}, pauses in a drag (Rendered; the next move's picture drawn this long after the move "
                f"was due, and in how many runs a refine started in the pause): {pause_summary(per['RENDERED'])}."
            )
    lines += ["", "Targets (issue 12), navigating = rotate and zoom together:", "", *verdicts, ""]
    lines += ["Where the time goes (medians over the runs):", "", *shares, ""]
    if variants:
        lines += [
            "The same sessions' runs with the engine's globals set otherwise (`--variants`, one set per run in",
            "turn, the first set being the defaults of the table above), interleaved with the runs above:",
            "",
        ]
    for overrides, by_scene in variants.items():
        for scene, entries in by_scene.items():
            rendered = [e["modes"]["RENDERED"] for e in entries]
            nav = med([med(r["rotate_ms"] + r["zoom_ms"]) for r in rendered])
            solid = med([med(e["modes"]["SOLID"]["rotate_ms"] + e["modes"]["SOLID"]["zoom_ms"]) for e in entries])
            pv = med([med(r.get("preview_view_draw_ms", [])) for r in rendered])
            full = med([r.get("full_view_draw_ms", float("nan")) for r in rendered])
            refine = [r.get("refined_after_s", float("nan")) for r in rendered]
            lines.append(
                f"- `{overrides}`, {scene}: navigating {nav:.0f} ms per redraw (Solid {solid:.0f} ms), engine "
                f"view_draw {pv:.0f} ms (preview), refined {med(refine):.2f} s "
                f"({', '.join(f'{x:.2f}' for x in refine)}) with a full-quality view_draw of {full:.0f} ms; "
                f"pauses {pause_summary(rendered)}."
            )
    lines.append("")
    return "\n".join(lines)


def main():
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--scenes", default="vortex,lidar")
    ap.add_argument("--laz", default=str(RUN / "autzen_trim.laz"))
    ap.add_argument("--stages", action="store_true", help="GPU-finished per-stage times (slower; not for the table)")
    ap.add_argument("--modes", default="RENDERED,SOLID,EMPTY", help="shadings to measure, of RENDERED,SOLID,EMPTY")
    ap.add_argument("--timeout", type=float, default=900, help="seconds a Blender session may take")
    ap.add_argument("--from-json", help="only write the report from a viewport.json of an earlier run")
    ap.add_argument(
        "--variants",
        default="",
        help="experiments: '|'-separated sets of module globals (gui()), one per run in turn; not for the table",
    )
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.from_json:
        write_report(json.loads(Path(args.from_json).read_text()))
        return
    n, xvfb = start_xvfb()
    runs = {}
    try:
        for scene in args.scenes.split(","):
            blend = OUT / f"bench_{scene}.blend"
            blender(["-b", "--python", __file__, "--", "build", scene, str(blend), args.laz])
            runs[scene] = []
            for i in range(args.runs):
                modes = args.modes.split(",")
                variants = args.variants.split("|")
                variant = variants[i % len(variants)]
                turn = i // len(variants) if len(variants) > 1 else i
                order = ",".join(modes if turn % 2 == 0 else modes[::-1])
                res = OUT / f"bench_{scene}_{i}.json"
                blender(
                    [
                        "--window-geometry",
                        "0",
                        "0",
                        str(SIZE[0]),
                        str(SIZE[1]),
                        "--no-window-focus",
                        str(blend),
                        "--python",
                        __file__,
                        "--",
                        "gui",
                        str(res),
                        order,
                        "stages" if args.stages else "",
                        variant,
                    ],
                    env={"DISPLAY": f":{n}"},
                    timeout=args.timeout,
                )
                data = json.loads(res.read_text())
                if data.get("error"):
                    sys.exit(data["error"])
                runs[scene].append(data)
                rv = data["modes"]["RENDERED"]
                print(
                    scene,
                    i,
                    variant,
                    data["region"],
                    {m: round(med(e["rotate_ms"])) for m, e in data["modes"].items()},
                    "zoom",
                    {m: round(med(e["zoom_ms"])) for m, e in data["modes"].items()},
                    "collect",
                    round(med(rv["preview_collect_ms"])),
                    "chain",
                    round(med(rv["preview_chain_ms"])),
                    "view_draw",
                    round(med(rv["preview_view_draw_ms"])),
                    rv["preview_stage_ms"],
                    "pauses",
                    [(p["pause_s"], round(p["resume_ms"]), p["refined_in_pause"]) for p in rv.get("pauses", [])],
                    "moving refines",
                    rv.get("refines_while_moving"),
                    "refine",
                    round(rv.get("refined_after_s", float("nan")), 3),
                    {
                        k: (round(v) if isinstance(v, float) else {a: round(b) for a, b in v.items()})
                        for k, v in rv.get("refine_timeline_ms", {}).items()
                    },
                    flush=True,
                )
    finally:
        stop_xvfb(n, xvfb)
    (OUT / "viewport.json").write_text(json.dumps(runs, indent=1))
    write_report(runs)


def write_report(runs):
    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "?")
    machine = f"Machine: {os.cpu_count()} cores ({cpu}), no GPU (Mesa llvmpipe), shared with other work."
    (OUT / "viewport.md").write_text(report(runs, machine))
    print((OUT / "viewport.md").read_text())


if __name__ == "__main__":
    if "--" in sys.argv and "bpy" in sys.modules:
        argv = sys.argv[sys.argv.index("--") + 1 :]
        if argv[0] == "build":
            build(argv[1], argv[2], argv[3] if len(argv) > 3 else None)
        else:
            gui(argv[1], argv[2], len(argv) > 3 and argv[3] == "stages", argv[4] if len(argv) > 4 else "")
    else:
        main()
