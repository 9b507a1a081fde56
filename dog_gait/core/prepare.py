"""From what a course asks for to what the engine runs (no bpy): the stage between the course
file and the simulation.

A course file may ask for results rather than controls: a ``target`` stride or speed, jumps of a
``height`` or a ``length``, ``hurdles`` to clear, a ``path`` to follow (:mod:`.steering` gives its
turn over time). :func:`prepare` turns them into controls, keys
and flights through the lookup tables (the paper's section 4.2.1) and the hurdle planner (its
figure 2), checking each against the engine's own runs, and returns a course that is
:attr:`~.course.Course.resolved`: the only kind :class:`~.simulation.Simulation` takes.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.interpolate import PchipInterpolator

from .bends import slow_for_bends
from .course import (
    JUMP_SPEED_RANGE, MAX_ENGINE_SAMPLES, Course, CourseError, check_jumps, engine_samples, length_speed)
from .path import make_path
from .planner import plan
from .simulation import Simulation
from .standing import FINISH_HOLD, SQUARING, start_end, stop_begins
from .steering import steer
from .tables import TargetError, bar_clearances, gait_table, jump_size, jump_table

SIZE_TOLERANCE = 0.002      # of the wanted size: how close a jump sized by length or height must come
SIZE_PASSES = 4
STOP_TOLERANCE = 0.1        # m from the path's end that a finish's centre of mass may come to rest
STOP_PASSES = 6
STOP_SHARE = 0.35           # of the ground the gait covers over a stop's ease, about what the ease covers


def prepare(course: Course) -> Course:
    """The course, resolved: its target turned into alpha and period, its jumps' flights and
    speeds found for the heights and lengths asked for, its hurdles planned into keys. A course
    that asks for none of these is returned as it is. Anything out of reach is a
    :class:`~.course.CourseError` naming the field and the reachable range. It is resolved at the
    engine's rate, as the engine runs it, so that it resolves the same at any frame rate."""
    if course.resolved:
        return course
    resolved = _resolve(course.at_engine_rate())
    steered = {"turn": resolved.sample_tracks["turn"]} if course.path is not None else {}
    return replace(course, alpha=resolved.alpha, period=resolved.period, target=None, keys=resolved.keys,
                   sample_tracks={**course.sample_tracks, **steered}, stop=resolved.stop)


def _resolve(course: Course) -> Course:
    course = resolve_target(course)
    course = _first_flights(course)
    check_jumps(course)
    course = slow_for_bends(course)
    if course.hurdles:
        course = _as_if_straight(plan, course)
    if any({"length", "height"} & set(key["jump"]) for key in course.keys if "jump" in key):
        course = _as_if_straight(size_jumps, course)
    if course.finish is not None:
        course = resolve_stop(course)
    if course.path is not None:
        course = steer(course)
        if course.hurdles:
            _check_bars(course)
    return course


def _as_if_straight(resolve, course: Course) -> Course:
    """``resolve`` (the planner, the jump sizing) run on ``course`` as if its path ran straight
    and on past its end: the dog steered along it covers the same ground in the same time (its
    centre of mass keeps to the path), so the keys it gives hold on the path, and a finish's
    stop is found once the rest is resolved (:func:`resolve_stop`); both are put back."""
    return replace(resolve(_straight(course)), path=course.path, finish=course.finish)


def _straight(course: Course) -> Course:
    """The course with no path and no finish."""
    return replace(course, path=None, finish=None)


