"""Live posing: each dog's course built from its settings, keyframes and hurdles, simulated by the
core once and cached, and posed from that cache on every frame change."""

from __future__ import annotations

import hashlib
import math
import re
import traceback
import weakref
from dataclasses import dataclass

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ..core.course import DURATION_RANGE, JUMP_FPS, MAX_FRAMES, CourseError, parse_course, with_tracks
from ..core.gait import GaitError, load_gaits
from ..core.retarget import Armature, MapError, Retarget, retarget
from ..core.rigspec import RigError, load_rig
from ..core.prepare import prepare
from ..core.simulation import Simulation
from ..core.skeleton import Skeleton, matrix_to_quaternion
from .hurdle_build import drawn

ANIMATED = ("alpha", "period", "turn")   # the settings a keyframe may drive frame by frame


@dataclass
class Entry:
    signature: bytes
    simulation: Simulation | None
    error: str
    start_frame: int
    hurdles: list                    # [(object name, distance m)], in course order
    retarget: Retarget | None = None  # how the simulation drives a mapped armature


_entries: dict[int, Entry] = {}


def _key(obj) -> int:
    return obj.session_uid


def base_rig(obj):
    """The rig file whose joints and gaits drive the dog."""
    return load_rig(obj.dog_gait.rig or "labrador")


def bone_map_of(obj) -> dict:
    """The armature's bone map: canonical joint -> bone name, the mapped ones."""
    return {item.joint: item.bone for item in obj.data.dog_gait_map.joints if item.bone}


def armature_of(obj) -> Armature:
    """An armature object's rest pose, read in bulk, named after the object (and its data)."""
    data = obj.data
    bones = data.bones
    matrices = np.empty(len(bones) * 16, dtype=np.float32)
    bones.foreach_get("matrix_local", matrices)
    lengths = np.empty(len(bones), dtype=np.float32)
    bones.foreach_get("length", lengths)
    index = {bone.name: n for n, bone in enumerate(bones)}
    parent = np.array([index[bone.parent.name] if bone.parent else -1 for bone in bones], dtype=np.int64)
    # foreach_get gives each matrix column by column.
    return Armature(name=obj.name, data=data.name, names=tuple(index), parent=parent,
                    matrix=np.swapaxes(matrices.reshape(-1, 4, 4), 1, 2).astype(float), length=lengths.astype(float))


_retargets: dict[bytes, Retarget] = {}


def _map_digest(obj) -> bytes:
    """What the dog's rig depends on besides its rig file: its bone map and its armature's rest
    pose (nothing without a map)."""
    bone_map = bone_map_of(obj)
    if not bone_map:
        return b""
    bones = obj.data.bones
    matrices = np.empty(len(bones) * 16, dtype=np.float32)
    bones.foreach_get("matrix_local", matrices)
    return hashlib.sha256(repr((obj.name, obj.data.name, obj.dog_gait.rig, sorted(bone_map.items()),
                                [b.name for b in bones])).encode() + matrices.tobytes()).digest()


def retarget_of(obj) -> Retarget | None:
    """How the core's rig drives the armature through its bone map; None without a map (a rig
    of this add-on, whose bones are the rig file's own). Raises MapError for a map that cannot
    drive it."""
    digest = _map_digest(obj)
    if not digest:
        return None
    if digest not in _retargets:
        _retargets[digest] = retarget(base_rig(obj), armature_of(obj), bone_map_of(obj))
    return _retargets[digest]


