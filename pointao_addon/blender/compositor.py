"""The scene's compositor node tree, across Blender versions (chosen by feature:
``scene.node_tree`` until 4.5, ``scene.compositing_node_group`` from 5.0)."""

from __future__ import annotations

import bpy
import numpy as np


def compositor_tree(scene, create: bool = True):
    if hasattr(scene, "compositing_node_group"):  # 5.0+
        tree = scene.compositing_node_group
        if tree is None and create:
            tree = bpy.data.node_groups.new(f"{scene.name} Compositor", "CompositorNodeTree")
            scene.compositing_node_group = tree
        return tree
    if create:
        scene.use_nodes = True
    return scene.node_tree


def render_layers_node(scene):
    """The tree's Render Layers node (added when missing)."""
    tree = compositor_tree(scene)
    for node in tree.nodes:
        if node.bl_idname == "CompositorNodeRLayers":
            return node
    node = tree.nodes.new("CompositorNodeRLayers")
    node.scene = scene
    return node


COMBINE_GROUP = "PointAO Combine"


def _mix_node(tree):
    """A multiply mix node: CompositorNodeMixRGB where it exists (4.x), else the shared Mix
    node (5.0). Returns (node, fac socket, A socket, B socket, result socket)."""
    try:
        n = tree.nodes.new("CompositorNodeMixRGB")
        n.blend_type = "MULTIPLY"
        return n, n.inputs[0], n.inputs[1], n.inputs[2], n.outputs[0]
    except RuntimeError:
        n = tree.nodes.new("ShaderNodeMix")
        n.data_type = "RGBA"
        n.blend_type = "MULTIPLY"
        ins = {s.identifier: s for s in n.inputs}
        outs = {s.identifier: s for s in n.outputs}
        return n, ins["Factor_Float"], ins["A_Color"], ins["B_Color"], outs["Result_Color"]


def combine_group():
    """Node group 'PointAO Combine': Image x mix(1, AO, Strength)."""
    ng = bpy.data.node_groups.get(COMBINE_GROUP)
    if ng is not None:
        return ng
    ng = bpy.data.node_groups.new(COMBINE_GROUP, "CompositorNodeTree")
    ng.interface.new_socket("Image", in_out="INPUT", socket_type="NodeSocketColor")
    ng.interface.new_socket("AO", in_out="INPUT", socket_type="NodeSocketFloat")
    s = ng.interface.new_socket("Strength", in_out="INPUT", socket_type="NodeSocketFloat")
    s.default_value, s.min_value, s.max_value = 1.0, 0.0, 1.0
    ng.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    gi, go = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    mix, fac, a, b, result = _mix_node(ng)
    ng.links.new(gi.outputs["Image"], a)
    ng.links.new(gi.outputs["AO"], b)
    ng.links.new(gi.outputs["Strength"], fac)
    ng.links.new(result, go.inputs[0])
    gi.location, mix.location, go.location = (-300, 0), (0, 0), (250, 0)
    return ng


def render_ao_image(scene, name="PointAO AO"):
    """Render the PointAO AO pass for the scene's camera and resolution into a float image
    (so it can be composited over a Cycles or EEVEE render of the same view, pixel for pixel)."""
    from . import engine

    before = scene.render.engine
    scene.render.engine = engine.ENGINE_ID
    try:
        with engine.capture() as cap:
            bpy.ops.render.render()
        ao = cap.last.passes["AO"]
    finally:
        scene.render.engine = before
    h, w = ao.shape
    img = bpy.data.images.get(name)
    if img is None or tuple(img.size) != (w, h):
        if img is not None:
            bpy.data.images.remove(img)
        img = bpy.data.images.new(name, w, h, float_buffer=True, is_data=True)
    rgba = np.repeat(ao[..., None], 4, axis=2)
    rgba[..., 3] = 1.0
    img.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
    img.update()
    return img


GROUP_NODE, IMAGE_NODE = "PointAO Combine", "PointAO AO Image"


def composite_ao_over_render(scene, ao_image, strength=1.0):
    """Render Layers image x the AO image through 'PointAO Combine' into the compositor's
    output. Run again, it reuses its own Group and Image nodes (named GROUP_NODE, IMAGE_NODE)
    instead of adding a second pair. Returns the group node."""
    tree = compositor_tree(scene)
    rl = render_layers_node(scene)
    group = tree.nodes.get(GROUP_NODE)
    if group is None or group.bl_idname != "CompositorNodeGroup":
        group = tree.nodes.new("CompositorNodeGroup")
        group.name = GROUP_NODE
    group.node_tree = combine_group()
    img = tree.nodes.get(IMAGE_NODE)
    if img is None or img.bl_idname != "CompositorNodeImage":
        img = tree.nodes.new("CompositorNodeImage")
        img.name = IMAGE_NODE
    img.image = ao_image
    out = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if out is None:  # 5.0: the tree's group output is the result
        out = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None) or tree.nodes.new(
            "NodeGroupOutput"
        )
        if not any(i.in_out == "OUTPUT" for i in tree.interface.items_tree):
            tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    tree.links.new(rl.outputs["Image"], group.inputs["Image"])
    tree.links.new(img.outputs["Image"], group.inputs["AO"])
    group.inputs["Strength"].default_value = strength
    tree.links.new(group.outputs["Image"], out.inputs[0])
    return group
