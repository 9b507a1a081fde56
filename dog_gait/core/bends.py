"""Slowing for bends (no bpy): a course whose gait is ``"auto"`` slows, along its path, into a
gait that takes a bend its own gait cannot follow, and speeds up again after it.

A gait follows no tighter than its ``tightest_radius`` (its gait file), nor tighter than its
stride turned by the turn control's most in a stride. For each stretch of the path that bends
tighter than the course's gait follows, the fastest of the gaits ``"auto"`` chooses from that
follows the stretch's tightest point runs over it, at the top of its Froude band (the speed at
which a dog would change up out of it). It begins ``ENTRY_STRIDES`` of the course's strides
before the stretch and ends ``EXIT_STRIDES`` of its own after it, back in the course's gait and
controls; stretches with too little room between them for the course's gait to come back and
settle are run as one, in the slowest gait either needs, and with a stop at the path's end the
dog stays in the slower gait where its own would have no stride to run before the stop. Each
change is a key at the instant the dog reaches its distance along the path, found by running
the course as keyed so far (a steered dog covers the same ground in the same time:
:mod:`.steering`). A bend no gait follows is refused, naming where, and so is one too soon
after a standing start to slow for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .course import AUTO, TURN_RANGE, Course, CourseError, hip_height
from .gait import G
from .path import make_path
from .simulation import Simulation
from .standing import STOP_STRIDES, start_end
from .steering import ground_travelled
from .tables import TargetError, gait_table
from .timeline import runs

ENTRY_STRIDES = 3.0     # of the course's strides before a bend: the slower gait's blend (a stride) and one to settle
EXIT_STRIDES = 2.0      # of the slower gait's strides after a bend before the course's gait comes back


@dataclass(frozen=True)
class _Pace:
    """A gait as a course may run it on a bend: its controls, stride and the tightest radius it follows."""

    gait: str
    alpha: float
    period: float
    stride: float           # m
    radius: float           # m, the tightest it follows


def slow_for_bends(course: Course) -> Course:
    """``course`` (at the engine's rate, its target resolved) with the keys that slow it into a
    gait that takes each bend of its path its own gait does not follow, if its gait is
    ``"auto"``, it has a path, and no keys or hurdles of its own (a hurdle course runs at one
    gait); otherwise as it is."""
    if course.data.get("gait") != AUTO or course.path is None or course.keys or course.hurdles:
        return course
    path = make_path(course.path)
    own = _pace(course, course.gait, course.alpha, course.period)
    slower = sorted((_slowed(course, name) for name, gait in course.gaits.items()
                     if name != course.gait and gait.kind == "cyclic" and gait.froude[1] > 0
                     and _froude_top(course, name) < own.stride / own.period),
                    key=lambda pace: -pace.stride / pace.period)
    bend = np.abs(path.curvature)
    stretches = []              # [first tight m, last tight m, the pace run over them]
    for first, last in runs(bend * own.radius > 1.0 + 1e-9):
        tightest = float(bend[first:last].max())
        pace = next((pace for pace in slower if tightest * pace.radius <= 1.0 + 1e-9), None)
        if pace is None:
            follows = min([own, *slower], key=lambda p: p.radius)
            raise CourseError(f"{course.source}: path: bends to a radius of {1.0 / tightest:.2f} m "
                              f"{path.s[first + int(np.argmax(bend[first:last]))]:.1f} m along it; of the gaits "
                              f'"{AUTO}" chooses, the {follows.gait} follows the tightest bends, no tighter than '
                              f"{follows.radius:.2f} m")
        tight = [float(path.s[first]), float(path.s[last - 1]), pace]
        # Too little room between two for the course's gait to come back and settle before the
        # slowing for the next: one stretch, in the slower gait either needs.
        if stretches and tight[0] - _back_at(stretches[-1]) < (ENTRY_STRIDES + 1.0) * own.stride:
            before = stretches.pop()
            tight = [before[0], tight[1], min(before[2], pace, key=lambda p: p.stride / p.period)]
        stretches.append(tight)
    # With a stop at the path's end, the course's gait comes back only if it has a stride to run
    # before the stop lets it go (and one to blend in): else the dog stays in the slower gait.
    room = (STOP_STRIDES + 2.0) * own.stride if course.finish is not None else 0.0
    keys = []
    for first, last, pace in stretches:
        # The slower gait blends in over a stride of its own: it must begin a stride before the bend.
        slowing = _reached(course, keys, first - ENTRY_STRIDES * own.stride, bend=first, latest=first - own.stride)
        if slowing is None:
            break
        keys.append({"time": slowing, "gait": pace.gait, "alpha": pace.alpha, "period": pace.period})
        back = _back_at((first, last, pace))
        if back > path.length - room:       # (past the path's end the dog runs on, or stops, in the slower gait)
            break
        instant = _reached(course, keys, back)
        if instant is None:
            break
        keys.append({"time": instant, "gait": course.gait, "alpha": course.alpha, "period": course.period})
    return replace(course, keys=tuple(keys))


def _back_at(stretch) -> float:
    """m along the path where the course's gait comes back after a stretch: ``EXIT_STRIDES`` of
    the slower gait's strides past its last tight point."""
    _, last, pace = stretch
    return last + EXIT_STRIDES * pace.stride


def _pace(course: Course, name: str, alpha: float, period: float) -> _Pace:
    stride = gait_table(course.rig, course.gaits, name, course.engine_rate).stride_at(alpha, period)
    return _Pace(gait=name, alpha=alpha, period=period, stride=stride,
                 radius=max(course.gaits[name].tightest_radius, stride / math.radians(TURN_RANGE[1])))


def _slowed(course: Course, name: str) -> _Pace:
    """The gait ``name`` at the top of its Froude band, or as near it as its table reaches."""
    table = gait_table(course.rig, course.gaits, name, course.engine_rate)
    speeds = table.speed
    top = float(np.clip(_froude_top(course, name), speeds.min() + 1e-6, speeds.max() - 1e-6))
    try:
        alpha, period = table.solve(speed=top, alpha=1.0, alpha_free=True)
    except TargetError:     # (between the grid's speeds, where the table's spline falls short)
        nearest = np.unravel_index(np.argmin(np.abs(speeds - top)), speeds.shape)
        alpha, period = float(table.alpha[nearest[0]]), float(table.period[nearest[1]])
    return _pace(course, name, alpha, period)


def _froude_top(course: Course, name: str) -> float:
    """m/s: the top of the gait ``name``'s Froude band (v^2 / (g h), h the rig's hip height)."""
    return math.sqrt(course.gaits[name].froude[1] * G * hip_height(course.rig))


def _reached(course: Course, keys: list, distance: float, bend: float | None = None,
             latest: float | None = None) -> float | None:
    """The instant (s) the dog, keyed by ``keys``, has run ``distance`` m along its path (as if it
    ran straight), None if it never does. With a standing start, no earlier than the start has
    its gait engaged; a dog that has run past ``latest`` m by then, too far to slow for the
    ``bend`` there, is a :class:`~.course.CourseError`."""
    run = Simulation(replace(course, keys=tuple(keys), path=None, finish=None), legs=False)
    travelled = ground_travelled(run.run())
    time = run.engine.time
    if travelled[-1] < distance:
        return None
    instant = float(np.interp(distance, travelled, time))
    if course.standing:
        engaged = start_end(time, run.engine.period)
        if instant < engaged:
            at = float(np.interp(engaged, time, travelled))
            if latest is not None and at > latest + 1e-9:
                raise CourseError(f"{course.source}: path: bends tighter than the {course.gait} follows {bend:.1f} m "
                                  f"along it, too soon after the standing start to slow for: the {course.gait} is up "
                                  f"to speed at {engaged:.2f} s, {at:.1f} m along it, and takes a stride to slow "
                                  f"(a straighter start lets it)")
            instant = engaged
    return instant
