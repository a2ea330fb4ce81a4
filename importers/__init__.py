"""File readers (no bpy). Every reader returns a PointSet or raises ReaderError.

A new format is one module with ``EXTENSIONS`` and ``read(path)`` plus one line in READERS."""

from __future__ import annotations

from pathlib import Path

from . import e57, gsd, lammps, las, npy, pcd, ply, text, xyz
from .pointset import PointSet, ReaderError

READERS = (npy, las, ply, pcd, e57, xyz, lammps, gsd, text)


def reader_for(path):
    """The reader whose longest matching extension ends the file name (``.lammpstrj.gz``)."""
    name = Path(path).name.lower()
    best = max(((len(e), mod) for mod in READERS for e in mod.EXTENSIONS if name.endswith(e)), default=None,
               key=lambda t: t[0])  # fmt: skip
    return best[1] if best else None


def supported_extensions() -> list[str]:
    return [e for mod in READERS for e in mod.EXTENSIONS]


def read(path) -> PointSet:
    path = Path(path)
    mod = reader_for(path)
    if mod is None:
        raise ReaderError(path, f"unsupported format {path.suffix or '(no extension)'!r}; "
                                f"supported: .blend, {', '.join(supported_extensions())}")  # fmt: skip
    if not path.is_file():
        raise ReaderError(path, "file not found")
    return mod.read(path)


def read_steps(path):
    """Generator: yields fractions read (chunked where the format allows it: LAS/LAZ),
    returns the PointSet. Closing it early stops the read."""
    path = Path(path)
    mod = reader_for(path)
    if mod is not None and hasattr(mod, "read_steps") and path.is_file():
        return (yield from mod.read_steps(path))
    yield 0.0
    return read(path)


__all__ = ["PointSet", "ReaderError", "read", "read_steps", "reader_for", "supported_extensions"]
