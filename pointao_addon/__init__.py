"""PointAO's code, in layers under importers/ (README, "How the code is laid out"):

- core/: NumPy only (frames, the AO reference, colour maps, demos, point preparation);
- gpu/: the chain of passes on Blender's gpu module (no bpy);
- blender/: engine, properties, panels, operators, import, compositor (bpy);
- cli.py: the ``pointao`` command, which drives Blender's bpy module.

Nothing here imports bpy at import time, so core/ can be used and tested without Blender."""

_MODULES = ("blender.properties", "blender.engine", "blender.operators", "blender.panels", "blender.importer")


def _modules():
    import importlib

    return [importlib.import_module(f".{name}", __name__) for name in _MODULES]


def register():
    for mod in _modules():
        mod.register()


def unregister():
    for mod in reversed(_modules()):
        mod.unregister()
