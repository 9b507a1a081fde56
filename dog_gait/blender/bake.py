"""Bake a dog's live motion into a new Action: every driven pose bone's rotation and the root's
location at every frame, written with ``keyframe_points.foreach_set``. Blender 4.4 and later keep
F-curves in a slot's channelbag; 4.2 and 4.3 in the Action itself."""

from __future__ import annotations

import bpy
import numpy as np

from ..core.armature_pose import pose_arrays
from . import cache, scene

_LINEAR = 1   # the F-curve keyframe interpolation enum's value for 'LINEAR'


def bake(obj, scene, frame_start: int, frame_end: int, progress=None) -> bpy.types.Action:
    """A new Action named after the dog with its live motion from ``frame_start`` to
    ``frame_end``, assigned to it; the Action it had before is kept (with a fake user) and not
    touched."""
    made = cache.entry(obj, scene)
    if made.simulation is None:
        raise ValueError(made.error)
    action = bake_simulation(obj, made.simulation, made.start_frame, frame_start, frame_end, progress)
    obj.dog_gait.baked_signature = made.signature.hex()      # (so the panel can tell a bake gone stale)
    return action


def bake_simulation(obj, simulation, start_frame: int, frame_start: int, frame_end: int,
                    progress=None) -> bpy.types.Action:
    """As :func:`bake`, from ``simulation`` begun at scene frame ``start_frame``."""
    frames = np.arange(frame_start, frame_end + 1)
    pose = pose_arrays(scene.retarget_of(obj), simulation, frames - start_frame)
    rotations = pose.rotations
    # Neighbouring keys on the same side of the quaternion sphere, so that nothing flips between frames.
    flip = np.cumsum((np.einsum("fjq,fjq->fj", rotations[1:], rotations[:-1]) < 0), axis=0) % 2
    rotations[1:] *= np.where(flip[..., None] == 1, -1.0, 1.0)

    animation = obj.animation_data or obj.animation_data_create()
    previous = animation.action
    if previous is not None:
        previous.use_fake_user = True
    action = bpy.data.actions.new(f"{obj.name} Gait")
    fcurves = assign_new_action(obj, animation, action)
    names = [bone.name for bone in obj.pose.bones]
    channels = [(j, "rotation_quaternion", axis, rotations[:, :, axis]) for j in np.flatnonzero(pose.driven)
                for axis in range(4)]
    channels += [(pose.root, "location", axis, pose.locations[:, :, axis]) for axis in range(3)]
    for n, (j, path, axis, values) in enumerate(channels):
        fcurve = fcurves.new(f'pose.bones["{names[j]}"].{path}', index=axis, **_group(action, names[j]))
        write_keys(fcurve, frames, values[:, j])
        if progress is not None:
            progress((n + 1) / len(channels))
    obj.dog_gait.baked_action = action.name
    return action


def write_keys(fcurve, frames, values) -> None:
    """One linear key per frame on a new F-curve, written in bulk."""
    keyed = np.empty(2 * len(frames), dtype=np.float32)
    keyed[0::2], keyed[1::2] = frames, values
    fcurve.keyframe_points.add(len(frames))
    fcurve.keyframe_points.foreach_set("co", keyed)
    fcurve.keyframe_points.foreach_set("interpolation", np.full(len(frames), _LINEAR, dtype=np.int32))
    fcurve.update()


def assign_new_action(obj, animation, action):
    """Where the new Action's F-curves go, with the Action assigned to the dog."""
    if hasattr(action, "slots"):              # Blender 4.4 and later
        from bpy_extras import anim_utils

        slot = action.slots.new(id_type="OBJECT", name=obj.name)
        animation.action = action
        animation.action_slot = slot
        return anim_utils.action_ensure_channelbag_for_slot(action, slot).fcurves
    animation.action = action
    return action.fcurves


def _group(action, bone_name):
    """The F-curve group argument of ``fcurves.new`` on this Blender version."""
    if hasattr(action, "slots"):
        return {"group_name": bone_name}
    return {"action_group": bone_name}
