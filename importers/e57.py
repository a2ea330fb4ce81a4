"""ASTM E57 scans, with every scan's pose applied and invalid points dropped.

Two readers: pye57 (libE57Format, the reference implementation) when it is installed, which
also gives a per-point 'scan' attribute; else the e57 package (the Rust e57 crate, about
0.4 MB a wheel), which the extension bundles for Linux, Windows and Apple Silicon."""

from __future__ import annotations

import os
import re
from xml.etree import ElementTree

import numpy as np

from .pointset import PointSet, ReaderError, srgb_to_linear

EXTENSIONS = (".e57",)
PAGE, PAGE_DATA = 1024, 1020  # E57 pages: 1,020 bytes of data and a 4-byte checksum
MAX_XML = 64 << 20  # the XML section; a file with hundreds of scans holds a few MB
MAX_DEPTH = 64  # E57's own structures nest about 10 deep; the Rust reader recurses per level


def _logical_to_physical(offset: int) -> int:
    return offset // PAGE_DATA * PAGE + offset % PAGE_DATA


def read_logical(f, size, physical, length) -> bytes:
    """``length`` logical bytes from physical offset ``physical`` (page checksums left out)."""
    out, at = [], physical
    while length > 0 and at < size and at % PAGE < PAGE_DATA:
        page_end = at - at % PAGE + PAGE_DATA
        f.seek(at)
        part = f.read(min(page_end - at, length))
        if not part:
            break
        out.append(part)
        length -= len(part)
        at = page_end + (PAGE - PAGE_DATA) if at + len(part) >= page_end else at + len(part)
    return b"".join(out)


def _bits(field) -> int:
    """The fewest bits a record spends on one prototype field (its bytestream's width)."""
    kind = field.get("type", "")
    if kind == "Float":
        return 32 if field.get("precision") == "single" else 64
    if kind in ("Integer", "ScaledInteger"):
        try:
            span = int(field.get("maximum", "0")) - int(field.get("minimum", "0"))
        except ValueError:
            return 64
        return max(span, 0).bit_length()
    return 8 if kind == "String" else 0


def check(path):
    """Everything the native readers will trust, checked in Python before they see the file:
    the header's lengths against the file size, the XML section's size and nesting depth,
    and every scan's recordCount against the bytes of its binary section (a huge count in a
    tiny file makes the Rust reader ask for tens of GB and abort, and pye57 return millions of
    zero points). Returns the parsed XML root."""
    import struct

    size = os.path.getsize(path)
    with open(path, "rb") as f:
        head = f.read(48)
        if head[:8] != b"ASTM-E57":
            raise ReaderError(path, "not an E57 file (no 'ASTM-E57' signature)")
        if len(head) < 48:
            raise ReaderError(path, "file is truncated inside the E57 header")
        _major, _minor, physical, xml_at, xml_len, page = struct.unpack_from("<IIQQQQ", head, 8)
        if page != PAGE:
            raise ReaderError(path, f"E57 header is damaged (page size {page:,}, 1,024 expected)")
        if physical > size:
            raise ReaderError(
                path,
                f"the file ends before the data its header announces (truncated: "
                f"{physical:,} bytes announced, {size:,} present)",
            )
        if xml_len > MAX_XML or xml_at >= size or xml_at + _logical_to_physical(xml_len) > size + PAGE:
            raise ReaderError(
                path,
                f"E57 header is damaged (an XML section of {xml_len:,} bytes at byte {xml_at:,}, file {size:,} bytes)",
            )
        xml = read_logical(f, size, xml_at, xml_len)
        if len(xml) < xml_len:
            raise ReaderError(path, "file is truncated inside the E57 XML section")
        root = _parse_xml(path, xml)
        for k, points in enumerate(_scans(root)):
            _check_scan(path, f, size, k, points)
    return root


