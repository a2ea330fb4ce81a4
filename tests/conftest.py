"""Shared fixtures. bpy is imported only by the fixtures that need it, so the pure tests
(readers, NumPy reference, demos, images) run without Blender. Shared helpers that are not
fixtures live in helpers.py."""

from __future__ import annotations

import pytest

from helpers import run_chain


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
