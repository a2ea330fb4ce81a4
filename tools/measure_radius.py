"""Median automatic radius / median nearest-neighbour spacing on real files (the figures in
docs/radius.md). The spacing is measured over every point (exact duplicates skipped), not the
sample the radius uses.

    .venv/bin/python tools/measure_radius.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT.parent))

from pointao.importers import read  # noqa: E402
from pointao.importers.spacing import automatic_radius, nearest_distances  # noqa: E402

FILES = (
    "laspy/autzen_trim.laz",
    "laspy/vegetation_1_3.las",
    "laspy/simple.las",
    "e57/pipeSpherical.e57",
    "e57/bunnyFloat.e57",
    "assimp/Wuson.ply",
    "mdanalysis/example_longer.gsd",
)


def main():
    print(f"{'file':32s} {'points':>8s} {'radius':>9s} {'NN spacing':>11s} {'ratio':>6s}")
    for name in FILES:
        ps = read(ROOT / "tests" / "data" / name)
        pts = ps.positions
        spacing = float(np.median(nearest_distances(pts, sample=len(pts))))  # every point
        if ps.radii is not None:  # the file's own (van der Waals, diameters)
            radius, how = float(np.median(ps.radii)), "file"
        else:
            radius, how = automatic_radius(pts), "auto"
        print(f"{name:32s} {ps.count:8d} {radius:9.4g} {spacing:11.4g} {radius / spacing:6.2f} ({how})")


if __name__ == "__main__":
    main()
