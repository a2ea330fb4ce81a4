"""Documentation picture: a Cycles render of the argon demo, without and with PointAO's AO
multiplied in through the 'PointAO Combine' node group (docs/images/composite.png).

    .venv/bin/python benchmarks/composite_figure.py
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main():
    import bpy
    from accuracy_vs_time import build_scene

    import pointao.pointao_addon as addon
    from pointao.pointao_addon.blender import compositor
    from pointao.pointao_addon.blender.headless import initialise_gpu, read_image
    from pointao.pointao_addon.core.images import side_by_side, to_uint8, write_png

    addon.register()
    try:
        initialise_gpu()
        scene, _ = build_scene("argon", 480, 270, 30_000)
        sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
        sun.rotation_euler = (0.6, 0.2, 0.8)
        scene.collection.objects.link(sun)
        scene.world = scene.world or bpy.data.worlds.new("World")
        scene.world.color = (0.6, 0.6, 0.6)
        scene.render.engine = "CYCLES"
        scene.cycles.samples, scene.cycles.use_denoising, scene.cycles.device = 32, False, "CPU"
        scene.view_settings.view_transform = "Standard"
        image = compositor.render_ao_image(scene)
        group = compositor.composite_ao_over_render(scene, image, 1.0)
        st = scene.render.image_settings
        st.file_format, st.color_depth, st.exr_codec = "OPEN_EXR", "32", "NONE"
        scene.render.use_file_extension = False
        shots = []
        for strength in (0.0, 1.0):
            group.inputs["Strength"].default_value = strength
            path = ROOT / "out" / f"composite_{strength}.exr"
            path.parent.mkdir(exist_ok=True)
            scene.render.filepath = str(path)
            bpy.ops.render.render(write_still=True)
            shots.append(to_uint8(read_image(path)[::-1, :, :3]))
        out = ROOT / "docs" / "images" / "composite.png"
        write_png(out, side_by_side(shots))
        print("wrote", out)
    finally:
        addon.unregister()


if __name__ == "__main__":
    main()
