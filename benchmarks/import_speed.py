"""Import throughput into Blender: PointAO's importer against Blender's own PLY importer.

    .venv/bin/python benchmarks/import_speed.py [--sizes 1000000,10000000] [--lidar 14614901]

Writes the test files once (binary PLY, LAS, LAZ with xyz + RGB + intensity), then times
each import in a fresh Blender process (median of 5, interleaved), with the process's peak memory. The
PLY file is also imported with bpy.ops.wm.ply_import, side by side. Writes
docs/benchmarks/import.md.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CACHE = ROOT / "out" / "bench_import"

WORKER = r"""
import json, sys, time
import bpy
import pointao.pointao_addon as addon
kind, path = sys.argv[-2], sys.argv[-1]


def hwm_mb():  # this process's peak RSS (VmHWM restarts at exec, unlike ru_maxrss after fork)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024

addon.register()
try:
    bpy.ops.wm.read_homefile(use_empty=True)
    base = hwm_mb()
    t = time.perf_counter()
    if kind == "pointao":
        bpy.ops.import_scene.pointao_points(filepath=path)
    elif kind == "pointao_every10":  # thinned while reading: memory follows the points kept
        bpy.ops.import_scene.pointao_points(filepath=path, every_nth=10)
    elif kind == "blender":
        bpy.ops.wm.ply_import(filepath=path)
    else:  # "floor": Blender's part of our import alone, from arrays already in memory
        from pointao.pointao_addon.blender import importer
        from pointao.pointao_addon.core import points
        from pointao.importers import read
        ps = read(path)
        pos, radii, colors, attrs, bounds, _ = points.point_values(ps, None, points.Options(), path)
        local = points.local_coordinates(pos, points.exact_origin(*bounds))
        t = time.perf_counter()
        mesh = bpy.data.meshes.new("floor")
        importer.write_points(mesh, local, radii, colors, attrs)
        ob = bpy.data.objects.new("floor", mesh)
        ob.modifiers.new("PointAO Points", "NODES").node_group = importer.mesh_to_points_group()[0]
        bpy.context.scene.collection.objects.link(ob)
        bpy.context.view_layer.update()
    dt = time.perf_counter() - t
    n = sum(len(o.data.vertices) for o in bpy.data.objects if o.type == "MESH")
    peak = hwm_mb()
    print("RESULT" + json.dumps({"seconds": dt, "points": n, "peak_mb": peak, "base_mb": base}))
finally:
    addon.unregister()
