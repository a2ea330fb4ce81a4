"""What the tests share besides fixtures (conftest.py): where the fetched data is, the
missing-data rule, small text files, the background depth, running the chain and the CLI.
Tests import it as ``from helpers import ...`` (tests/ is on pytest's pythonpath)."""

from __future__ import annotations

import importlib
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


def missing(message: str):
    """Something a test needs is not there: fail in CI (CI=true), where everything must be,
    skip elsewhere."""
    if os.environ.get("CI"):
        pytest.fail(message)
    pytest.skip(message)


def need(module: str):
    """A test dependency (requirements-test.txt) imported, or missing() when it is not."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        missing(f"{module} is not installed ({exc}): make test installs requirements-test.txt")


def data(source, name):
    """A fetched test file; missing, it fails the test in CI and skips it elsewhere."""
    path = DATA / source / name
    if not path.exists():
        missing(f"{path} missing: run tools/fetch_test_data.py (make test does)")
    return path


def run_chain(frame, config, keep=False):
    """Run the GPU chain on a FrameInput; returns the passes (row 0 = bottom), the stage
    list and, with keep, the still-allocated renderer (caller frees it)."""
    from pointao.pointao_addon.gpu.chain import Renderer

    r = Renderer()
    try:
        stages = r.render(frame, config, timing=True)
        passes = r.read_passes(frame)
        passes["_stages"] = [name for name, _ in stages if name != "contact"]  # the chain's passes
        passes["_contact_stage"] = any(name == "contact" for name, _ in stages)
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