def _parse_xml(path, xml: bytes):
    if b"<!DOCTYPE" in xml or b"<!ENTITY" in xml:
        raise ReaderError(path, "E57 XML declares a document type or entities, which E57 files never do")
    parser = ElementTree.XMLPullParser(events=("start", "end"))
    depth, root = 0, None
    try:
        for at in range(0, len(xml), 1 << 16):
            parser.feed(xml[at : at + (1 << 16)])
            for event, element in parser.read_events():
                root = element if root is None else root
                depth += 1 if event == "start" else -1
                if depth > MAX_DEPTH:
                    raise ReaderError(path, f"E57 XML nests deeper than {MAX_DEPTH} levels")
        parser.close()
    except ReaderError:  # (a ValueError too: it must not pass for the encoding's below)
        raise
    except ElementTree.ParseError as exc:
        raise ReaderError(path, f"E57 XML is damaged ({exc})") from None
    except (LookupError, ValueError) as exc:  # <?xml encoding="..."?> names no encoding expat can use
        raise ReaderError(path, f"E57 XML declares a character encoding that cannot be read ({exc})") from None
    if root is None:
        raise ReaderError(path, "E57 XML section is empty")
    return root


def _local(tag) -> str:
    return str(tag).rsplit("}", 1)[-1]


def _scans(root):
    """The ``points`` element of every data3D child."""
    data3d = next((c for c in root if _local(c.tag) == "data3D"), None)
    if data3d is None:
        return []
    return [p for scan in data3d for p in scan if _local(p.tag) == "points"]


def _check_scan(path, f, size, k, points):
    import struct

    try:
        offset, count = int(points.get("fileOffset", "-1")), int(points.get("recordCount", "-1"))
    except ValueError:
        raise ReaderError(path, f"scan {k + 1}: fileOffset or recordCount is not a number") from None
    if points.get("type") != "CompressedVector" or offset < 0 or count < 0:
        raise ReaderError(path, f"scan {k + 1}: its points are not a CompressedVector with an offset and a count")
    if offset + 32 > size:
        raise ReaderError(path, f"scan {k + 1}: its binary section lies outside the file (at byte {offset:,})")
    f.seek(offset)
    section, logical, data_at = struct.unpack("<B7xQQ8x", f.read(32))
    if section != 1 or offset + _logical_to_physical(logical) > size + PAGE or not offset <= data_at < size:
        raise ReaderError(path, f"scan {k + 1}: its binary section is damaged ({logical:,} bytes at byte {offset:,})")
    proto = next((c for c in points if _local(c.tag) == "prototype"), None)
    bits = max(sum(_bits(c) for c in proto) if proto is not None else 0, 1)
    if count * bits > logical * 8:
        raise ReaderError(
            path,
            f"the file ends before the data its header announces (truncated: scan {k + 1} "
            f"announces {count:,} points, its {logical:,} bytes hold at most "
            f"{logical * 8 // bits:,})",
        )


def precheck(path):
    """The checks of ``check``, run in this process before a child is started for the read."""
    check(path)


def read(path) -> PointSet:
    root = check(path)
    if not _scans(root):
        raise ReaderError(path, "E57 file holds no scans")
    if os.environ.get("POINTAO_E57_READER", "").strip().lower() == "e57":  # the bundled one, as in Blender
        return read_with_e57(path)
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
        raise _library_error(path, exc) from None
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
    return PointSet(
        positions, colors=colors, attributes=attrs, metadata={"format": "e57", "scans": len(parts), "reader": "pye57"}
    )


def _library_error(path, exc) -> ReaderError:
    """A library's exception as one line: a page checksum that does not match (a damaged copy,
    the common case; libE57Format's message is 10 lines of debug context, the Rust one a
    panic's) in plain words, anything else with the library's words."""
    words = str(exc)
    if "checksum" in words.lower():
        page = re.search(r"page[= ](\d+)", words)
        where = f" (the page at byte {int(page.group(1)) * 1024:,})" if page else ""
        return ReaderError(path, f"the file is damaged: an E57 page checksum does not match{where}")
    return ReaderError(path, f"cannot be read as E57 ({type(exc).__name__}: {words})")


def read_with_e57(path) -> PointSet:
    """The bundled reader: points of all scans (posed, spherical ones converted, invalid ones
    left out), sRGB colours and intensity where every point has them."""
    try:
        import e57
    except ImportError:
        raise ReaderError(
            path,
            "reading E57 needs the e57 package (bundled with the extension on Linux, Windows "
            "and Apple Silicon) or pye57 (pip install pye57)",
        ) from None
    try:
        pc = e57.read_points(str(path))  # read() checked the file, and that it holds scans
    except ReaderError:
        raise
    except BaseException as exc:  # its Rust code panics on damaged files (PanicException is a BaseException)
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise _library_error(path, exc) from None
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
