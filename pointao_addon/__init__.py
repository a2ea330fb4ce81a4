"""Blender-facing side of PointAO. Nothing here imports bpy at import time, so the pure
modules (reference, frame, demos, colour maps) can be used and tested without Blender."""

_MODULES = ("settings", "engine", "operators", "panels", "importer")


def _modules():
    import importlib

    return [importlib.import_module(f".{name}", __name__) for name in _MODULES]


def register():
    for mod in _modules():
        mod.register()


def unregister():
    for mod in reversed(_modules()):
        mod.unregister()
