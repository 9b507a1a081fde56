"""Plain coloured materials for the dog's body and the hurdles."""

import bpy


def plain_material(name: str, colour, roughness: float = 0.8) -> bpy.types.Material:
    """The material ``name`` (made if missing): ``colour`` in the viewport and in renders."""
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    material.diffuse_color = colour
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True  # always on from Blender 5.0
    principled = material.node_tree.nodes.get("Principled BSDF") if material.node_tree else None
    if principled is not None:
        principled.inputs["Base Color"].default_value = colour
        principled.inputs["Roughness"].default_value = roughness
    return material
