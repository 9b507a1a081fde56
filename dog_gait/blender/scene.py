"""What the scene says of a dog, gathered for the core: its rig and bone map, its settings and
their keyframes at the engine's samples, its hurdles as drawn, all turned into a course; and a
hash of all of it, so that the cache (:mod:`.cache`) knows when to simulate again."""

from __future__ import annotations

import hashlib
import math
import re

import bpy
import numpy as np

from ..core.course import (
    DURATION_RANGE, MAX_ENGINE_SAMPLES, MAX_FRAMES, PATH_POINTS, CourseError, parse_course, with_tracks)
from ..core.gait import GaitError, load_gaits
from ..core.path import PATH_GAP, make_path
from ..core.retarget import Armature, MapError, Retarget, retarget
from ..core.rigspec import RigError, load_rig
from ..core.skeleton import Skeleton
from .hurdle_build import drawn

ANIMATED = ("alpha", "period", "turn")   # the settings a keyframe may drive over time
HURDLE_SNAP = 1.0     # m: a hurdle's bar this near a Path stands across it at its nearest point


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


def path_points(obj):
    """(K, 2) the dog's Path curve on the ground, in its armature's space: the first spline of the
    curve as Blender evaluates it (modifiers, resolution), points closer than the core allows to
    the one before dropped, at most as many as a course takes; None without a Path. A curve
    that evaluates to nothing, or to a surface (a bevel or an extrusion), is a CourseError."""
    curve = obj.dog_gait.path
    if curve is None:
        return None
    evaluated = curve.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    try:
        if mesh is None or not len(mesh.vertices) or len(mesh.polygons):
            what = "is drawn as a surface (a bevel or an extrusion)" if mesh is not None and len(mesh.polygons) \
                else "has no points to follow"
            raise CourseError(f"{obj.name}: Path '{curve.name}' {what}: give the dog a plain curve")
        co = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", co)
        first = _first_run(mesh)
    finally:
        evaluated.to_mesh_clear()
    to_dog = np.array(obj.matrix_world.inverted() @ curve.matrix_world)
    points = (co.reshape(-1, 3)[first] @ to_dog[:3, :3].T + to_dog[:3, 3])[:, :2]
    # Points as close as the core refuses to the last one kept are dropped (a densely evaluated
    # curve has its points millimetres apart; plain floats: this runs on every frame change).
    kept, (x0, y0) = [0], points[0].tolist()
    for k, (x, y) in enumerate(points.tolist()):
        if math.hypot(x - x0, y - y0) >= PATH_GAP:
            kept.append(k)
            x0, y0 = x, y
    points = points[kept]
    if len(points) > PATH_POINTS[1]:
        points = points[np.unique(np.linspace(0, len(points) - 1, PATH_POINTS[1]).round().astype(int))]
    return points


def _first_run(mesh) -> np.ndarray:
    """The vertex indices of a curve's evaluated mesh along its first spline, in order: its
    vertices from the first on while each is joined to the one before."""
    edges = np.empty(len(mesh.edges) * 2, dtype=np.int64)
    mesh.edges.foreach_get("vertices", edges)
    pairs = np.sort(edges.reshape(-1, 2), axis=1)
    joined = np.zeros(len(mesh.vertices), dtype=bool)              # joined[k]: k - 1 to k
    consecutive = pairs[pairs[:, 1] == pairs[:, 0] + 1]
    joined[consecutive[:, 1]] = True
    breaks = np.flatnonzero(~joined[1:]) + 1
    return np.arange(breaks[0] if breaks.size else len(mesh.vertices))


def _tracks(obj, scene, course) -> dict:
    """The keyframed settings at each of the engine's samples of ``course`` (turn in degrees):
    their F-curves evaluated between frames, at the samples' times, so that a step keyed on a
    frame steps there and a smooth curve stays smooth."""
    start, _ = _frame_range(obj, scene)
    at = start + np.arange(course.engine_sample_count) * (course.fps / course.engine_rate)
    tracks = {}
    for name in ANIMATED:
        if name == "turn" and course.path is not None:
            continue                      # the path sets the turn
        fcurve = fcurve_for(obj, f"dog_gait.{name}")
        if fcurve is not None:
            values = np.array([fcurve.evaluate(frame) for frame in at])
            tracks[name] = _degrees(values) if name == "turn" else values
    return tracks


def _degrees(radians):
    """A turn in degrees from Blender's radians, to the float's own precision: Blender keeps the
    slider's ends, 45 degrees either way, as float32 radians, 45.0000017 degrees, which the
    course's range refused."""
    return np.round(np.degrees(radians), 5)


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
    digest.update(repr((s.rig, s.gait, s.engine_rate, s.start_frame, s.standing_start, s.stand_at_end,
                        scene.frame_end, scene.render.fps, scene.render.fps_base)).encode())
    digest.update(_map_digest(obj))
    for name in ANIMATED:
        # A keyframed value changes with the frame as it plays: its keys count instead.
        fcurve = fcurve_for(obj, f"dog_gait.{name}")
        digest.update(name.encode() + (_keys_of(fcurve) if fcurve else repr(getattr(s, name)).encode()))
    try:
        points = path_points(obj)
        digest.update(b"no path" if points is None else np.round(points, 6).tobytes())
    except CourseError as exc:                     # (build_course says it; the hash only has to change)
        digest.update(str(exc).encode())
    hurdles = sorted(hurdles_of(obj), key=lambda o: o.name)
    to_dog = obj.matrix_world.inverted()
    for hurdle in hurdles:
        centre, height, width = drawn(hurdle, to_dog @ hurdle.matrix_world)     # (where it stands counts on a path)
        digest.update(repr((hurdle.name, tuple(round(float(v), 6) for v in (*centre, height, width)))).encode())
    return digest.digest()


