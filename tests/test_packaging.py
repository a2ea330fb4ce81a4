"""The extension as users get it: the manifest validates with the CLI inside the bpy wheel,
the built zip installs into a throwaway user folder and renders."""

import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT


def extension_cli():
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    base = Path(spec.origin).parent
    hits = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not hits:
        pytest.fail(f"blender_ext.py not found under {base}")
    return hits[-1]


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("ext")
    cli = extension_cli()
    v = subprocess.run([sys.executable, cli, "validate", str(ROOT)], capture_output=True, text=True)
    assert v.returncode == 0, v.stdout + v.stderr
    b = subprocess.run(
        [sys.executable, cli, "build", "--source-dir", str(ROOT), "--output-dir", str(out)],
        capture_output=True,
        text=True,
    )
    assert b.returncode == 0, b.stdout + b.stderr
    zips = list(out.glob("pointao-*.zip"))
    assert len(zips) == 1
    return zips[0]


def test_zip_holds_the_extension_and_nothing_else(built_zip):
    import zipfile

    names = set(zipfile.ZipFile(built_zip).namelist())
    for need in (
        "blender_manifest.toml",
        "__init__.py",
        "pointao_addon/blender/engine.py",
        "pointao_addon/core/measured_presets.json",
        "shaders/pointao_frag.glsl",
        "importers/__init__.py",
    ):
        assert need in names
    assert not any(
        n.startswith(
            ("tests/", "tests_blender/", "tools/", "benchmarks/", "docs/", ".venv", "out/", "requirements-")
            + ("shaders/bench_", "Makefile", "pyproject.toml", ".ci/", ".git")  # bench_*: benchmarks/scale.py's
        )
        for n in names
    )
    assert not any("__pycache__" in n for n in names)
    wheels = {n.rsplit("/", 1)[-1] for n in names if n.endswith(".whl")}
    for tag in (
        "cp311-cp311-manylinux",
        "cp311-cp311-win_amd64",
        "cp311-cp311-macosx_11_0_arm64",
        "cp313-cp313-manylinux",
        "cp313-cp313-win_amd64",
        "cp313-cp313-macosx_11_0_arm64",
    ):
        for package in ("lazrs-0.8.2", "e57-0.2.3"):
            assert any(w.startswith(f"{package}-{tag}") for w in wheels), (package, tag)
    assert "laspy-2.7.0-py3-none-any.whl" in wheels


INSTALL_AND_RENDER = r"""
import sys, bpy, numpy as np
zip_path = sys.argv[-1]
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
mod = "bl_ext.user_default.pointao"
import addon_utils
assert addon_utils.check(mod)[1], "extension not enabled"
engine = sys.modules[mod + ".pointao_addon.blender.engine"]
scene = bpy.context.scene
for ob in list(scene.objects):
    bpy.data.objects.remove(ob)
me = bpy.data.meshes.new("p")
me.vertices.add(2)
me.attributes["position"].data.foreach_set("vector", np.array([0, 0, 0, 1, 0, 0.3], np.float32))
ob = bpy.data.objects.new("p", me)
scene.collection.objects.link(ob)
cam = bpy.data.objects.new("c", bpy.data.cameras.new("c"))
scene.collection.objects.link(cam)
scene.camera = cam
cam.location = (0.5, -6, 0)
cam.rotation_euler = (1.5708, 0, 0)
scene.render.engine = "POINTAO"
scene.view_layers[0].use_pass_z = True
scene.pointao.default_radius = 0.6
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 48, 32, 100
with engine.capture() as cap:
    bpy.ops.render.render()
depth = cap.last.passes["Depth"]
print("RENDERED", cap.last.points, int((depth < 1e9).sum()))
import glob, os
print("WHEELS", " ".join(sorted({os.path.basename(p).split("-")[0] for p in glob.glob(
    os.path.join(bpy.utils.user_resource("EXTENSIONS"), ".local", "lib", "python*", "site-packages", "*.dist-info"))})))
bpy.ops.preferences.addon_disable(module=mod)
"""


def test_built_zip_installs_and_renders(built_zip, tmp_path):
    import os

    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    script = tmp_path / "install.py"
    script.write_text(INSTALL_AND_RENDER)
    r = subprocess.run(
        [sys.executable, str(script), str(built_zip)], capture_output=True, text=True, env=env, timeout=300
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    line = [x for x in r.stdout.splitlines() if x.startswith("RENDERED")]
    assert line, r.stdout[-2000:] + r.stderr[-2000:]
    _, points, covered = line[0].split()
    assert int(points) == 2 and int(covered) > 50
    installed = [x for x in r.stdout.splitlines() if x.startswith("WHEELS")][0].split()[1:]
    assert {"laspy", "lazrs", "e57"} <= set(installed), installed  # Blender installed the bundled readers
    assert (tmp_path / "user" / "extensions" / "user_default" / "pointao" / "blender_manifest.toml").exists()
