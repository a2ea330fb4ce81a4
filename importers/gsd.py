"""HOOMD-blue GSD files (the ``hoomd`` schema), read with NumPy from the published GSD 1 and
2 layouts: a 256-byte header, an index of 32-byte entries (frame, N, location, M, id, type,
flags) and a namelist of chunk names (GSD 2: null-terminated; GSD 1: 64-byte entries). A chunk
a frame does not hold takes its value from frame 0, as the schema says. Frames are read one at a time."""

from __future__ import annotations

import os

import numpy as np

from .elements import element_radius
from .pointset import PointSet, ReaderError

EXTENSIONS = (".gsd",)
MAGIC = 0x65DF65DF65DF65DF
TYPES = {1: "u1", 2: "u2", 3: "u4", 4: "u8", 5: "i1", 6: "i2", 7: "i4", 8: "i8", 9: "f4", 10: "f8", 11: "S1"}
INDEX = np.dtype(
    [("frame", "<u8"), ("N", "<u8"), ("location", "<i8"), ("M", "<u4"), ("id", "<u2"), ("type", "u1"), ("flags", "u1")]
)
HEADER = np.dtype(
    [
        ("magic", "<u8"),
        ("index_location", "<u8"),
        ("index_allocated", "<u8"),
        ("namelist_location", "<u8"),
        ("namelist_allocated", "<u8"),
        ("schema_version", "<u4"),
        ("gsd_version", "<u4"),
        ("application", "S64"),
        ("schema", "S64"),
    ]
)


class GSDFile:
    def __init__(self, path):
        self.path = path
        with open(path, "rb") as f:
            head = f.read(HEADER.itemsize)
            if len(head) < HEADER.itemsize:
                raise ReaderError(path, "not a GSD file (too short)")
            h = np.frombuffer(head, HEADER, 1)[0]
            if int(h["magic"]) != MAGIC:
                raise ReaderError(path, "not a GSD file (wrong magic number)")
            self.version = int(h["gsd_version"]) >> 16
            if self.version not in (1, 2):
                raise ReaderError(path, f"GSD file version {self.version} is not supported (1 and 2 are)")
            schema = bytes(h["schema"]).split(b"\0")[0].decode("ascii", "replace")
            if schema != "hoomd":
                raise ReaderError(path, f"schema {schema!r} is not hoomd")
            size = os.fstat(f.fileno()).st_size
            at, count = int(h["index_location"]), int(h["index_allocated"])
            if at + count * INDEX.itemsize > size:
                raise ReaderError(
                    path,
                    f"file is truncated inside the index ({count:,} entries at byte {at:,} "
                    f"announced, the file has {size:,} bytes)",
                )
            f.seek(at)
            raw = f.read(count * INDEX.itemsize)
            at = int(h["namelist_location"])
            if at >= size:
                raise ReaderError(path, f"file is truncated before the namelist (at byte {at:,} of {size:,})")
            count = min(int(h["namelist_allocated"]) * 64, size - at)  # GSD 2 counts bytes
            f.seek(at)
            names = f.read(count)
        index = np.frombuffer(raw, INDEX)
        self.index = index[index["location"] > 0]
        self.size = size
        # GSD 2: a buffer of null-terminated names; GSD 1: fixed 64-byte entries. Both in id
        # order, ending at the first empty name
        parts = (
            names.split(b"\0")
            if self.version >= 2
            else [names[k : k + 64].split(b"\0")[0] for k in range(0, len(names), 64)]
        )
        self.names = []
        for name in parts:
            if not name:
                break
            self.names.append(name.decode("ascii", "replace"))
        self.frames = int(self.index["frame"].max()) + 1 if len(self.index) else 0
        if self.frames == 0:
            raise ReaderError(path, "GSD file holds no frames")
        if self.frames > len(self.index):  # every frame holds at least one chunk
            raise ReaderError(
                path, f"GSD index is damaged (frame {self.frames - 1:,} named in {len(self.index):,} entries)"
            )
        self.note = self._check_frames()

    def _check_frames(self):
        """Every chunk of every frame against the file, when it is opened (issue 13): a frame
        whose chunks do not fit (a file cut while it was written) and those after it are left
        out, and the note says so; a damaged first frame is a ReaderError."""
        e = self.index
        types = np.array([TYPES.get(int(t)) is not None for t in range(256)])
        width = np.array([np.dtype(TYPES.get(t, "u1")).itemsize for t in range(256)], np.uint64)
        nbytes = e["N"].astype(object) * e["M"].astype(object) * width[e["type"]].astype(object)
        bad = (~types[e["type"]]) | np.array(
            [int(e["location"][k]) + int(nbytes[k]) > self.size for k in range(len(e))], bool
        )
        if not bad.any():
            return None
        first = int(e["frame"][bad].min())
        if first == 0:
            raise ReaderError(
                self.path,
                "the file ends before the data its header announces (truncated: frame 1 does not fit in the file)",
            )
        total, self.frames = self.frames, first
        self.index = e[e["frame"] < first]
        if first == total - 1:
            return f"frame {total} of {total} is incomplete (truncated) and was left out"
        return f"frames {first + 1} to {total} of {total} are incomplete or damaged and were left out"

    def chunk(self, frame: int, name: str, text=False):
        """The chunk's (N, M) array (of frame 0 where this frame lacks it), or None; a chunk of
        characters where numbers belong (or numbers where text does) counts as missing."""
        if name not in self.names:
            return None
        cid = self.names.index(name)
        for fr in (frame, 0):
            hit = self.index[(self.index["id"] == cid) & (self.index["frame"] == fr)]
            if len(hit):
                e = hit[0]
                break
        else:
            return None
        dt = np.dtype(TYPES.get(int(e["type"]), "u1"))
        if dt.kind == "S" and not text or text and dt.itemsize != 1:  # names are bytes (u1 or S1)
            return None
        count = int(e["N"]) * int(e["M"])
        with open(self.path, "rb") as f:
            f.seek(int(e["location"]))
            buf = f.read(count * dt.itemsize)
        if len(buf) < count * dt.itemsize:
            raise ReaderError(self.path, f"file is truncated inside chunk {name!r}")
        arr = np.frombuffer(buf, dt, count).reshape(int(e["N"]), int(e["M"]))
        return arr