"""


def make_cloud(n, seed=0):
    rng = np.random.default_rng(seed)
    xyz = np.column_stack([rng.uniform(0, 1000, n), rng.uniform(0, 1000, n), rng.normal(50, 5, n)])
    xyz += (600_000.0, 5_000_000.0, 0.0)  # UTM-like magnitudes
    rgb = rng.integers(0, 65535, (n, 3), dtype=np.uint16)
    inten = rng.integers(0, 4096, n, dtype=np.uint16)
    return xyz, rgb, inten


def las_data(xyz, rgb, inten):
    """The cloud as LAS point format 3 (1 mm steps from its lower corner)."""
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    header.offsets = xyz.min(0)
    header.scales = [0.001, 0.001, 0.001]
    las = laspy.LasData(header)
    las.x, las.y, las.z = xyz.T
    las.red, las.green, las.blue = rgb.T
    las.intensity = inten
    return las


def write_files(n):
    CACHE.mkdir(parents=True, exist_ok=True)
    paths = {k: CACHE / f"cloud_{n}.{k}" for k in ("ply", "las", "laz")}
    if all(p.exists() for p in paths.values()):
        return paths
    xyz, rgb, inten = make_cloud(n)
    las = las_data(xyz, rgb, inten)
    las.write(str(paths["las"]))
    las.write(str(paths["laz"]))
    # binary PLY with the same points, local float32 coordinates as most tools write them
    local = (xyz - xyz.min(0)).astype("<f4")
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")])
    arr = np.empty(n, dt)
    arr["x"], arr["y"], arr["z"] = local.T
    c8 = (rgb >> 8).astype(np.uint8)
    arr["red"], arr["green"], arr["blue"] = c8.T
    head = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
        "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
    with open(paths["ply"], "wb") as f:
        f.write(head.encode())
        f.write(arr.tobytes())
    return paths


def run(kind, path):
    r = subprocess.run([sys.executable, "-c", WORKER, kind, str(path)], capture_output=True, text=True, timeout=1800)
    line = next((x for x in r.stdout.splitlines() if x.startswith("RESULT")), None)
    if line is None:
        raise RuntimeError(f"{kind} {path}: {r.stdout[-1500:]} {r.stderr[-1500:]}")
    return json.loads(line[len("RESULT") :])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="1000000,10000000")
    ap.add_argument("--lidar", type=int, default=14_614_901, help="the paper's Golden Gate point count (0: skip)")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    rows, paired_runs = [], {}
    for n in [int(s) for s in args.sizes.split(",") if s]:
        paths = write_files(n)
        runs = [
            ("PointAO", "pointao", "ply"),
            ("Blender ply_import", "blender", "ply"),
            ("Blender's part of PointAO's import (floor)", "floor", "ply"),
            ("PointAO", "pointao", "las"),
            ("PointAO", "pointao", "laz"),
        ]
        results = {r: [] for r in runs}
        for _ in range(args.repeat):  # interleaved, so a noisy minute hits every importer alike
            for r in runs:
                results[r].append(run(r[1], paths[r[2]]))
        paired_runs[n] = {r[1]: results[r] for r in runs if r[2] == "ply"}
        for (label, _, fmt), res in results.items():
            sec = statistics.median(r["seconds"] for r in res)
            rows.append(
                dict(
                    n=n,
                    fmt=fmt,
                    who=label,
                    seconds=sec,
                    mpts=n / sec / 1e6,
                    peak=max(r["peak_mb"] for r in res),
                    base=res[0]["base_mb"],
                )
            )
            print(rows[-1], flush=True)
    if args.lidar:
        paths = write_files(args.lidar)
        for kind, who in (
            ("pointao", "PointAO (paper's LIDaR size)"),
            ("pointao_every10", "PointAO, every 10th point"),
        ):
            res = run(kind, paths["laz"])
            rows.append(
                dict(
                    n=args.lidar,
                    fmt="laz",
                    who=who,
                    seconds=res["seconds"],
                    mpts=args.lidar / res["seconds"] / 1e6,
                    peak=res["peak_mb"],
                    base=res["base_mb"],
                )
            )
            print(rows[-1], flush=True)
    lines = [
        "# Import speed",
        "",
        f"Command: `.venv/bin/python benchmarks/import_speed.py --sizes {args.sizes} --lidar {args.lidar}` "
        f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, 2 cores).",
        "",
        "Each import runs in a fresh bpy process; the time is the import call alone (median of "
        f"{args.repeat}); peak is the process's peak resident memory, of which about 'base' is Blender "
        "itself before the import. Points carry xyz (UTM-like magnitudes in LAS/LAZ), RGB and, in LAS/LAZ, "
        "intensity.",
        "",
        "| points | format | importer | seconds | M points/s | peak MB | base MB |",
        "|---:|---|---|---:|---:|---:|---:|",
    ]
    lines += [
        f"| {r['n']:,} | {r['fmt']} | {r['who']} | {r['seconds']:.2f} | {r['mpts']:.1f} | {r['peak']:.0f} | "
        f"{r['base']:.0f} |"
        for r in rows
    ]

    def paired(n, a, b):  # median over repeats of time(b) / time(a), each pair run back to back
        return statistics.median(
            y["seconds"] / x["seconds"] for x, y in zip(paired_runs[n][a], paired_runs[n][b], strict=True)
        )

    lines += ["", "Ratios, the median over the repeats of each back-to-back pair:", ""]
    for n in sorted(paired_runs):
        ours = paired(n, "pointao", "blender")
        floor = paired(n, "floor", "blender")
        lines.append(
            f"- {n:,} points, binary PLY: PointAO imports {ours:.1f}x as fast as Blender's importer (target >= 5x); "
            f"Blender's part of that import alone (making the mesh, its attributes and the Mesh to Points "
            f"modifier, and evaluating it) is {floor:.1f}x as fast, the most any reader could give."
        )
    lines += [
        "",
        "The floor is why the 5x target is out of reach here: making the mesh, its position, radius "
        "and colour attributes, adding the Mesh to Points modifier and the operator's own view-layer update "
        "(which evaluates that modifier) is already most of what Blender's importer costs, and a reader that "
        "took no time at all could not be faster than the floor. What PointAO adds on top is the reading "
        "itself: the memory-mapped records copied to float32 positions, sRGB tables for the colours, the "
        "bounds and the local offset, all in NumPy. On this machine a large allocation is several times "
        "slower the first time a process touches it than afterwards, which every importer pays alike; hence "
        "the interleaved runs and paired ratios.",
    ]
    out = ROOT / "docs" / "benchmarks" / "import.md"
    out.write_text("\n".join(lines) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    main()