def action_clip(obj, scene):
    """The armature's Action played over its frame range, as a clip to measure: every bone's
    head, tail and rotation from rest, in armature space, frame by frame."""
    from ..core.extract import Clip

    action = obj.animation_data.action
    first, last = (int(round(v)) for v in action.frame_range)
    bones, pose = obj.data.bones, obj.pose.bones
    rest = np.empty(len(bones) * 16, dtype=np.float32)
    bones.foreach_get("matrix_local", rest)
    rest = np.swapaxes(rest.reshape(-1, 4, 4), 1, 2).astype(float)
    lengths = np.array([bone.length for bone in bones])
    frames = range(first, last + 1)
    matrices = np.empty((len(frames), len(pose) * 16), dtype=np.float32)
    current = scene.frame_current
    for n, frame in enumerate(frames):
        scene.frame_set(frame)
        pose.foreach_get("matrix", matrices[n])
    scene.frame_set(current)
    world = np.swapaxes(matrices.reshape(len(frames), -1, 4, 4), 2, 3).astype(float)
    heads = world[..., :3, 3]
    return Clip(source=f"Action '{action.name}' of {obj.name}", fps=scene.render.fps / scene.render.fps_base,
                names=tuple(bone.name for bone in bones), rest=rest[:, :3, 3], positions=heads,
                tips=heads + world[..., :3, 1] * lengths[None, :, None],
                rotations=world[..., :3, :3] @ np.swapaxes(rest[:, :3, :3], -1, -2)[None], first_frame=first)


def rig_of(obj):
    """The rig the core runs for the dog: made of the armature's bones when it has a bone map."""
    mapped = retarget_of(obj)
    return mapped.rig if mapped is not None else base_rig(obj)


def gait_period(obj, gait: str, fallback: float) -> float:
    """The period of ``gait`` in the dog's own gait files."""
    try:
        return load_gaits(rig_of(obj))[gait].period
    except (RigError, GaitError, MapError, KeyError):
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
    digest.update(_map_digest(obj))
    for name in ANIMATED:
        # A keyframed value changes with the frame as it plays: its keys count instead.
        fcurve = fcurve_for(obj, f"dog_gait.{name}")
        digest.update(name.encode() + (_keys_of(fcurve) if fcurve else repr(getattr(s, name)).encode()))
    for hurdle in sorted(hurdles_of(obj), key=lambda o: o.name):
        digest.update(repr((hurdle.name, tuple(round(v, 6) for v in hurdle_size(obj, hurdle)))).encode())
    return digest.digest()


def _start(obj):
    """Where the dog's centre of mass starts, in its armature's space (its rest pose's)."""
    skeleton = Skeleton(rig_of(obj))
    return skeleton.centre_of_mass(skeleton.rest_pose())[0]


def hurdle_size(obj, hurdle) -> tuple[float, float, float]:
    """(distance, height, width) of a hurdle as drawn, in metres: how far along the dog's path
    its bar's centre stands, how high the bar's top is above the dog's ground and how long the bar
    is, measured in the dog's armature space from the bar itself (:func:`hurdle_build.drawn`),
    so that the hurdle's scale, rotation and parents count."""
    centre, height, width = drawn(hurdle, obj.matrix_world.inverted() @ hurdle.matrix_world)
    return float(_start(obj)[1] - centre[1]), height, width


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
    _check_frame_range(obj, scene, fps)
    start, end = _frame_range(obj, scene)
    rest_com = _start(obj)
    placed = sorted(((hurdle_size(obj, h), h) for h in hurdles_of(obj)), key=lambda item: item[0])
    if placed and fps < JUMP_FPS:
        raise CourseError(f"{obj.name}: the scene runs at {fps:g} fps; hurdles need at least {JUMP_FPS:g}: raise its "
                          f"Frame Rate (Output Properties)")
    data = {"rig": s.rig or "labrador", "fps": fps, "duration": (end - start) / fps, "gait": s.gait,
            "alpha": s.alpha, "period": s.period, "turn": math.degrees(s.turn),
            "start": {"position": [float(rest_com[0]), float(rest_com[1])], "heading": 0.0}}
    if placed:
        data["hurdles"] = [{"distance": round(distance, 6), "height": round(height, 6), "width": round(width, 6)}
                           for (distance, height, width), _ in placed]
    names = [h.name for _, h in placed]
    try:
        course = parse_course(data, source=obj.name, rig=rig_of(obj))
        tracks = _tracks(obj, scene)
        if tracks:
            course = with_tracks(course, **tracks)
    except CourseError as exc:
        raise CourseError(_name_hurdles(str(exc), names)) from None
    return course, [(name, size[0]) for name, (size, _) in zip(names, placed)]