def read_frame(g: GSDFile, i: int) -> PointSet:
    n_chunk = g.chunk(i, "particles/N")
    n = int(n_chunk[0, 0]) if n_chunk is not None and n_chunk.size else 0
    pos = g.chunk(i, "particles/position")
    if pos is None or len(pos) != n or pos.shape[1] != 3:
        raise ReaderError(g.path, f"frame {i + 1}: no particles/position for {n} particles")
    attrs, meta = {}, {"format": "gsd (hoomd)", "frame": i}
    types = g.chunk(i, "particles/types", text=True)
    names = [bytes(r).split(b"\0")[0].decode("utf-8", "replace") for r in types] if types is not None else ["A"]
    typeid = g.chunk(i, "particles/typeid")
    typeid = (
        typeid[:, 0].astype(np.int32)
        if typeid is not None and len(typeid) == n and typeid.size
        else np.zeros(n, np.int32)
    )
    attrs["typeid"] = typeid
    meta["type_names"] = names
    diam = g.chunk(i, "particles/diameter")
    if diam is not None and len(diam) == n and diam.shape[1] >= 1:
        radii = diam[:, 0] * 0.5
    else:  # the schema's default diameter is 1; element names get van der Waals radii
        table = np.array([element_radius(t) or 0.5 for t in names], np.float32)
        radii = table[np.clip(typeid, 0, len(table) - 1)]
    for name, key in (
        ("velocity", "particles/velocity"),
        ("mass", "particles/mass"),
        ("charge", "particles/charge"),
        ("image", "particles/image"),
    ):
        v = g.chunk(i, key)
        if v is not None and len(v) == n and v.shape[1] >= 1:
            attrs[name] = v[:, 0] if v.shape[1] == 1 else v
    box = g.chunk(i, "configuration/box")
    if box is not None:
        meta["box"] = box.ravel().astype(float).tolist()
    step = g.chunk(i, "configuration/step")
    if step is not None and step.size:
        meta["step"] = int(step[0, 0])
    return PointSet(pos.astype(np.float64), radii=radii, attributes=attrs, metadata=meta)


def read(path) -> PointSet:
    g = GSDFile(path)
    first = read_frame(g, 0)
    first.frame_count = g.frames
    first.metadata["frames"] = g.frames
    if g.note:
        first.metadata["frames_note"] = g.note

    def load(i):
        if not 0 <= i < g.frames:
            raise IndexError(f"frame {i} of {g.frames}")
        return read_frame(g, i)

    first.load_frame = load
    return first
