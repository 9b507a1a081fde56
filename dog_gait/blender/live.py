"""Live posing: on every frame change each live dog is posed from its cached simulation
(:mod:`.cache`), its pose bones written in bulk."""

from __future__ import annotations

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ..core.armature_pose import driven_mask, pose_arrays
from ..core.retarget import MapError
from . import cache, scene as gathered


def apply_pose(obj, rotations: np.ndarray, locations: np.ndarray, driven: np.ndarray) -> None:
    """Pose the ``driven`` bones; the others keep the pose they have."""
    bones = obj.pose.bones
    if not driven.all():
        current = np.empty(len(bones) * 4, dtype=np.float32)
        bones.foreach_get("rotation_quaternion", current)
        rotations = np.where(driven[:, None], rotations, current.reshape(-1, 4))
        current = np.empty(len(bones) * 3, dtype=np.float32)
        bones.foreach_get("location", current)
        locations = np.where(driven[:, None], locations, current.reshape(-1, 3))
    bones.foreach_set("rotation_quaternion", rotations.astype(np.float32).ravel())
    bones.foreach_set("location", locations.astype(np.float32).ravel())
    obj.update_tag()


def rest(obj) -> None:
    try:
        mapped = gathered.retarget_of(obj)
    except MapError:
        mapped = None
    count = len(obj.pose.bones)
    apply_pose(obj, np.tile([1.0, 0.0, 0.0, 0.0], (count, 1)), np.zeros((count, 3)), driven_mask(mapped, count))


def pose_frame(obj, scene, frame: int) -> cache.Entry | None:
    """Pose the dog at scene ``frame`` from its cached simulation. Called from the frame handler
    and the settings' callbacks, it lets no exception out: a fault becomes its entry's error."""
    made = None
    try:
        made = cache.entry(obj, scene)
        simulation = made.simulation
        # A map names the armature's own bones; without one, the armature must have the rig's.
        if simulation is not None and (made.retarget is not None or simulation.rig.bone_count == len(obj.pose.bones)):
            pose = pose_arrays(made.retarget, simulation, np.array([frame - made.start_frame]))
            apply_pose(obj, pose.rotations[0], pose.locations[0], pose.driven)
    except Exception as exc:
        made = cache.failed(obj, exc, made)
    return made


def live_dogs(scene):
    return [o for o in scene.objects if o.type == "ARMATURE" and o.dog_gait.live]


def refresh(obj, scene, rest_when_off: bool = False) -> None:
    """Re-pose one dog at once after a change to its settings (from the settings' callbacks,
    which must let no exception out)."""
    if obj is None or obj.type != "ARMATURE":
        return
    if obj.dog_gait.live:
        pose_frame(obj, scene, scene.frame_current)
    elif rest_when_off and obj.dog_gait.rig:
        try:
            rest(obj)
        except Exception as exc:
            cache.failure(obj, exc)


def refresh_all(scene) -> None:
    for obj in live_dogs(scene):
        pose_frame(obj, scene, scene.frame_current)


@persistent
def dog_gait_frame_change(scene, depsgraph=None):
    """Pose every live dog at the new frame (frame_change_post: the frame is already current)."""
    refresh_all(scene)


@persistent
def dog_gait_load_post(*_args):
    """A file just loaded: its dogs' settings came with it; drop the caches of the old file."""
    cache.clear()
    scene = bpy.context.scene
    if scene is not None:
        refresh_all(scene)


_HANDLERS = ((bpy.app.handlers.frame_change_post, dog_gait_frame_change),
             (bpy.app.handlers.load_post, dog_gait_load_post))
classes = ()   # this module registers handlers, not classes


def register():
    for handlers, function in _HANDLERS:
        # Also drops a copy left by an earlier load of this module (a reload), matched by name.
        for old in [h for h in handlers if getattr(h, "__name__", "") == function.__name__]:
            handlers.remove(old)
        handlers.append(function)


def unregister():
    for handlers, function in _HANDLERS:
        for old in [h for h in handlers if getattr(h, "__name__", "") == function.__name__]:
            handlers.remove(old)
    cache.clear()
