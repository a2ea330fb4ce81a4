"""The Blender layer: everything that needs bpy.

The render engine (final renders and the viewport), the scene and object properties, the
panels, operators, File > Import, the compositor's AO pass, reading the scene into a
core.frame.FrameInput, and the bpy-module set-up for headless runs."""
