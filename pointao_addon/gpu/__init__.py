"""The GPU layer: Blender's gpu module, never bpy (tests/test_layers.py holds it to that).

The passes of the chain (G-buffer, AO methods, blur, shading), building the shaders from
shaders/*.glsl, offscreen targets, read-back, tiles and anti-aliasing, the scale bar and
legend. It takes a core.frame.FrameInput and a ChainConfig and gives back images."""
