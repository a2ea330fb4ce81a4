"""The GPU layer: Blender's gpu module, never bpy (tests/test_layers.py holds it to that).

- passes.py: the stages (G-buffer, pyramid, PointAO / GTAO / SSAO, blur, shading, furniture),
  each declaring its shader variant, the settings it reads, its inputs and its output;
  build_chain picks the ones a frame needs;
- chain.py: the Renderer (runs the passes, reuses what did not change), the uniform blocks,
  tiles, anti-aliasing and render_passes for final renders;
- geometry.py: the points and faces on the GPU (chunks, culling data, the point budget);
- targets.py: offscreen targets with named attachments and their pool;
- readback.py: a finished frame as NumPy passes in Blender's conventions;
- shader_lib.py: shaders/*.glsl built from ShaderSpecs, the shader cache, sampler binding;
- furniture.py: the scale bar and the colour legend.
"""