def resolve_stop(course: Course, explain: bool = True) -> Course:
    """The course (at the engine's rate) with its finish's ``stop``: the instant the dog comes to
    rest, ``FINISH_HOLD`` before the course's end or, with a path, where the centre of mass
    comes to rest within ``STOP_TOLERANCE`` of the path's end, found on the course run as if its
    path ran straight (steered along it, the dog covers the same ground in the same time). The
    stop must come after the standing start and the last jump, and within the course."""
    time = np.arange(course.frame_count) / course.fps
    gait, _, period, _, _ = course.controls()
    straight = _straight(course)
    # Run once, as if straight and on past the end: where the dog reaches and where it lands.
    unstopped = Simulation(straight, legs=False) if course.path is not None or any(
        "jump" in key for key in straight.keys) else None
    if course.path is None:
        stop = course.duration - FINISH_HOLD
    else:
        length = make_path(course.path).length
        motion = unstopped.run()
        along = (motion["com"][:, :2] - np.asarray(course.start_position)) @ course.direction
        if along[-1] < length:
            raise CourseError(f"{course.source}: finish: the dog runs {along[-1]:.1f} m of the path's {length:.1f} m "
                              f"in the course's {course.duration:g} s; it cannot stop at the path's end"
                              f"{_least_duration(course, length - along[-1]) if explain else ''}")
        reaches = float(np.interp(length, along, time))     # (a track that runs on only moves forward)
        speed = float(np.gradient(along, time)[int(np.searchsorted(time, reaches))])
        # A first guess: the stop's ease covers about a third of the ground the gait would.
        stop = reaches + (1.0 - STOP_SHARE) * (reaches - stop_begins(time, period, reaches))
        for _ in range(STOP_PASSES):
            stop = min(stop, course.duration)
            rest = Simulation(replace(straight, stop=stop), legs=False).run()["com"][-1, :2]
            miss = length - float((rest - np.asarray(course.start_position)) @ course.direction)
            if abs(miss) <= STOP_TOLERANCE:
                break
            stop += miss / max(speed, 1e-3)
        else:
            least = _least_duration(course, miss) if explain and miss > 0 else ""
            raise CourseError(f"{course.source}: finish: the dog comes to rest {abs(miss):.2f} m "
                              f"{'short of' if miss > 0 else 'past'} the path's end"
                              f"{least or '; a longer course lets it stop there'}")
    spans = unstopped.engine.joints.jump_spans if unstopped is not None else np.zeros((0, 2))
    _check_stop(course, spans, time, gait, period, stop)
    return replace(course, stop=stop)


def _least_duration(course: Course, short: float) -> str:
    """'; a course of at least X s lets it' for a course with a path and a finish that ends
    before the dog can stop at the path's end, ``short`` m of the way still to run: the course
    resolved again, longer by the time that takes and the stop's own, tells when the dog comes
    to rest and stands square. Empty where that does not tell (a course whose controls are
    given per frame, one that would be longer than a course may be, or one that still cannot
    stop: that is not explained again, so nothing runs more than twice)."""
    if course.tracks or course.sample_tracks:
        return ""
    speed = max(float(gait_table(course.rig, course.gaits, course.gait, course.engine_rate).speed_at(
        course.alpha, course.period)), 0.1)
    duration = course.duration + 2.0 * short / speed + 3.0 * FINISH_HOLD
    if engine_samples(duration, course.engine_rate) > MAX_ENGINE_SAMPLES:
        return ""           # (longer than any course runs: no help)
    try:
        stop = resolve_stop(replace(course, duration=duration), explain=False).stop
    except CourseError:
        return ""
    return f"; a course of at least {math.ceil((stop + SQUARING) * 100) / 100:.2f} s lets it"


def _check_stop(course: Course, spans, time, gait, period, stop: float) -> None:
    """Refuse a stop that begins before the course does, before its standing start has ended
    or before its last jump has landed (``spans``, the jumps' first and end samples), or that
    leaves the dog no time to step square."""
    begins = stop_begins(time, period, stop)
    where = f"{course.source}: finish"
    if stop + SQUARING > course.duration + 1e-9:
        raise CourseError(f"{where}: the dog comes to rest at {stop:.2f} s and steps square until "
                          f"{stop + SQUARING:.2f} s, after the course's {course.duration:.2f} s; a course of at least "
                          f"{math.ceil((stop + SQUARING) * 100) / 100:.2f} s lets it")
    moving = start_end(time, period) if course.standing else 0.0
    if begins < moving - 1e-9:
        after = f"the standing start has ended ({moving:.2f} s)" if course.standing else "the course begins"
        raise CourseError(f"{where}: the stop would begin at {begins:.2f} s, before {after}: it takes "
                          f"{stop - begins:.2f} s, to rest at {stop:.2f} s; a longer course leaves room for it")
    if len(spans):
        landed = float(spans[-1][1]) / course.fps
        if begins < landed - 1e-9:
            raise CourseError(f"{where}: the stop would begin at {begins:.2f} s, before the last jump has landed "
                              f"({landed:.2f} s); a path running on further after it leaves room to stop")
    easing = time >= begins - 1e-9
    if len(set(gait[easing])) > 1 or np.ptp(period[easing]) > 1e-9:
        # (Its ease is as long as strides at the period at the stop: a longer one within it would let
        # the stance's share grow faster than a paw's phase runs, and drag it back.)
        raise CourseError(f"{where}: the gait or its period changes after {begins:.2f} s, when the stop begins "
                          f"(it rests at {stop:.2f} s): keep them steady from then on")


