"""The layers of pointao_addon/ (README, "How the code is laid out"): core/ imports neither
Blender nor the other layers, gpu/ imports no bpy and nothing of blender/. Checked on every
import statement, including those inside functions, and by importing core/ in a process where
bpy and gpu cannot be imported."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ADDON = ROOT / "pointao_addon"
BLENDER_ONLY = {"bpy", "bpy_extras", "bl_ui", "bmesh", "addon_utils"}
GPU_SIDE = {"gpu", "gpu_extras", "blf", "mathutils"}
FORBIDDEN = {
    "core": (BLENDER_ONLY | GPU_SIDE, {"gpu", "blender", "cli"}),
    "gpu": (BLENDER_ONLY, {"blender", "cli"}),
}


def imports(path: Path):
    """(top-level module, layer of pointao_addon it reaches or None, line) of every import."""
    layer = path.parent.name
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name.split(".")[0], None, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                yield node.module.split(".")[0], None, node.lineno
                continue
            # resolve the relative import against the file's package
            parts = ["pointao", "pointao_addon", layer][: 3 - (node.level - 1)]
            target = parts + (node.module.split(".") if node.module else [])
            names = [a.name for a in node.names] if node.module is None else []
            reached = {target[2]} if len(target) > 2 else set(names)
            for r in reached or {None}:
                yield None, r, node.lineno


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports(layer):
    modules, layers = FORBIDDEN[layer]
    files = sorted((ADDON / layer).glob("*.py"))
    assert files, f"no modules in pointao_addon/{layer}"
    bad = [
        f"{f.relative_to(ROOT)}:{line} imports {mod or 'pointao_addon.' + reached}"
        for f in files
        for mod, reached, line in imports(f)
        if mod in modules or reached in layers
    ]
    assert not bad, "layer rule broken:\n" + "\n".join(bad)


def test_the_checker_sees_a_violation(tmp_path):
    bad = tmp_path / "core" / "bad.py"
    bad.parent.mkdir()
    bad.write_text("def f():\n    import bpy\n    from ..gpu import chain\n    from .. import blender\n")
    found = list(imports(bad))
    assert ("bpy", None, 2) in found and (None, "gpu", 3) in found and (None, "blender", 4) in found


def test_core_imports_without_blender():
    """Every core module imports where bpy, gpu and mathutils do not exist."""
    mods = [f"pointao.pointao_addon.core.{f.stem}" for f in sorted((ADDON / "core").glob("*.py"))]
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        f"        if name.split('.')[0] in {sorted(BLENDER_ONLY | GPU_SIDE)!r}:\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        f"import importlib\nfor m in {mods!r}:\n    importlib.import_module(m)\n"
        "print('ok', len(sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.startswith("ok"), out.stderr
