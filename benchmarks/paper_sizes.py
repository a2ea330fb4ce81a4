"""Issue 15's whole-process target at the paper's LIDaR size: import plus the first final frame.

    .venv/bin/python benchmarks/paper_sizes.py [--points 14614901] [--reps 3] [--antialias 3,1] [--inputs demo,laz]

Each run is one `pointao render ... --width 1920 --height 1080` process under /usr/bin/time -v:
the LIDaR demo at --points (`--demo lidar --demo-size N`: the points made, a Blender object built
from them, rendered), and a LAZ of that many points (written once into out/bench_import/ as
benchmarks/import_speed.py writes its files: xyz at UTM magnitudes, RGB, intensity; read through
the importer, which makes the Mesh to Points object). Per run: the process's wall time (the
import and the first frame, at the default settings but for --antialias), its maximum resident
set (llvmpipe's buffers included), its CPU time (user + system) and --stats' stages. The
variants alternate within each repetition, so load on the machine hits them alike. Prints a
Markdown table of medians (peak: the largest) and writes out/paper_sizes.json.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET_S, TARGET_GB = 30.0, 4.0


def laz_file(n: int) -> Path:
    """A LAZ of n points as import_speed.write_files makes it (only the LAZ)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import import_speed

    path = import_speed.CACHE / f"cloud_{n}.laz"
    if path.exists():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    las = import_speed.las_data(*import_speed.make_cloud(n))
    las.write(str(path))
    return path


def run(cmd: list[str], env: dict | None = None) -> dict:
    """One process under /usr/bin/time -v: wall s, peak MB (maximum resident set), CPU s."""
    proc = subprocess.run(
        ["/usr/bin/time", "-v", *cmd], capture_output=True, text=True, timeout=3600, env={**os.environ, **(env or {})}
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {proc.stdout[-1500:]} {proc.stderr[-1500:]}")

    def field(name):
        return re.search(rf"{re.escape(name)}: (.*)", proc.stderr).group(1).strip()

    parts = [float(p) for p in field("Elapsed (wall clock) time (h:mm:ss or m:ss)").split(":")]
    wall = sum(p * 60**i for i, p in enumerate(reversed(parts)))
    cpu = float(field("User time (seconds)")) + float(field("System time (seconds)"))
    return {"wall_s": wall, "peak_mb": int(field("Maximum resident set size (kbytes)")) / 1024, "cpu_s": cpu}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=14_614_901)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--antialias", default="3,1", help="sub-pixels per side to measure (3 is the default)")
    ap.add_argument("--inputs", default="demo,laz")
    ap.add_argument("--json", default=str(ROOT / "out" / "paper_sizes.json"))
    ap.add_argument(
        "--before",
        metavar="DIR",
        help="also run another revision: DIR holds it as a package 'pointao' (git archive REV into DIR/pointao), "
        "put first on PYTHONPATH, at --before-antialias",
    )
    ap.add_argument("--before-antialias", default="3")
    args = ap.parse_args(argv)
    pointao = str(Path(sys.executable).with_name("pointao"))
    sources = {"demo": ["--demo", "lidar", "--demo-size", str(args.points)]}
    if "laz" in args.inputs.split(","):
        sources["laz"] = [str(laz_file(args.points))]
    variants = [(s, int(a), "") for s in args.inputs.split(",") for a in args.antialias.split(",")]
    if args.before:
        variants += [(s, int(a), "before") for s in args.inputs.split(",") for a in args.before_antialias.split(",")]
    cli = [
        sys.executable,
        "-c",
        "import sys, bpy; from pointao.pointao_addon import cli; sys.exit(cli.main(sys.argv[1:]))",
    ]
    runs: dict = {v: [] for v in variants}
    tmp = Path(tempfile.mkdtemp(prefix="paper_sizes."))
    for rep in range(args.reps):
        for source, aa, rev in variants if rep % 2 == 0 else variants[::-1]:
            stats = tmp / f"{source}_{aa}{rev}.json"
            cmd = [*(cli if rev else [pointao]), "render", *sources[source], "--width", "1920", "--height", "1080"]
            cmd += ["--stats", str(stats), "-o", str(tmp / f"{source}_{aa}{rev}.png")]
            if aa != 3:
                cmd += ["--antialias", str(aa)]
            env = {"PYTHONPATH": args.before} if rev else None
            one = run(cmd, env) | {"load": os.getloadavg()[0], "stats": json.loads(stats.read_text())}
            runs[(source, aa, rev)].append(one)
            st = one["stats"]
            print(
                rev or "now",
                source,
                f"{aa}x{aa}",
                f"wall {one['wall_s']:.1f} s",
                f"peak {one['peak_mb']:.0f} MB",
                f"cpu {one['cpu_s']:.1f} s",
                f"load {one['load']:.1f}",
                f"sync {st['sync_ms']:.0f} ms",
                {s["name"]: round(s["ms_median"]) for s in st["stages"]},
                flush=True,
            )
    lines = [
        f"| revision | input | {args.points:,} points, 1920 x 1080 | wall s (import + first frame) | peak MB "
        "| CPU s | sync ms | upload ms | frame ms (after the upload) | load |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for (source, aa, rev), rs in runs.items():
        st = [r["stats"] for r in rs]
        frame = [s["frame_ms_median"] - s["upload_ms"] for s in st]
        wall = statistics.median(r["wall_s"] for r in rs)
        peak = max(r["peak_mb"] for r in rs)
        each = ", ".join(f"{r['wall_s']:.1f}" for r in rs)
        sync = statistics.median(s["sync_ms"] for s in st)
        upload = statistics.median(s["upload_ms"] for s in st)
        loads = [r["load"] for r in rs]
        lines.append(
            f"| {rev or 'this'} | {source} | {aa} x {aa} | {wall:.1f} ({each}) | {peak:.0f} "
            f"| {statistics.median(r['cpu_s'] for r in rs):.1f} | {sync:.0f} | {upload:.0f} "
            f"| {statistics.median(frame):.0f} | {min(loads):.1f}-{max(loads):.1f} |"
        )
        verdict = "met" if wall <= TARGET_S and peak * 2**20 <= TARGET_GB * 2**30 else "not met"
        print(
            f"{rev or 'now'} {source} {aa}x{aa}: wall {wall:.1f} s (<= {TARGET_S:g}), "
            f"peak {peak / 1024:.2f} GiB = {peak * 2**20 / 1e9:.2f} GB: {verdict} (GiB)"
        )
    print("\n".join(lines))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(
        json.dumps(
            {
                "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                "runs": {" ".join(map(str, k)): v for k, v in runs.items()},
            }
        )
    )


if __name__ == "__main__":
    main()
