"""Live posing: each dog's course built from its settings, keyframes and hurdles, simulated by the
core once and cached, and posed from that cache on every frame change."""

from __future__ import annotations

import hashlib
import math
import re
import weakref
from dataclasses import dataclass

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ..core.course import CourseError, parse_course, with_tracks
from ..core.gait import GaitError, load_gaits
from ..core.rigspec import RigError, load_rig
from ..core.simulation import Simulation
from ..core.skeleton import Skeleton, matrix_to_quaternion

ANIMATED = ("alpha", "period", "turn")   # the settings a keyframe may drive frame by frame


@dataclass
class Entry:
    signature: bytes
    simulation: Simulation | None
    error: str
    start_frame: int
    hurdles: list                    # [(object name, distance m)], in course order


_entries: dict[int, Entry] = {}


def _key(obj) -> int:
    return obj.session_uid


def rig_of(obj):
    return load_rig(obj.dog_gait.rig or "labrador")


def gait_period(obj, gait: str, fallback: float) -> float:
    """The period of ``gait`` in the dog's own gait files."""
    try:
        return load_gaits(rig_of(obj))[gait].period
    except (RigError, GaitError, KeyError):
        return fallback


def fcurve_for(obj, data_path: str):
    """The F-curve animating ``data_path`` of ``obj`` in its assigned Action, or None."""
    animation = obj.animation_data
    if animation is None or animation.action is None:
        return None
    if hasattr(animation, "action_slot"):           # Blender 4.4 and later: slotted Actions
        from bpy_extras import anim_utils

        channelbag = anim_utils.animdata_get_channelbag_for_assigned_slot(animation)
        return channelbag.fcurves.find(data_path) if channelbag else None
    return animation.action.fcurves.find(data_path)


def hurdles_of(obj) -> list:
    """The hurdle objects in the dog's course collection."""
    collection = obj.dog_gait.course
    if collection is None:
        return []
    return [o for o in collection.all_objects if o.dog_gait_hurdle.is_hurdle]


def _frame_range(obj, scene):
    start = obj.dog_gait.start_frame
    return start, max(scene.frame_end, start + 1)


def _tracks(obj, scene) -> dict:
    """The keyframed settings, sampled at every frame of the dog's course (turn in degrees)."""
    start, end = _frame_range(obj, scene)
    tracks = {}
    for name in ANIMATED:
        fcurve = fcurve_for(obj, f"dog_gait.{name}")
        if fcurve is not None:
            values = np.array([fcurve.evaluate(frame) for frame in range(start, end + 1)])
            tracks[name] = np.degrees(values) if name == "turn" else values
    return tracks


def _keys_of(fcurve) -> bytes:
    """What the F-curve's values depend on: its keys, handles, interpolation and extrapolation,
    read in bulk (the frame handler checks this every frame). With modifiers, whose settings are
    many, its values at every frame of the scene instead."""
    if len(fcurve.modifiers):
        scene = bpy.context.scene
        return np.array([fcurve.evaluate(f) for f in range(scene.frame_start, scene.frame_end + 1)]).tobytes()
    count = len(fcurve.keyframe_points)
    parts = [fcurve.extrapolation.encode()]
    for attribute, width, kind in (("co", 2, np.float32), ("handle_left", 2, np.float32),
                                   ("handle_right", 2, np.float32), ("interpolation", 1, np.int32),
                                   ("easing", 1, np.int32), ("back", 1, np.float32), ("amplitude", 1, np.float32),
                                   ("period", 1, np.float32)):
        values = np.empty(count * width, dtype=kind)
        fcurve.keyframe_points.foreach_get(attribute, values)
        parts.append(values.tobytes())
    return b"".join(parts)


def _signature(obj, scene) -> bytes:
    """Everything the dog's motion depends on, hashed."""
    s = obj.dog_gait
    digest = hashlib.sha256()
    digest.update(repr((s.rig, s.gait, s.start_frame, scene.frame_end, scene.render.fps,
                        scene.render.fps_base)).encode())
    for name in ANIMATED:
        # A keyframed value changes with the frame as it plays: its keys count instead.
        fcurve = fcurve_for(obj, f"dog_gait.{name}")
        digest.update(name.encode() + (_keys_of(fcurve) if fcurve else repr(getattr(s, name)).encode()))
    inverse = obj.matrix_world.inverted()
    for hurdle in sorted(hurdles_of(obj), key=lambda o: o.name):
        where = inverse @ hurdle.matrix_world.translation
        digest.update(repr((hurdle.name, tuple(round(v, 6) for v in where), hurdle.dog_gait_hurdle.height,
                            hurdle.dog_gait_hurdle.width)).encode())
    return digest.digest()


def _start(obj):
    """Where the dog's centre of mass starts, in its armature's space (its rest pose's)."""
    skeleton = Skeleton(rig_of(obj))
    return skeleton.centre_of_mass(skeleton.rest_pose())[0]


def path_distance(obj, point) -> float:
    """How far along the dog's path (-Y of its armature, from its start) a world ``point`` is."""
    return float(_start(obj)[1] - (obj.matrix_world.inverted() @ point).y)


def path_point(obj, distance: float):
    """The world point on the ground ``distance`` along the dog's path."""
    from mathutils import Vector

    start = _start(obj)
    point = obj.matrix_world @ Vector((float(start[0]), float(start[1]) - distance, 0.0))
    return Vector((point.x, point.y, 0.0))