def _check_frame_range(obj, scene, fps: float) -> None:
    """Refuse, in the panel's words, a run from Start Frame to the scene's End that is not a
    course: it must come after the start and last as long as a course may."""
    start, end = obj.dog_gait.start_frame, scene.frame_end
    low, high = DURATION_RANGE
    if end <= start:
        raise CourseError(f"{obj.name}: Start Frame {start} is not before the scene's End {end}: "
                          f"set Start Frame before {end}, or the scene's End after {start}")
    duration = (end - start) / fps
    if duration < low - 1e-9:
        frames = math.ceil(low * fps - 1e-9)
        raise CourseError(f"{obj.name}: from Start Frame {start} to the scene's End {end} is {duration:.2f} s; "
                          f"the dog needs at least {low:g} s ({frames} frames at {fps:g} fps): set Start Frame "
                          f"{end - frames} or earlier, or the scene's End {start + frames} or later")
    frames = min(math.floor(high * fps + 1e-9), MAX_FRAMES - 1)      # frames after the first
    if end - start > frames:
        raise CourseError(f"{obj.name}: from Start Frame {start} to the scene's End {end} is {duration:g} s, "
                          f"{end - start + 1} frames; a dog runs at most {frames * 1.0 / fps:g} s ({frames + 1} frames "
                          f"at {fps:g} fps): set Start Frame {end - frames} or later, or the scene's End "
                          f"{start + frames} or earlier")


def _name_hurdles(message: str, names: list) -> str:
    """The core's ``hurdles[i]`` (and ``hurdles[i].field:``) given as the hurdle object's name
    (and ``hurdle 'name': field``)."""
    def named(match):
        n = int(match.group(1))
        if n >= len(names):
            return match.group(0)
        return f"hurdle '{names[n]}'" + (f": {match.group(2)}" if match.group(2) else "")

    return re.sub(r"hurdles\[(\d+)\](?:\.(\w+):)?", named, message)


def entry(obj, scene) -> Entry:
    """The dog's cached simulation, rebuilt if anything it depends on has changed."""
    signature = _signature(obj, scene)
    cached = _entries.get(_key(obj))
    if cached is not None and cached.signature == signature:
        return cached
    start, _ = _frame_range(obj, scene)
    hurdles, mapped = [], None
    try:
        course, hurdles = build_course(obj, scene)
        simulation, error, mapped = Simulation(prepare(course)), "", retarget_of(obj)
    except (CourseError, RigError, GaitError, MapError) as exc:
        simulation, error = None, _name_hurdles(str(exc), [name for name, _ in hurdles])
    except Exception as exc:    # a fault of ours: on the panel, never out of a handler or a callback
        simulation, error = None, failure(obj, exc)
    else:
        _use_quaternions(obj, mapped)
    made = Entry(signature=signature, simulation=simulation, error=error, start_frame=start, hurdles=hurdles,
                 retarget=mapped)
    _entries[_key(obj)] = made
    return made


_root_poses: "weakref.WeakKeyDictionary[Simulation, np.ndarray]" = weakref.WeakKeyDictionary()


def _root_basis(simulation: Simulation) -> np.ndarray:
    """(F, 4, 4) the root's pose basis at every frame, worked out once per simulation: its
    placement relative to its rest, in armature space."""
    if simulation not in _root_poses:
        _root_poses[simulation] = np.linalg.inv(simulation.skeleton.rest[0]) @ simulation.root
    return _root_poses[simulation]


@dataclass
class PoseArrays:
    """The dog's pose bones at some frames, in the armature's bone order."""

    rotations: np.ndarray   # (F, B, 4) quaternions, each bone's rotation from its rest
    locations: np.ndarray   # (F, B, 3)
    driven: np.ndarray      # (B,) bool: the bones the dog's motion poses (the others are left alone)
    root: int               # the bone that carries the dog, the one with a location


