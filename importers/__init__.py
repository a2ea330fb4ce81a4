"""File readers (no bpy). Every reader returns a PointSet or raises ReaderError.

A new format is one module with ``EXTENSIONS`` and ``read(path)`` plus one line in READERS."""

from __future__ import annotations

from pathlib import Path

from . import npy
from .pointset import PointSet, ReaderError

READERS = (npy,)


def reader_for(path):
    ext = Path(path).suffix.lower()
    for mod in READERS:
        if ext in mod.EXTENSIONS:
            return mod
    return None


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


__all__ = ["PointSet", "ReaderError", "read", "reader_for", "supported_extensions"]
