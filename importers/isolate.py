"""Readers whose native library may still abort on a damaged file run in a child process.

The checks before lazrs (LAZ) and the E57 libraries see a file cover every count we know
they trust, but they cannot cover a decoder's own arithmetic on damaged compressed data:
a Rust abort or a C++ segfault there would take Blender (and the user's unsaved scene)
down. So those reads run in a separate Python process; its death becomes one ReaderError,
and its stderr (Rust panic messages, library warnings) never reaches the user's terminal.
See docs/security.md for the reasoning and the costs.

POINTAO_ISOLATE=0 reads in-process (the fuzzing benchmark does that, to see what the
checks alone let through)."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from .pointset import PointSet, ReaderError

PACKAGE = Path(__file__).resolve().parent
CHILD_NAME = "_pointao_isolated_importers"


def native(path, mod) -> bool:
    """Does this read go through native code that may abort (lazrs for LAZ, e57/pye57)?"""
    name = mod.__name__.rsplit(".", 1)[-1]
    return (name == "las" and str(path).lower().endswith(".laz")) or name == "e57"


def python_for_child():
    """The Python interpreter to run the child with, or None where there is none to run:
    Blender (2.91+) sets sys.executable to its bundled Python; a build that leaves it at the
    Blender binary reads in-process."""
    exe = sys.executable
    if not exe or not os.path.isfile(exe) or "blender" in Path(exe).name.lower():
        return None
    return exe


def enabled() -> bool:
    return os.environ.get("POINTAO_ISOLATE", "1").strip() not in ("0", "no", "off", "false")


def memory_cap() -> int | None:
    """The child's address-space cap: the machine's physical memory (a read that needs more
    would only swap), at least 4 GB; None where it cannot be set."""
    try:
        phys = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None
    return max(int(phys), 4 << 30)


CHILD = (
    "import importlib.util, json, sys\n"
    "req = json.loads(sys.stdin.readline())\n"
    "sys.path[:0] = [p for p in req['sys_path'] if p not in sys.path]\n"
    "spec = importlib.util.spec_from_file_location(req['name'], req['init'], "
    "submodule_search_locations=[req['package']])\n"
    "pkg = importlib.util.module_from_spec(spec)\n"
    "sys.modules[req['name']] = pkg\n"
    "spec.loader.exec_module(pkg)\n"
    "sys.exit(pkg.isolate.child_main(req))\n"
)


def read_steps_isolated(path, mod, every_nth=1, crop=None):
    """Generator as ``importers.read_steps``: the fractions the child reports, then the
    PointSet it hands back. Closing the generator early kills the child."""
    if hasattr(mod, "precheck"):
        mod.precheck(path)  # most damaged files stop here, without a process started
    exe = python_for_child()
    if exe is None:
        return (yield from _in_process(path, mod, every_nth, crop))
    with tempfile.TemporaryDirectory(prefix="pointao-") as tmp:
        out = os.path.join(tmp, "points.pickle")
        req = {
            "name": CHILD_NAME,
            "init": str(PACKAGE / "__init__.py"),
            "package": str(PACKAGE),
            "sys_path": [p for p in sys.path if p],
            "path": str(path),
            "reader": mod.__name__.rsplit(".", 1)[-1],
            "every_nth": every_nth,
            "crop": _plain(crop),
            "out": out,
            "memory": memory_cap(),
            "chunk": getattr(mod, "CHUNK", None),
        }
        with open(os.path.join(tmp, "stderr"), "w+b") as err:
            env = dict(os.environ, POINTAO_ISOLATE="0", PYTHONWARNINGS="ignore", RUST_BACKTRACE="0")
            proc = subprocess.Popen(
                [exe, "-s", "-c", CHILD], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err, env=env
            )
            status = None
            try:
                proc.stdin.write((json.dumps(req) + "\n").encode())
                proc.stdin.close()
                for line in proc.stdout:
                    word, _, rest = line.decode("utf-8", "replace").rstrip("\n").partition(" ")
                    if word == "progress":
                        yield float(rest)
                    elif word in ("ok", "error"):
                        status = (word, rest)
                code = proc.wait()
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
                proc.stdout.close()
        if status is None:
            raise ReaderError(path, _death(code, mod))
        if status[0] == "error":
            raise ReaderError(path, json.loads(status[1]))
        with open(out, "rb") as f:
            fields = pickle.load(f)
    meta = fields.pop("metadata")
    ps = PointSet(
        fields.pop("positions"),
        radii=fields.pop("radii"),
        colors=fields.pop("colors"),
        attributes=fields.pop("attributes"),
        metadata=meta,
    )
    return ps


def _plain(crop):
    if crop is None:
        return None
    return [[float(v) for v in crop[0]], [float(v) for v in crop[1]]]


def _death(code, mod) -> str:
    kind = "E57" if mod.__name__.endswith("e57") else "LAZ"
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"the {kind} decoder crashed on this file ({name}): the file is damaged"
    return f"the {kind} decoder stopped on this file (exit code {code}): the file is damaged, or too big for memory"


def _in_process(path, mod, every_nth, crop):
    if hasattr(mod, "read_steps"):
        return (yield from mod.read_steps(path, every_nth, crop))
    yield 0.0
    return mod.read(path)


def child_main(req) -> int:
    """The child: read, report progress on stdout, pickle the arrays to ``req['out']``."""
    import importlib
    import warnings

    warnings.simplefilter("ignore")
    if req.get("memory"):
        try:
            import resource

            resource.setrlimit(resource.RLIMIT_AS, (req["memory"], req["memory"]))
        except (ImportError, ValueError, OSError):
            pass
    pkg = sys.modules[req["name"]]
    mod = importlib.import_module(f"{req['name']}.{req['reader']}")
    if req.get("chunk"):
        mod.CHUNK = req["chunk"]  # the parent's chunk size: progress steps as there
    path = Path(req["path"])
    crop = req["crop"]
    try:
        steps = _in_process(path, mod, req["every_nth"], crop)
        while True:
            try:
                frac = next(steps)
            except StopIteration as done:
                ps = done.value
                break
            print(f"progress {frac:.6f}", flush=True)
        fields = {
            "positions": ps.stored_positions,
            "radii": ps.radii,
            "colors": ps.colors,
            "attributes": ps.attributes,
            "metadata": ps.metadata,
        }
        with open(req["out"], "wb") as f:
            pickle.dump(fields, f, protocol=pickle.HIGHEST_PROTOCOL)
    except ReaderError as exc:
        print("error " + json.dumps(exc.problem), flush=True)
        return 0
    except BaseException as exc:  # a Rust panic is a BaseException
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        print("error " + json.dumps(pkg._unforeseen(path, mod, exc).problem), flush=True)
        return 0
    print("ok", flush=True)
    return 0