def _check_bars(course: Course) -> None:
    """Refuse a path whose hurdles, planned as if it ran straight, the steered dog does not clear."""
    clear = bar_clearances(Simulation(course).run())
    for i in np.flatnonzero(clear < 0.0):
        miss = "goes round it" if np.isinf(clear[i]) else f"touches it ({-clear[i] * 100:.1f} cm into the bar)"
        raise CourseError(f"{course.source}: hurdles[{i}]: along this path the dog {miss}; put it where the path "
                          f"runs straighter")


def resolve_target(course: Course) -> Course:
    """The course with its target ``{"stride", "speed"}`` turned into alpha and period from the
    gait's table: a stride sets alpha, a speed the period (stride / speed when both are given),
    and alpha as well where the period alone does not reach it and the course leaves alpha free."""
    if course.target is None:
        return course
    try:
        # A speed alone sets alpha too where the period cannot reach it, unless the course gives alpha.
        alpha, period = gait_table(course.rig, course.gaits, course.gait, course.engine_rate).solve(
            stride=course.target["stride"], speed=course.target["speed"], alpha=course.alpha, period=course.period,
            alpha_free="alpha" not in course.data)
    except TargetError as exc:
        raise CourseError(f"{course.source}: target: {exc}") from None
    return replace(course, alpha=alpha, period=period, target=None)


def _first_flights(course: Course) -> Course:
    """The course with each jump sized by a height or a length given its first flight from the
    jump table of its approach (the gait and controls in effect when it is asked for) and, where
    the length sets the speed, that speed: what :func:`size_jumps` starts from."""
    keys = list(course.keys)
    for n, approach in course.jump_approaches():
        jump = dict(keys[n]["jump"])
        where = f"keys[{n}].jump"

        def fail(field, problem):
            raise CourseError(f"{course.source}: {field}: {problem}")

        if jump["flight"] is None:
            table = jump_table(approach, jump["alpha"],
                               None if jump.get("length_sets") == "speed" else jump.get("speed"))
            field, name = ("apex", "height") if "height" in jump else ("length", "length")
            try:
                jump["flight"] = table.flight_giving(field, jump[name])
            except TargetError as exc:
                fail(f"{where}.{name}", f"{exc} for a jump at alpha {jump['alpha']:g} from a {approach.gait} at "
                                        f"alpha {approach.alpha:g}, period {approach.period:g} s")
        if jump.get("length_sets") == "speed":
            jump["speed"] = length_speed(jump["length"], jump["flight"], f"{where}.length", fail)
        keys[n] = {**keys[n], "jump": jump}
    return replace(course, keys=tuple(keys))


def size_jumps(course: Course) -> Course:
    """The course with each jump that asks for a height or a length given the flight and the
    speed that achieve it. The table's inverse is the first guess; the jump as it comes out of
    its own approach (the hind step it leaves from, where that paw was planted) then corrects it,
    the flight through the table's slope and the speed in proportion, until each size is within
    ``SIZE_TOLERANCE``."""
    keys = [dict(key, jump=dict(key["jump"])) if "jump" in key else key for key in course.keys]
    jump_keys = [key for key in keys if "jump" in key]
    sized = [(n, key["jump"]) for n, key in enumerate(jump_keys) if {"length", "height"} & set(key["jump"])]
    # The tables the first flights came from (_first_flights): at the speed asked for, or at the
    # approach's, from the gait and controls its keys set.
    approaches = [approach for _, approach in course.jump_approaches()]
    tables = {n: jump_table(approaches[n], jump["alpha"],
                            None if jump.get("length_sets") == "speed" else jump.get("speed"))
              for n, jump in sized}
    for _ in range(SIZE_PASSES):
        motion = Simulation(replace(course, keys=tuple(keys))).run()
        worst = 0.0
        for n, jump in sized:
            length, apex = jump_size(motion, n)
            if "height" in jump:
                worst = max(worst, abs(apex - jump["height"]) / jump["height"])
                slope = PchipInterpolator(tables[n].flight, tables[n].apex).derivative()(jump["flight"])
                jump["flight"] = float(np.clip(jump["flight"] + (jump["height"] - apex) / max(slope, 1e-3),
                                               tables[n].flight[0], tables[n].flight[-1]))
            if "length" in jump:
                worst = max(worst, abs(length - jump["length"]) / jump["length"])
                if jump["length_sets"] == "flight":
                    jump["flight"] = float(np.clip(jump["flight"] * jump["length"] / length,
                                                   tables[n].flight[0], tables[n].flight[-1]))
                else:
                    jump["speed"] = float(np.clip(jump["speed"] * jump["length"] / length, *JUMP_SPEED_RANGE))
        if worst <= SIZE_TOLERANCE:
            break
    return replace(course, keys=tuple(keys))

