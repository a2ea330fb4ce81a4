"""PointAO for Blender: sphere glyphs with PointAO screen-space ambient occlusion.

This is the extension's entry point (next to blender_manifest.toml); the code lives in
pointao_addon/ (Blender side), shaders/ (GLSL stages) and importers/ (file readers)."""


def register():
    from .pointao_addon import register as _register

    _register()


def unregister():
    from .pointao_addon import unregister as _unregister

    _unregister()
