"""Fixtures of the real-Blender suite. pytest runs inside a background Blender (run.py); the
tests start further Blender processes: ``blender -b`` renders and windows on an Xvfb display.

Tolerances (one place, quoted by the tests):
- PNG against PNG of the same build: |difference| <= 2/255 on 99.9 % of the values and a mean
  under 0.5/255 (8-bit files; the same GPU and code, so only rounding may differ).
- float passes against float passes (viewport against final render): <= 1e-3 on 99.9 % of the
  values, mean under 1e-4.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
RUN = Path(os.environ.get("POINTAO_RUN", HERE.parent))
OUT = RUN / "out"
ADDON = "bl_ext.user_default.pointao"
BLENDER = shutil.which("blender") or "blender"
sys.path.insert(0, str(HERE))

PNG_TOL, PNG_FRACTION, PNG_MEAN = 2 / 255, 0.999, 0.5 / 255
FLOAT_TOL, FLOAT_FRACTION, FLOAT_MEAN = 1e-3, 0.999, 1e-4


def assert_close(a, b, tol, fraction, mean, what=""):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    assert a.shape == b.shape, f"{what}: shapes {a.shape} and {b.shape}"
    diff = np.abs(a - b)
    within = (diff <= tol).mean()
    assert within >= fraction, f"{what}: {within:.4%} of values within {tol:.4g} (max {diff.max():.4g})"
    assert diff.mean() <= mean, f"{what}: mean difference {diff.mean():.3g} > {mean:.3g}"


def errors_in(log: str) -> list[str]:
    """Lines of a Blender log that report a Python error (tracebacks, failed draws)."""
    bad = ("Traceback", "Error:", "Exception", "Segmentation fault", "Aborted")
    harmless = ("EGL Error", "could not get a list of mounted file-systems", "Error: Not freed memory blocks")
    return [line for line in log.splitlines() if any(b in line for b in bad) and not any(h in line for h in harmless)]


def extension(name: str):
    """A module of the installed extension, e.g. extension("pointao_addon.blender.engine")."""
    import importlib

    return importlib.import_module(f"{ADDON}.{name}")


def run_blender(args, timeout=300, env=None) -> subprocess.CompletedProcess:
    """Another Blender process with this HOME (so the same installed extension)."""
    proc = subprocess.run(
        [BLENDER, *args], capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})}
    )
    proc.log = proc.stdout + proc.stderr
    return proc


@pytest.fixture(scope="session")
def out_dir():
    OUT.mkdir(parents=True, exist_ok=True)
    return OUT


class Display:
    """An Xvfb server for the session, stopped by the pid in its lock file (in this tree the
    process started is a wrapper, not the server)."""

    def __init__(self, size=(1600, 1000)):
        self.number = next(n for n in range(77, 120) if not Path(f"/tmp/.X{n}-lock").exists())
        self.lock = Path(f"/tmp/.X{self.number}-lock")
        log = open(OUT / f"xvfb-{self.number}.log", "w")  # noqa: SIM115 (closed with the server)
        self.proc = subprocess.Popen(
            ["Xvfb", f":{self.number}", "-screen", "0", f"{size[0]}x{size[1]}x24", "-nolisten", "tcp"],
            stdout=log,
            stderr=log,
        )
        socket = Path(f"/tmp/.X11-unix/X{self.number}")
        for _ in range(100):
            if socket.exists() and self.lock.exists():
                break
            time.sleep(0.1)
        else:
            self.stop()
            raise RuntimeError("Xvfb did not start")
        self.env = {"DISPLAY": f":{self.number}"}

    def stop(self):
        try:
            pid = int(self.lock.read_text().strip())
        except (OSError, ValueError):
            pid = None
        if pid:
            try:
                os.kill(pid, 15)
                for _ in range(50):
                    os.kill(pid, 0)
                    time.sleep(0.1)
            except ProcessLookupError:
                pass
        self.proc.terminate()
        self.proc.wait(timeout=10)


@pytest.fixture(scope="session")
def display(out_dir):
    d = Display()
    yield d
    d.stop()


def run_gui(display, blend, script, args=(), size=(800, 600), timeout=300):
    """Blender with a window on the Xvfb display, running ``script`` (a gui_*.py here); the
    script writes its findings to a JSON file whose path is its first argument."""
    result = OUT / f"{Path(script).stem}-{int(time.time() * 1e3)}.json"
    cmd = ["--window-geometry", "0", "0", str(size[0]), str(size[1]), "--no-window-focus"]
    cmd += [str(blend)] if blend else []
    cmd += ["--python", str(HERE / script), "--", str(result), *map(str, args)]
    proc = run_blender(cmd, timeout=timeout, env=display.env)
    (OUT / f"{result.stem}.log").write_text(proc.log)
    assert result.exists(), f"{script} wrote no result; exit {proc.returncode}; log:\n{proc.log[-3000:]}"
    data = json.loads(result.read_text())
    data["log"] = proc.log
    assert not data.get("error"), data["error"]
    return data


def load_png(path) -> np.ndarray:
    """RGBA floats (row 0 = bottom, as Blender stores images) of a PNG, read by Blender."""
    import bpy

    img = bpy.data.images.load(str(path), check_existing=False)
    try:
        w, h = img.size
        px = np.empty(w * h * 4, np.float32)
        img.pixels.foreach_get(px)
        return px.reshape(h, w, 4)
    finally:
        bpy.data.images.remove(img)