def build_course(obj, scene):
    """The dog's course in its armature's space: its settings, the frames from its start frame to
    the scene's end, its keyframed settings frame by frame, and its course collection's hurdles
    along its path (-Y from where it stands). Returns (course, [(hurdle name, distance)])."""
    s = obj.dog_gait
    fps = scene.render.fps / scene.render.fps_base
    start, end = _frame_range(obj, scene)
    rest_com = _start(obj)
    placed = sorted(((path_distance(obj, h.matrix_world.translation), h) for h in hurdles_of(obj)),
                    key=lambda item: item[0])
    data = {"rig": s.rig or "labrador", "fps": fps, "duration": (end - start) / fps, "gait": s.gait,
            "alpha": s.alpha, "period": s.period, "turn": math.degrees(s.turn),
            "start": {"position": [float(rest_com[0]), float(rest_com[1])], "heading": 0.0}}
    if placed:
        data["hurdles"] = [{"distance": round(float(distance), 6), "height": h.dog_gait_hurdle.height,
                            "width": h.dog_gait_hurdle.width} for distance, h in placed]
    names = [h.name for _, h in placed]
    try:
        course = parse_course(data, source=obj.name)
        tracks = _tracks(obj, scene)
        if tracks:
            course = with_tracks(course, **tracks)
    except CourseError as exc:
        raise CourseError(_name_hurdles(str(exc), names)) from None
    return course, [(name, float(distance)) for name, (distance, _) in zip(names, placed)]


def _name_hurdles(message: str, names: list) -> str:
    """The core's ``hurdles[i]`` given as the hurdle object's name."""
    return re.sub(r"hurdles\[(\d+)\]", lambda m: f"hurdle '{names[int(m.group(1))]}'"
                  if int(m.group(1)) < len(names) else m.group(0), message)


def entry(obj, scene) -> Entry:
    """The dog's cached simulation, rebuilt if anything it depends on has changed."""
    signature = _signature(obj, scene)
    cached = _entries.get(_key(obj))
    if cached is not None and cached.signature == signature:
        return cached
    start, _ = _frame_range(obj, scene)
    hurdles = []
    try:
        course, hurdles = build_course(obj, scene)
        simulation, error = Simulation(course), ""
    except (CourseError, RigError, GaitError) as exc:
        simulation, error = None, _name_hurdles(str(exc), [name for name, _ in hurdles])
    made = Entry(signature=signature, simulation=simulation, error=error, start_frame=start, hurdles=hurdles)
    _entries[_key(obj)] = made
    return made


_root_poses: "weakref.WeakKeyDictionary[Simulation, tuple]" = weakref.WeakKeyDictionary()


def _root_pose(simulation: Simulation):
    """(F, 4) quaternions and (F, 3) locations of the root's pose basis at every frame, worked
    out once per simulation: the root's placement relative to its rest, in armature space."""
    if simulation not in _root_poses:
        basis = np.linalg.inv(simulation.skeleton.rest[0]) @ simulation.root
        _root_poses[simulation] = (matrix_to_quaternion(basis[:, :3, :3]), basis[:, :3, 3].copy())
    return _root_poses[simulation]


def pose_arrays(obj, simulation: Simulation, frames: np.ndarray):
    """(quaternions (F, J, 4), locations (F, J, 3)) of the dog's pose bones at simulation
    ``frames``: each bone's rotation from its rest, and the root's placement in armature space."""
    rig = simulation.rig
    frames = np.clip(frames, 0, simulation.frame_count - 1)
    rotations = np.empty((len(frames), rig.bone_count, 4))
    for n, frame in enumerate(frames):
        rotations[n] = simulation.pose(int(frame)).rotations
    root_rotation, root_location = _root_pose(simulation)
    rotations[:, 0] = root_rotation[frames]
    locations = np.zeros((len(frames), rig.bone_count, 3))
    locations[:, 0] = root_location[frames]
    return rotations, locations


def apply_pose(obj, rotations: np.ndarray, locations: np.ndarray) -> None:
    bones = obj.pose.bones
    bones.foreach_set("rotation_quaternion", rotations.astype(np.float32).ravel())
    bones.foreach_set("location", locations.astype(np.float32).ravel())
    obj.update_tag()


def rest(obj) -> None:
    count = len(obj.pose.bones)
    apply_pose(obj, np.tile([1.0, 0.0, 0.0, 0.0], (count, 1)), np.zeros((count, 3)))


def pose_frame(obj, scene, frame: int) -> Entry:
    """Pose the dog at scene ``frame`` from its cached simulation."""
    made = entry(obj, scene)
    if made.simulation is not None and len(obj.pose.bones) == made.simulation.rig.bone_count:
        rotations, locations = pose_arrays(obj, made.simulation, np.array([frame - made.start_frame]))
        apply_pose(obj, rotations[0], locations[0])
    return made


def live_dogs(scene):
    return [o for o in scene.objects if o.type == "ARMATURE" and o.dog_gait.live]


def refresh(obj, scene, rest_when_off: bool = False) -> None:
    """Re-pose one dog at once after a change to its settings."""
    if obj is None or obj.type != "ARMATURE":
        return
    if obj.dog_gait.live:
        pose_frame(obj, scene, scene.frame_current)
    elif rest_when_off and obj.dog_gait.rig:
        rest(obj)


def refresh_all(scene) -> None:
    for obj in live_dogs(scene):
        pose_frame(obj, scene, scene.frame_current)


@persistent
def dog_gait_frame_change(scene, depsgraph=None):
    """Pose every live dog at the new frame (frame_change_post: the frame is already current)."""
    for obj in live_dogs(scene):
        pose_frame(obj, scene, scene.frame_current)


@persistent
def dog_gait_load_post(*_args):
    """A file just loaded: its dogs' settings came with it; drop the caches of the old file."""
    _entries.clear()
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
    _entries.clear()
