"""Shared fixtures. bpy is imported only by the fixtures that need it, so the pure tests
(readers, NumPy reference, demos, images) run without Blender."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pointao.pointao_addon.core import contract

ROOT = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent
DATA = ROOT / "tests" / "data"  # real files from their projects, fetched by tools/fetch_test_data.py
BG_DEPTH = contract.PASS_BACKGROUND_DEPTH  # the Depth pass on background



def data(source, name):
    """A fetched test file; missing, it fails the test in CI and skips it elsewhere."""
    path = DATA / source / name
    if not path.exists():
        message = f"{path} missing: run tools/fetch_test_data.py (make test does)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return path


# small text files shared by the reader, import and CLI tests
EXTXYZ = """3
Lattice="10.0 0 0 0 11.0 0 0 0 12.0" Properties=species:S:1:pos:R:3:mass:R:1:fixed:L:1 Time=0.5
Ar 0.0 1.0 2.0 39.9 T
Ar 3.5 -4.25 5.0 39.9 F
X1 1000 0.002 -7 1.0 F
2
Lattice="10.0 0 0 0 11.0 0 0 0 12.0" Properties=species:S:1:pos:R:3:mass:R:1:fixed:L:1 Time=1.0
Ar 0.5 1.5 2.5 39.9 T
X1 9 9 9 1.0 F
"""

DUMP = """ITEM: TIMESTEP
100
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS pp pp pp
0.0 10.0
-5.0 5.0
0.0 20.0
ITEM: ATOMS id type x y z ix iy iz element q
3 2 1.0 2.0 3.0 0 0 1 O -0.8
1 1 0.5 0.5 0.5 1 0 0 H 0.4
2 1 9.5 -4.5 19.5 0 -1 0 H 0.4
ITEM: TIMESTEP
200
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS pp pp pp
0.0 10.0
-5.0 5.0
0.0 20.0
ITEM: ATOMS id type x y z ix iy iz element q
2 1 9.0 -4.0 19.0 0 0 0 H 0.4
1 1 0.6 0.6 0.6 0 0 0 H 0.4
"""


@pytest.fixture(scope="session")
def blender():
    """The bpy module with the add-on registered; unregistered at the end of the session
    (bpy 4.5 hangs at exit with Python classes still registered)."""
    import bpy

    import pointao.pointao_addon as addon

    addon.register()
    yield bpy
    addon.unregister()


@pytest.fixture
def clean_scene(blender):
    """An empty scene with a camera, the PointAO engine and a 64 x 48 image."""
    from pointao.pointao_addon.blender.headless import empty_scene

    return empty_scene(64, 48)


@pytest.fixture(scope="session")
def gpu(blender):
    """A GPU context for the rest of the process (in the bpy module the gpu module works only
    after a GPU render). Returns run_chain."""
    from pointao.pointao_addon.blender.headless import initialise_gpu

    initialise_gpu()
    return run_chain


def run_chain(frame, config, keep=False):
    """Run the GPU chain on a FrameInput; returns the passes (row 0 = bottom), the stage
    list and, with keep, the still-allocated renderer (caller frees it)."""
    from pointao.pointao_addon.gpu.chain import Renderer

    r = Renderer()
    try:
        stages = r.render(frame, config, timing=True)
        passes = r.read_passes(frame)
        passes["_stages"] = [name for name, _ in stages]
        passes["_draw_calls"] = r.draw_calls
        if keep:
            passes["_renderer"] = r
    finally:
        if not keep:
            r.free()
    return passes


def run_cli(*args, timeout=600, env=None):
    """The installed console script, as a user runs it."""
    exe = VENV_BIN / "pointao"
    cmd = (
        [str(exe), *map(str, args)]
        if exe.exists()
        else [sys.executable, "-m", "pointao.pointao_addon.cli", *map(str, args)]
    )
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=e)


def assert_finite(passes):
    for name in ("Combined", "AO", "Depth", "Normal"):
        assert np.all(np.isfinite(passes[name])), f"{name} has NaN or Inf"
