"""ASTM E57 scans through pye57 when it is installed (not bundled with the extension: its
wheels carry libE57Format and weigh about 17 MB per platform). Every scan is read with its
pose applied and invalid points dropped; scans are concatenated, with a 'scan' attribute."""

from __future__ import annotations

import numpy as np

from .pointset import PointSet, ReaderError, srgb_to_linear

EXTENSIONS = (".e57",)


def read(path) -> PointSet:
    with open(path, "rb") as f:
        if f.read(8) != b"ASTM-E57":
            raise ReaderError(path, "not an E57 file (no 'ASTM-E57' signature)")
    try:
        import pye57
    except ImportError:
        raise ReaderError(
            path, "reading E57 needs the pye57 package (pip install pye57 into Blender's Python)"
        ) from None
    try:
        e57 = pye57.E57(str(path))
        parts, cols, inten, scan = [], [], [], []
        for i in range(e57.scan_count):
            try:
                d = e57.read_scan(i, ignore_missing_fields=True, intensity=True, colors=True, transform=True)
            except Exception:  # a scan without intensity or colour fields
                d = e57.read_scan(i, ignore_missing_fields=True, transform=True)
            xyz = np.column_stack([d["cartesianX"], d["cartesianY"], d["cartesianZ"]])
            parts.append(xyz)
            scan.append(np.full(len(xyz), i, np.int32))
            if all(k in d for k in ("colorRed", "colorGreen", "colorBlue")):
                cols.append(np.column_stack([d["colorRed"], d["colorGreen"], d["colorBlue"]]) / 255.0)
            inten.append(d.get("intensity", np.full(len(xyz), np.nan)))
    except ReaderError:
        raise
    except Exception as exc:
        raise ReaderError(path, f"cannot be read as E57 ({type(exc).__name__}: {exc})") from None
    if not parts:
        raise ReaderError(path, "E57 file holds no scans")
    positions = np.concatenate(parts)
    colors = None
    if len(cols) == len(parts):
        lin = srgb_to_linear(np.concatenate(cols))
        colors = np.column_stack([lin, np.ones(len(lin))])
    attrs = {"scan": np.concatenate(scan)}
    intensity = np.concatenate(inten)
    if np.isfinite(intensity).any():
        attrs["intensity"] = intensity
    return PointSet(positions, colors=colors, attributes=attrs, metadata={"format": "e57", "scans": len(parts)})
