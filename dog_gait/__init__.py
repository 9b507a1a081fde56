"""dog_gait: procedural quadruped locomotion.

``dog_gait.core`` is pure numpy/scipy; ``dog_gait.blender`` is the bpy layer.
"""
