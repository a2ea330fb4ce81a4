"""The scene's compositor node tree, across Blender versions (chosen by feature:
``scene.node_tree`` until 4.5, ``scene.compositing_node_group`` from 5.0)."""

from __future__ import annotations

import bpy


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
