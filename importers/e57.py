"""ASTM E57 scans, with every scan's pose applied and invalid points dropped.

Two readers: pye57 (libE57Format, the reference implementation) when it is installed, which
also gives a per-point 'scan' attribute; else the e57 package (the Rust e57 crate, about
0.4 MB a wheel), which the extension bundles for Linux, Windows and Apple Silicon."""

from __future__ import annotations

from xml.etree import ElementTree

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
        return read_with_e57(path)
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
    return PointSet(positions, colors=colors, attributes=attrs,
                    metadata={"format": "e57", "scans": len(parts), "reader": "pye57"})  # fmt: skip


def read_with_e57(path) -> PointSet:
    """The bundled reader: points of all scans (posed, spherical ones converted, invalid ones
    left out), sRGB colours and intensity where every point has them."""
    try:
        import e57
    except ImportError:
        raise ReaderError(path, "reading E57 needs the e57 package (bundled with the extension on Linux, Windows "
                                "and Apple Silicon) or pye57 (pip install pye57)") from None  # fmt: skip
    try:
        # a file without scans makes read_points panic (and print a Rust backtrace): look first
        root = ElementTree.fromstring(e57.raw_xml(str(path)))
        data3d = next((c for c in root if c.tag.endswith("data3D")), None)
        if data3d is None or len(data3d) == 0:
            raise ReaderError(path, "E57 file holds no scans")
        pc = e57.read_points(str(path))
    except ReaderError:
        raise
    except BaseException as exc:  # its Rust code panics on damaged files (PanicException is a BaseException)
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise ReaderError(path, f"cannot be read as E57 ({type(exc).__name__}: {exc})") from None
    positions = np.asarray(pc.points, np.float64).reshape(-1, 3)
    n = len(positions)
    if n == 0:
        raise ReaderError(path, "E57 file holds no valid points")
    colors, attrs = None, {}
    color = np.asarray(pc.color, np.float32).reshape(-1, 3)
    if len(color) == n:  # 0-1, sRGB-encoded
        colors = np.column_stack([srgb_to_linear(color), np.ones(n)])
    intensity = np.asarray(pc.intensity, np.float32).reshape(-1)
    if len(intensity) == n:
        attrs["intensity"] = intensity
    return PointSet(positions, colors=colors, attributes=attrs, metadata={"format": "e57", "reader": "e57"})
