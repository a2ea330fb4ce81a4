"""The extension as a user gets it: the built zip, installed with Blender's own command."""

from pathlib import Path

import addon_utils
import bpy

from conftest import ADDON, extension


def test_the_zip_is_installed_and_enabled_in_the_preferences():
    assert ADDON in bpy.context.preferences.addons, sorted(bpy.context.preferences.addons.keys())
    default, loaded = addon_utils.check(ADDON)
    assert loaded
    repo = next(r for r in bpy.context.preferences.extensions.repos if r.module == "user_default")
    assert Path(repo.directory, "pointao", "blender_manifest.toml").exists()


def test_engine_operators_panels_and_file_handler_are_registered():
    engines = {getattr(c, "bl_idname", None): c for c in bpy.types.RenderEngine.__subclasses__()}
    assert "POINTAO" in engines
    assert engines["POINTAO"].bl_use_gpu_context
    render = bpy.context.scene.render
    before = render.engine
    render.engine = "POINTAO"  # raises when the engine is not a choice
    render.engine = before
    for op in (bpy.ops.import_scene.pointao_points, bpy.ops.scene.pointao_composite_ao):
        assert op.get_rna_type().identifier  # raises when the operator is not registered
    for panel in ("RENDER_PT_pointao", "VIEWLAYER_PT_pointao_passes", "RENDER_PT_pointao_compositing"):
        assert issubclass(getattr(bpy.types, panel), bpy.types.Panel), panel
    handler = bpy.types.POINTAO_FH_import
    assert issubclass(handler, bpy.types.FileHandler)
    assert handler.bl_import_operator == "import_scene.pointao_points"
    assert {".laz", ".las", ".ply", ".xyz"} <= set(handler.bl_file_extensions.split(";"))
    menu_funcs = bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()
    assert any(getattr(f, "__module__", "").startswith(ADDON) for f in menu_funcs)
    assert hasattr(bpy.context.scene, "pointao")
    # stock panels the engine keeps (camera, colour management) know it
    assert "POINTAO" in bpy.types.RENDER_PT_color_management.COMPAT_ENGINES


def test_the_bundled_readers_load_in_blenders_python():
    import laspy
    import lazrs

    assert laspy.__version__ and lazrs
    readers = extension("importers")
    assert readers is not None
