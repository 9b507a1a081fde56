"""Each dog's simulation, cached: built from the scene (:mod:`.scene`) when anything it depends on
has changed, kept otherwise, with the error line to show where it cannot be built."""

from __future__ import annotations

import traceback
from dataclasses import dataclass

from ..core.course import CourseError
from ..core.armature_pose import driven_mask
from ..core.gait import GaitError
from ..core.prepare import prepare
from ..core.retarget import MapError, Retarget
from ..core.rigspec import RigError
from ..core.simulation import Simulation
from .scene import _frame_range, _name_hurdles, _signature, build_course, clear_retargets, retarget_of


@dataclass
class Entry:
    signature: bytes
    simulation: Simulation | None
    error: str
    start_frame: int
    hurdles: list                    # [(object name, distance m)], in course order
    retarget: Retarget | None = None  # how the simulation drives a mapped armature


entries: dict[int, Entry] = {}


def key(obj) -> int:
    return obj.session_uid


def entry(obj, scene) -> Entry:
    """The dog's cached simulation, rebuilt if anything it depends on has changed."""
    signature = _signature(obj, scene)
    cached = entries.get(key(obj))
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
    entries[key(obj)] = made
    return made


_reported: set[str] = set()     # the faults whose tracebacks the console has had


def failure(obj, exc: Exception) -> str:
    """The panel's line for a fault of ours; its traceback goes to the console, once."""
    detail = (str(exc).strip().splitlines() or [""])[0]
    line = f"{obj.name}: dog_gait failed ({type(exc).__name__}: {detail}); the console has the details"
    if line not in _reported:
        _reported.add(line)
        traceback.print_exception(exc)
    return line


def _use_quaternions(obj, mapped: Retarget | None) -> None:
    """The driven bones rotate by quaternion, which is what the dog's motion writes."""
    for bone, driven in zip(obj.pose.bones, driven_mask(mapped, len(obj.pose.bones))):
        if driven and bone.rotation_mode != "QUATERNION":
            bone.rotation_mode = "QUATERNION"


def failed(obj, exc: Exception, made: Entry | None = None) -> Entry:
    """The dog's entry (``made``, or a new one) holding the line for a fault of ours, cached so
    that it is shown until something changes."""
    error = failure(obj, exc)
    if made is None:
        made = Entry(signature=b"", simulation=None, error=error, start_frame=obj.dog_gait.start_frame, hurdles=[])
    made.simulation, made.error = None, error
    entries[key(obj)] = made
    return made


def clear() -> None:
    """Forget every dog's simulation, retarget and reported fault (a file loaded, the add-on off)."""
    entries.clear()
    clear_retargets()
    _reported.clear()
