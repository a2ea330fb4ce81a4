"""Entry point: ``blender -b --python tests_blender/run.py -- [pytest arguments]``.

pytest runs inside the real Blender program's own Python, so ``import bpy`` in the tests is
that Blender (not the bpy module). tools/test_blender.sh calls this inside the Debian 13 tree."""

import os
import sys

import pytest

args = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
code = pytest.main(args)
sys.stdout.flush()
sys.stderr.flush()
os._exit(int(code))
