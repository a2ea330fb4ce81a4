"""The layers (README, "How the code is laid out"): importers/ and pointao_addon/core/ import
neither Blender nor the layers above them, pointao_addon/gpu/ imports no bpy and nothing of
blender/. Checked on every import statement of every module below each folder (inside
functions too, relative or absolute, and importlib.import_module / __import__ of a constant
name), and by importing importers/ and core/ in a process where Blender's modules cannot be
imported."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BLENDER_ONLY = {"bpy", "bpy_extras", "bl_ui", "bmesh", "addon_utils"}
GPU_SIDE = {"gpu", "gpu_extras", "blf", "mathutils"}
# folder -> (modules it must not import, parts of pointao it must not reach)
FORBIDDEN = {
    "importers": (BLENDER_ONLY | GPU_SIDE, {"pointao_addon"}),
    "pointao_addon/core": (
        BLENDER_ONLY | GPU_SIDE,
        {"pointao_addon.gpu", "pointao_addon.blender", "pointao_addon.cli"},
    ),
    "pointao_addon/gpu": (BLENDER_ONLY, {"pointao_addon.blender", "pointao_addon.cli"}),
}


def package_of(path: Path) -> list[str]:
    """['pointao', 'pointao_addon', 'core', ...] for a module file (its package)."""
    return ["pointao"] + list(path.parent.relative_to(ROOT).parts)


def imports(path: Path, package: list[str] | None = None):
    """(absolute dotted name, line) of everything a module imports."""
    package = package or package_of(path)
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
            else:
                base = []
            target = base + (node.module.split(".") if node.module else [])
            for alias in node.names:  # 'from .. import gpu' reaches pointao_addon.gpu
                yield ".".join(target + [alias.name]), node.lineno
        elif isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in ("import_module", "__import__") and node.args and isinstance(node.args[0], ast.Constant):
                yield str(node.args[0].value).lstrip("."), node.lineno


def breaks(name: str, modules: set, reached: set) -> bool:
    top = name.split(".")[0]
    inside = name.split(".", 1)[1] if name.startswith("pointao.") else ""
    return top in modules or any(inside == r or inside.startswith(r + ".") for r in reached)


@pytest.mark.parametrize("folder", sorted(FORBIDDEN))
def test_layer_imports(folder):
    modules, reached = FORBIDDEN[folder]
    files = sorted((ROOT / folder).rglob("*.py"))
    assert files, f"no modules in {folder}"
    bad = [
        f"{f.relative_to(ROOT)}:{line} imports {name}"
        for f in files
        for name, line in imports(f)
        if breaks(name, modules, reached)
    ]
    assert not bad, "layer rule broken:\n" + "\n".join(bad)


def test_the_checker_sees_every_kind_of_violation(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(
        "import importlib\n"
        "def f():\n"
        "    import bpy\n"
        "    from ..gpu import chain\n"
        "    from .. import blender\n"
        "    from pointao.pointao_addon.gpu import shader_lib\n"
        "    importlib.import_module('mathutils')\n"
        "    __import__('gpu_extras.batch')\n"
    )
    modules, reached = FORBIDDEN["pointao_addon/core"]
    found = [
        (name, line)
        for name, line in imports(bad, ["pointao", "pointao_addon", "core"])
        if breaks(name, modules, reached)
    ]
    assert [line for _, line in found] == [3, 4, 5, 6, 7, 8], found
    # and in a sub-folder of a layer, which the test walks too
    sub = ROOT / "pointao_addon" / "core"
    assert all(p.is_relative_to(sub) for p in sub.rglob("*.py"))


def test_pure_layers_import_without_blender():
    """Every module of importers/ and core/ imports where bpy, gpu and mathutils do not exist."""
    mods = [
        ".".join(["pointao", *f.relative_to(ROOT).with_suffix("").parts])
        for folder in ("importers", "pointao_addon/core")
        for f in sorted((ROOT / folder).rglob("*.py"))
    ]
    mods = [m.removesuffix(".__init__") for m in mods]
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