def _start(obj):
    """Where the dog's centre of mass starts, in its armature's space (its rest pose's)."""
    skeleton = Skeleton(rig_of(obj))
    return skeleton.centre_of_mass(skeleton.rest_pose())[0]


def hurdle_size(obj, hurdle, start=None, path=None) -> tuple[float, float, float]:
    """(distance, height, width) of a hurdle as drawn, in metres: how far along the dog's path
    its bar's centre stands, how high the bar's top is above the dog's ground and how long the bar
    is, measured in the dog's armature space from the bar itself (:func:`hurdle_build.drawn`),
    so that the hurdle's scale, rotation and parents count. ``start``: the dog's :func:`_start`,
    if the caller has it already; ``path``: its Path (core :class:`~..core.path.Path`), along
    which the distance is then measured, to the bar's nearest point on it."""
    centre, height, width = drawn(hurdle, obj.matrix_world.inverted() @ hurdle.matrix_world)
    if path is not None:
        along, offset = path.locate(centre[:2])
        if abs(offset) > HURDLE_SNAP:
            raise CourseError(f"{obj.name}: hurdle '{hurdle.name}' stands {abs(offset):.2f} m from the Path; a "
                              f"hurdle within {HURDLE_SNAP:g} m of it stands across it: move it nearer")
        return float(along), height, width
    return float((_start(obj) if start is None else start)[1] - centre[1]), height, width


def _ground_path(obj):
    """The dog's Path as the core's path (None without one, or with fewer than two points)."""
    return _path_through(path_points(obj))


def _path_through(points):
    """The core's path through a Path's ``points`` (None for none, or fewer than two)."""
    return None if points is None or len(points) < 2 else make_path(points)


def path_distance(obj, point) -> float:
    """How far along the dog's path a world ``point`` is: along its Path, at the nearest point,
    or without one along -Y of its armature from its start."""
    local = obj.matrix_world.inverted() @ point
    path = _ground_path(obj)
    if path is not None:
        return float(path.locate((local.x, local.y))[0])
    return float(_start(obj)[1] - local.y)


def path_point(obj, distance: float):
    """The world point on the ground ``distance`` along the dog's path, and the turn (radians,
    about world Z) that puts a hurdle square across it there."""
    from mathutils import Vector

    path = _ground_path(obj)
    if path is None:
        start = _start(obj)
        local, heading = Vector((float(start[0]), float(start[1]) - distance, 0.0)), 0.0
    else:
        at, heading = path.at(distance)
        local = Vector((float(at[0]), float(at[1]), 0.0))
    point = obj.matrix_world @ local
    return Vector((point.x, point.y, 0.0)), obj.matrix_world.to_euler().z + float(heading)


def build_course(obj, scene):
    """The dog's course in its armature's space: its settings, the frames from its start frame to
    the scene's end, its keyframed settings at the engine's samples, its Path if it has one, its
    standing start and finish if it has them, and its course collection's hurdles along its
    path (its Path, or -Y from where it stands).
    Returns (course, [(hurdle name, distance)])."""
    s = obj.dog_gait
    fps = scene.render.fps / scene.render.fps_base
    _check_frame_range(obj, scene, fps)
    start, end = _frame_range(obj, scene)
    rest_com = _start(obj)
    points = path_points(obj)
    path = _path_through(points)
    placed = sorted(((hurdle_size(obj, h, rest_com, path), h) for h in hurdles_of(obj)), key=lambda item: item[0])
    data = {"rig": s.rig or "labrador", "fps": fps, "engine_rate": s.engine_rate, "duration": (end - start) / fps,
            "gait": s.gait, "alpha": s.alpha, "period": s.period}
    if points is None:
        data.update(turn=float(_degrees(s.turn)), start={"position": [float(rest_com[0]), float(rest_com[1])],
                                                          "heading": 0.0})
    else:
        data["path"] = points.tolist()
    if s.standing_start:
        data["start"] = {**data.get("start", {}), "standing": True}
    if s.stand_at_end:
        data["finish"] = "stand"
    if placed:
        data["hurdles"] = [{"distance": round(distance, 6), "height": round(height, 6), "width": round(width, 6)}
                           for (distance, height, width), _ in placed]
    names = [h.name for _, h in placed]
    try:
        course = parse_course(data, source=obj.name, rig=rig_of(obj))
        tracks = _tracks(obj, scene, course)
        if tracks:
            course = with_tracks(course, at_samples=True, **tracks)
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
    rate = obj.dog_gait.engine_rate
    sampled = math.floor((MAX_ENGINE_SAMPLES - 1) / rate * fps + 1e-9)   # as many as the engine's samples allow
    if sampled < frames and end - start > sampled:
        raise CourseError(f"{obj.name}: from Start Frame {start} to the scene's End {end} is {duration:g} s; "
                          f"at an Engine Rate of {rate} a dog runs at most {sampled / fps:g} s: lower Engine "
                          f"Rate, set Start Frame {end - sampled} or later, or the scene's End {start + sampled} "
                          f"or earlier")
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


_retargets: dict[bytes, Retarget] = {}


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


def clear_retargets() -> None:
    _retargets.clear()
