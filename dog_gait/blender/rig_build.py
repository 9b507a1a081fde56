"""Build a dog in the scene from a rig file: the armature and its polygon body."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..core.rigspec import Rig
from ..core.skeleton import Skeleton
from .materials import plain_material

BODY_RESOLUTION = 0.015  # m, metaball polygonisation step
METABALL_THRESHOLD = 0.6
METABALL_STIFFNESS = 2.0
# A lone capsule's field s (1 - d^2/r^2)^3 meets the threshold t at d = r sqrt(1 - (t/s)^(1/3)):
# the surface lies at this fraction of the element's radius.
METABALL_SURFACE_RATIO = (1.0 - (METABALL_THRESHOLD / METABALL_STIFFNESS) ** (1.0 / 3.0)) ** 0.5
BODY_COLOUR = (0.80, 0.58, 0.30, 1.0)  # a yellow Labrador's coat


def build_dog(context: bpy.types.Context, rig: Rig, location=(0.0, 0.0, 0.0)) -> bpy.types.Object:
    """Create the armature and its skinned body in the active collection; return the armature."""
    for obj in context.view_layer.objects:
        obj.select_set(False)
    collection = context.collection
    armature = bpy.data.armatures.new(rig.name)
    armature.display_type = "OCTAHEDRAL"
    rig_object = bpy.data.objects.new(rig.name.capitalize(), armature)
    rig_object.location = location
    rig_object.show_in_front = True
    collection.objects.link(rig_object)
    rig_object.dog_gait.rig = str(rig.path) if rig.path.parent.name != "rigs" else rig.name

    _build_bones(context, rig_object, rig)
    _build_body(context, rig_object, rig)
    rig_object.select_set(True)
    context.view_layer.objects.active = rig_object
    return rig_object


def _build_bones(context, rig_object, rig: Rig) -> None:
    connected = Skeleton(rig).connected
    view_layer = context.view_layer
    previous_active = view_layer.objects.active
    view_layer.objects.active = rig_object
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        edit_bones = rig_object.data.edit_bones
        made = []
        for j, name in enumerate(rig.names):
            bone = edit_bones.new(name)
            bone.head = rig.head[j]
            bone.tail = rig.tail[j]
            bone.roll = rig.roll[j]
            made.append(bone)
        for j, p in enumerate(rig.parent):
            if p >= 0:
                made[j].parent = made[p]
                made[j].use_connect = bool(connected[j])
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous_active
    for pose_bone in rig_object.pose.bones:
        pose_bone.rotation_mode = "QUATERNION"


def _build_body(context, rig_object, rig: Rig) -> bpy.types.Object:
    # A metaball capsule per bone blends into one smooth hull; it is then frozen into a mesh so
    # that the armature deform only moves vertices.
    metaball = bpy.data.metaballs.new(f"{rig_object.name}_body")
    metaball.resolution = metaball.render_resolution = BODY_RESOLUTION
    metaball.threshold = METABALL_THRESHOLD
    for j in range(rig.bone_count):
        head, tail = Vector(rig.head[j]), Vector(rig.tail[j])
        element = metaball.elements.new(type="CAPSULE")
        element.co = (head + tail) / 2
        element.size_x = (tail - head).length / 2
        element.rotation = Vector((1.0, 0.0, 0.0)).rotation_difference(tail - head)
        element.stiffness = METABALL_STIFFNESS
        element.radius = rig.radius[j] / METABALL_SURFACE_RATIO
    blob = bpy.data.objects.new(f"{rig_object.name}_blob", metaball)
    context.collection.objects.link(blob)
    hull = bpy.data.meshes.new_from_object(blob.evaluated_get(context.evaluated_depsgraph_get()))
    bpy.data.objects.remove(blob)
    bpy.data.metaballs.remove(metaball)
    hull.name = f"{rig_object.name}_body"
    hull.shade_smooth()
    hull.materials.append(plain_material("DogGait Coat", BODY_COLOUR))
    body = bpy.data.objects.new(f"{rig_object.name}_body", hull)
    context.collection.objects.link(body)

    _bind_by_bone_heat(context, body, rig_object)
    _keep_to_sides(body)
    return body


def _keep_to_sides(body) -> None:
    """A bone of one side (``.L``, the dog's left, +X; ``.R``) leaves the other side's skin alone:
    bone heat reaches a little across the brisket, so that swinging one foreleg tugged the inside
    of the other by up to 7 mm. Each vertex's weights are renormalised."""
    groups = body.vertex_groups
    weights = np.zeros((len(body.data.vertices), len(groups)))
    for vertex in body.data.vertices:
        for element in vertex.groups:
            weights[vertex.index, element.group] = element.weight
    x = np.array([vertex.co.x for vertex in body.data.vertices])
    side = np.array([{"L": 1.0, "R": -1.0}.get(group.name.rpartition(".")[2], 0.0) for group in groups])
    across = side[None, :] * x[:, None] < 0.0
    kept = np.where(across, 0.0, weights)
    total = kept.sum(axis=1, keepdims=True)
    kept = np.divide(kept, total, out=weights.copy(), where=total > 0.0)   # (a vertex all across keeps its own)
    for g, group in enumerate(groups):
        gone = np.flatnonzero((weights[:, g] > 0.0) & (kept[:, g] == 0.0))
        if gone.size:
            group.remove(gone.tolist())
        for vertex in np.flatnonzero((kept[:, g] > 0.0) & (kept[:, g] != weights[:, g])).tolist():
            group.add([vertex], float(kept[vertex, g]), "REPLACE")


def _bind_by_bone_heat(context, body, rig_object) -> None:
    """Blender's own skinning: the body parented to the armature with automatic weights (bone
    heat, which follows the surface from each bone, so that a joint bends the skin around it and
    the chest does not follow a foreleg)."""
    view_layer = context.view_layer
    previous_active = view_layer.objects.active
    for obj in view_layer.objects:
        obj.select_set(obj in (body, rig_object))
    view_layer.objects.active = rig_object
    # The hull is made in the armature's own space: put it there for the heat, and keep it there.
    body.matrix_world = rig_object.matrix_world.copy()
    try:
        bpy.ops.object.parent_set(type="ARMATURE_AUTO")
        body.matrix_parent_inverse = Matrix.Identity(4)
        body.matrix_basis = Matrix.Identity(4)
    finally:
        body.select_set(False)
        view_layer.objects.active = previous_active
