"""File readers (no bpy). Every reader returns a PointSet or raises ReaderError.

A new format is one module with ``EXTENSIONS`` and ``read(path)`` plus one line in READERS."""

from __future__ import annotations

import contextlib
import os
import warnings
from pathlib import Path

import numpy as np

from . import e57, gsd, isolate, lammps, las, npy, pcd, ply, text, xyz
from .pointset import COMPRESSION, PointSet, ReaderError, in_user_words

READERS = (npy, las, ply, pcd, e57, xyz, lammps, gsd, text)


def _extensions(mod):
    """A reader's extensions, with .gz/.bz2/.xz variants for the text formats that take them."""
    return list(mod.EXTENSIONS) + (
        [e + c for e in mod.EXTENSIONS for c in COMPRESSION] if getattr(mod, "COMPRESSED", False) else []
    )


def reader_for(path):
    """The reader whose longest matching extension ends the file name (``.lammpstrj.gz``)."""
    name = Path(path).name.lower()
    best = max(
        ((len(e), mod) for mod in READERS for e in _extensions(mod) if name.endswith(e)),
        default=None,
        key=lambda t: t[0],
    )
    return best[1] if best else None


def supported_extensions() -> list[str]:
    return [e for mod in READERS for e in _extensions(mod)]


def read(path) -> PointSet:
    path = Path(path)
    check_file(path)
    mod = reader_for(path)
    if mod is None:
        base = [e for m in READERS for e in m.EXTENSIONS]
        raise ReaderError(
            path,
            f"unsupported format {path.suffix or '(no extension)'!r}; supported: .blend, "
            f"{', '.join(base)} (text formats also .gz, .bz2, .xz)",
        )
    try:
        with quiet():
            ps = _drain(isolate.read_steps_isolated(path, mod)) if _isolated(path, mod) else mod.read(path)
    except ReaderError:
        raise
    except PASS_THROUGH:
        raise
    except BaseException as exc:  # a native library's panic is a BaseException
        raise _unforeseen(path, mod, exc) from exc
    if ps.load_frame is not None:  # later frames are read when shown: the same one kind of error
        ps.load_frame = _guarded(path, mod, ps.load_frame)
    return ps


PASS_THROUGH = (KeyboardInterrupt, SystemExit, GeneratorExit)


def _isolated(path, mod) -> bool:
    """Read in a child process: the native library behind this reader may abort (isolate.py)."""
    return isolate.enabled() and isolate.native(path, mod)


@contextlib.contextmanager
def quiet():
    """Library warnings and NumPy floating-point warnings silenced while a file is read: a
    damaged value is the reader's to report (or to pass on as NaN), never a line on stderr."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        yield


def _quiet_steps(steps):
    """A read_steps generator with every step run under ``quiet`` (closed with it: an isolated
    read's child process is stopped at once when the import is cancelled)."""
    try:
        while True:
            with quiet():
                try:
                    value = next(steps)
                except StopIteration as done:
                    return done.value
            yield value
    finally:
        steps.close()


def _drain(steps):
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def check_file(path):
    """A clear message for a path that is not a readable regular file (looked at with stat
    first: opening a named pipe would wait for a writer forever)."""
    import stat

    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ReaderError(path, "file not found") from None
    except PermissionError:
        raise ReaderError(path, "permission denied: a folder on the way cannot be entered") from None
    except OSError as exc:
        raise ReaderError(path, f"cannot be opened ({exc.strerror or exc})") from None
    mode = st.st_mode
    if stat.S_ISDIR(mode):
        raise ReaderError(path, "is a folder, not a file")
    if stat.S_ISFIFO(mode):
        raise ReaderError(path, "is a named pipe (FIFO), not a file")
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        raise ReaderError(path, "is a device, not a file")
    if stat.S_ISSOCK(mode):
        raise ReaderError(path, "is a socket, not a file")
    if not stat.S_ISREG(mode):
        raise ReaderError(path, "is not a regular file")
    if st.st_size == 0:
        raise ReaderError(path, "file is empty (0 bytes)")
    try:
        with open(path, "rb") as f:
            f.read(1)
    except PermissionError:
        raise ReaderError(path, "permission denied: the file cannot be opened for reading") from None
    except OSError as exc:
        raise ReaderError(path, f"cannot be opened ({exc.strerror or exc})") from None


def _guarded(path, mod, load_frame):
    def load(i):
        try:
            with quiet():
                return load_frame(i)
        except ReaderError:
            raise
        except IndexError as exc:
            if str(exc).startswith("frame "):  # the readers' own: no such frame
                raise
            raise _unforeseen(path, mod, exc) from exc
        except PASS_THROUGH:
            raise
        except BaseException as exc:
            raise _unforeseen(path, mod, exc) from exc

    return load


def _unforeseen(path, mod, exc) -> ReaderError:
    """A reader bug or an input nobody foresaw still ends as one clear message."""
    if isinstance(exc, MemoryError):
        return ReaderError(path, "not enough memory to read it")
    kind = mod.__name__.rsplit(".", 1)[-1].upper()
    words = in_user_words(exc)
    if words:
        return ReaderError(path, words)
    return ReaderError(path, f"could not be read as {kind} ({type(exc).__name__}: {exc})")


def read_steps(path, every_nth=1, crop=None):
    """Generator: yields fractions read (chunked where the format allows it: LAS/LAZ),
    returns the PointSet. Closing it early stops the read. A chunked reader also keeps only
    every Nth point inside ``crop`` as it reads (metadata 'thinned' then says so); the
    others return every point and leave that to the caller."""
    path = Path(path)
    mod = reader_for(path)
    if mod is not None and (hasattr(mod, "read_steps") or _isolated(path, mod)):
        check_file(path)
        try:
            if _isolated(path, mod):
                return (yield from _quiet_steps(isolate.read_steps_isolated(path, mod, every_nth, crop)))
            return (yield from _quiet_steps(mod.read_steps(path, every_nth, crop)))
        except ReaderError:
            raise
        except PASS_THROUGH:
            raise
        except BaseException as exc:
            raise _unforeseen(path, mod, exc) from exc
    yield 0.0
    return read(path)


__all__ = ["PointSet", "ReaderError", "read", "read_steps", "reader_for", "supported_extensions"]