def pose_arrays(mapped: Retarget | None, simulation: Simulation, frames: np.ndarray) -> PoseArrays:
    """The dog's pose bones at simulation ``frames``, through the armature's ``mapped`` bones
    (None: a rig of this add-on, its bones the rig's own)."""
    frames = np.clip(frames, 0, simulation.frame_count - 1)
    basis = _root_basis(simulation)[frames]
    if mapped is not None:
        local = simulation.local_rotations(frames)
        matrices, locations = mapped.pose(local, basis)
        driven = mapped.driven_bones
        # Only the driven bones' rotations are made: the others are left as they are.
        rotations = np.zeros(matrices.shape[:2] + (4,))
        rotations[..., 0] = 1.0
        rotations[:, driven] = matrix_to_quaternion(matrices[:, driven])
        return PoseArrays(rotations, locations, driven_mask(mapped, len(mapped.driven)), mapped.root_bone)
    rotations = np.empty((len(frames), simulation.rig.bone_count, 4))
    for n, frame in enumerate(frames):
        rotations[n] = simulation.pose(int(frame)).rotations
    rotations[:, 0] = matrix_to_quaternion(basis[:, :3, :3])
    locations = np.zeros((len(frames), simulation.rig.bone_count, 3))
    locations[:, 0] = basis[:, :3, 3]
    return PoseArrays(rotations, locations, np.ones(simulation.rig.bone_count, dtype=bool), 0)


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


def driven_mask(mapped: Retarget | None, count: int) -> np.ndarray:
    """(count,) bool: the pose bones the dog's motion poses, all of them without a map."""
    return mapped.driven >= 0 if mapped is not None else np.ones(count, dtype=bool)


def _use_quaternions(obj, mapped: Retarget | None) -> None:
    """The driven bones rotate by quaternion, which is what the dog's motion writes."""
    for bone, driven in zip(obj.pose.bones, driven_mask(mapped, len(obj.pose.bones))):
        if driven and bone.rotation_mode != "QUATERNION":
            bone.rotation_mode = "QUATERNION"


def rest(obj) -> None:
    try:
        mapped = retarget_of(obj)
    except MapError:
        mapped = None
    count = len(obj.pose.bones)
    apply_pose(obj, np.tile([1.0, 0.0, 0.0, 0.0], (count, 1)), np.zeros((count, 3)), driven_mask(mapped, count))


_reported: set[str] = set()     # the faults whose tracebacks the console has had


def failure(obj, exc: Exception) -> str:
    """The panel's line for a fault of ours; its traceback goes to the console, once."""
    detail = (str(exc).strip().splitlines() or [""])[0]
    line = f"{obj.name}: dog_gait failed ({type(exc).__name__}: {detail}); the console has the details"
    if line not in _reported:
        _reported.add(line)
        traceback.print_exception(exc)
    return line


def pose_frame(obj, scene, frame: int) -> Entry | None:
    """Pose the dog at scene ``frame`` from its cached simulation. Called from the frame handler
    and the settings' callbacks, it lets no exception out: a fault becomes the entry's error."""
    made = None
    try:
        made = entry(obj, scene)
        simulation = made.simulation
        # A map names the armature's own bones; without one, the armature must have the rig's.
        if simulation is not None and (made.retarget is not None or simulation.rig.bone_count == len(obj.pose.bones)):
            pose = pose_arrays(made.retarget, simulation, np.array([frame - made.start_frame]))
            apply_pose(obj, pose.rotations[0], pose.locations[0], pose.driven)
    except Exception as exc:
        error = failure(obj, exc)
        if made is None:
            made = Entry(signature=b"", simulation=None, error=error, start_frame=obj.dog_gait.start_frame, hurdles=[])
        made.simulation, made.error = None, error
        _entries[_key(obj)] = made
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
            failure(obj, exc)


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
    _retargets.clear()
    _reported.clear()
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
    _retargets.clear()
    _reported.clear()
