"""Operators of the render side: put PointAO's AO onto a Cycles or EEVEE render."""

from __future__ import annotations

import bpy
from bpy.props import FloatProperty

from . import compositor


class SCENE_OT_pointao_composite_ao(bpy.types.Operator):
    """Render PointAO's AO for the scene camera and resolution and multiply it into the
    compositor's output over the current engine's render (PointAO Combine node group)"""

    bl_idname = "scene.pointao_composite_ao"
    bl_label = "Composite PointAO AO"
    bl_options = {"REGISTER", "UNDO"}

    strength: FloatProperty(name="Strength", default=1.0, min=0.0, max=1.0)

    @classmethod
    def poll(cls, context):
        return context.scene is not None and context.scene.camera is not None

    def execute(self, context):
        scene = context.scene
        try:
            image = compositor.render_ao_image(scene)
        except (RuntimeError, KeyError) as exc:
            self.report({"ERROR"}, f"PointAO: the AO render failed ({exc})")
            return {"CANCELLED"}
        compositor.composite_ao_over_render(scene, image, self.strength)
        self.report({"INFO"}, f"PointAO AO ({image.size[0]} x {image.size[1]}) multiplied into the compositor")
        return {"FINISHED"}


classes = (SCENE_OT_pointao_composite_ao,)

register, unregister = bpy.utils.register_classes_factory(classes)
