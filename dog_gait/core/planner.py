"""Motion selection for hurdle courses, the paper's figure 2 (no bpy).

Four phases per hurdle: normal running; stride adjustment, so that the dog's take-off step lands
exactly at the ideal distance before the bar; a jump sized to the hurdle; landing and a return to
the free stride. The jump's size comes from a lookup table of jumps measured by running the
engine (clearance of the whole body, skin radii included, over a bar at each distance), and the
adjusted stride from the gait's stride table, both inverted by interpolation. Because the
adjusted approach changes the jump a little, each hurdle's plan is run and measured, and its
take-off point and flight corrected until the bar sits in the span the body clears with
``MARGIN`` to spare (at most ``PASSES`` runs). A zone is aimed past its take-off point by what
the course's last zone of as many strides fell short by, so that between close hurdles most
are planned in one pass (beside the run that finds the zone); and a hurdle's runs stop
``SETTLING`` past the last instant they are read at, not at the course's end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .course import JUMP_APPROACH, CourseError, jump_end as latest_jump_end
from .names import HIND, paws_of
from .simulation import Simulation
from .standing import START_PHASE, start_end, time_at_phase
from .timeline import runs
from .tables import (
    FLIGHTS, PROFILE_DISTANCES, GaitTable, JumpTable, TargetError, clearance_profile, gait_table, jump_key, jump_table)

MARGIN = 0.03               # m of clear air over the bar for the whole body, skin included
ALLOWANCE = 0.07            # m the adjusted approach may cost a jump against the table's free one
LOWEST_AIM = 0.15           # m: even a low bar gets a jump with a clear span wide enough to aim at
ZONE_STRIDES = 3            # the adjustment zone is this many strides where there is room,
FEWEST_STRIDES = 1          # and at least this many between close hurdles
PASSES = 8
PERIOD_SEARCH = 25       # periods tried, across the gait's, for a stride its free period does not reach
                         # (so the period nearest the free speed's is found to 1/24 of the gait's range)
RUN_ON = 1.0                # s the course must go on after a hurdle's landing, to measure the jump by
APPROACHES = JUMP_APPROACH
SETTLING = 3.0              # s: a run cut short of the course's end is the whole course's up to this much
                            # before its own end (to 1e-12 m: the body's height, one least-squares
                            # curve over the run, feels its end about 2.4 s back), so a hurdle's runs end
                            # this much after the last instant they are read at
APPROACH_SHARE = 0.5        # of the free speed: the least a hurdle's unplanned run is assumed to reach
                            # it at when cut short (one that falls short is run on to the end)
HURDLE_SPEED = 3.0          # m/s: the least speed over the ground a hurdle jump flies at, so that the
                            # whole body passes over the bar while the dog is in the air [EST]


class PlanError(CourseError):
    """A hurdle course that cannot be run; the message names the hurdle and the limit."""


@dataclass(frozen=True)
class Approach:
    """How the dog runs at every hurdle of a course: its free stride, the tables that adjust the
    stride and size the jump, the speed it flies at, and the line it runs along."""

    strides: GaitTable      # the approach gait's stride table
    free: float             # m, its free stride
    jumps: JumpTable        # the jumps from this approach
    air: float              # m/s over the ground in the air
    start: np.ndarray       # (2,) where the course starts, m
    direction: np.ndarray   # (2,) the unit vector it runs along


def flight_for(table: JumpTable, height: float) -> float | None:
    """The shortest flight whose clearance is ``height`` plus the margin (None if none is)."""
    wanted = height + MARGIN
    if wanted > table.clearance.max():
        return None
    above = np.flatnonzero(table.clearance >= wanted)[0]
    if above == 0:
        return float(table.flight[0])
    f0, f1 = table.flight[above - 1], table.flight[above]
    c0, c1 = table.clearance[above - 1], table.clearance[above]
    return float(f0 + (wanted - c0) * (f1 - f0) / (c1 - c0))


def highest(table: JumpTable) -> float:
    """The highest bar this dog is sure to clear from an adjusted approach."""
    return float(table.clearance.max() - MARGIN - ALLOWANCE)


def plan(course):
    """The course with the keys that run its hurdles: stride adjustments and sized jumps, planned
    at the engine's rate (its runs' frames are the engine's samples)."""
    asked, course = course, course.at_engine_rate()
    if course.gait not in APPROACHES:
        raise PlanError(f"{course.source}: gait: a hurdle course needs a {' or '.join(APPROACHES)} approach, "
                        f"not a {course.gait}")
    strides = gait_table(course.rig, course.gaits, course.gait, course.engine_rate)
    free = strides.stride_at(course.alpha, course.period)
    air = max(free / course.period, HURDLE_SPEED)
    jumps = jump_table(course, 1.0, air)
    approach = Approach(strides=strides, free=free, jumps=jumps, air=air,
                        start=np.asarray(course.start_position, dtype=float), direction=course.direction)
    if course.standing:
        _check_up_to_speed(course)
    for i, hurdle in enumerate(course.hurdles):
        if hurdle["height"] > highest(jumps):
            raise PlanError(f"{course.source}: hurdles[{i}]: height {hurdle['height']:g} m is more than this dog "
                            f"clears at a {course.gait} (up to {highest(jumps):.2f} m)")
    # A zone aimed by a carried shortfall takes off a little elsewhere in the bar's clear span
    # than its own passes would put it, and so lands a little earlier or later, and its stride
    # is another: where that leaves a later hurdle too close, or a stride out of the gait's
    # reach, the course is planned again without carrying them, as it was before they were.
    keys = _plan_hurdles(course, approach, carry=True)
    if keys is None:
        keys = _plan_hurdles(course, approach, carry=False)
    return replace(asked, keys=tuple(keys))


def _plan_hurdles(course, approach: Approach, carry: bool) -> list | None:
    """The keys that run the course's hurdles, one after another, each zone aimed by the
    shortfall of the last zone of as many strides (without ``carry``, by its own passes alone);
    None where, carrying them, a hurdle planned after one was refused."""
    keys, shortfalls = [], {}
    for i in range(len(course.hurdles)):
        # (A hurdle too close to the previous landing is refused once the dog's steps after it
        # are known, with the least gap the first of them sets.)
        try:
            keys, shortfalls = _plan_hurdle(course, keys, i, approach, shortfalls)
        except PlanError:
            if shortfalls:
                return None
            raise
        shortfalls = shortfalls if carry else {}
    return keys


@dataclass(frozen=True)
class StandingStart:
    """A standing start, as a first hurdle's adjustment zone when no zone of steady strides fits
    between it and the hurdle: it covers ``deficit`` strides less ground than as many steady
    strides of the same length, by the time its phase has run ``START_PHASE`` strides."""

    engaged: int            # the first sample with the gait fully engaged
    deficit: float          # strides


def _check_up_to_speed(course) -> None:
    """Refuse a standing hurdle course that ends before its start is up to speed."""
    time = np.arange(course.frame_count) / course.fps
    ends = start_end(time, course.controls()[2])
    if int(np.searchsorted(time, ends - 1e-9)) >= len(time):
        raise PlanError(f"{course.source}: hurdles: the course ends at {time[-1]:.2f} s, before its standing "
                        f"start is up to speed ({ends:.2f} s)")


def _standing_start(motion, along, free: float) -> StandingStart:
    """The standing start of ``motion``, the course run unplanned, its centre of mass ``along``
    (F,) m the course's direction, in a gait of ``free`` m strides."""
    engine = motion.engine
    engaged = int(np.searchsorted(engine.time, start_end(engine.time, engine.period) - 1e-9))
    strides = float(engine.joints.phase[engaged])
    return StandingStart(engaged=engaged, deficit=strides - float(along[engaged] - along[0]) / free)


def _too_close(course, i: int, needs: float, left: float) -> PlanError:
    """The refusal of hurdle ``i``, too close to the previous landing (or the start) for the
    stride adjustment, which ``needs`` m before the step the jump leaves from where ``left`` m
    are left: with the least gap (or distance from the start) that the adjustment needs, a bound,
    rounded up (and what is left rounded down, so that the two never read the same)."""
    where, hurdle = f"{course.source}: hurdles[{i}]", course.hurdles[i]
    before = "the previous landing" if i else "the start"
    short = needs - left
    if i:
        gap = hurdle["distance"] - course.hurdles[i - 1]["distance"] + short
        shortest = f"hurdles less than {_up(gap):.2f} m apart are too close for this {course.gait}"
    else:
        shortest = (f"a first hurdle less than {_up(hurdle['distance'] + short):.2f} m from the start is too close "
                    f"for this {course.gait}")
    return PlanError(f"{where}: too close to {before} to adjust for: the stride adjustment needs {_up(needs):.2f} m "
                     f"before the step it takes off from, {math.floor(left * 100) / 100:.2f} m are left; {shortest}")


def _up(metres: float) -> float:
    """``metres`` rounded up to the centimetre."""
    return math.ceil(metres * 100 - 1e-9) / 100


def _plan_hurdle(course, keys, i: int, approach: Approach, shortfalls: dict):
    """Keys for one more hurdle: an alpha change at the first hind step of the adjustment zone
    that fits a whole number of strides to the take-off point, the jump, and the free alpha
    after it. Each pass runs the plan and measures its jump as it really comes out of the
    adjusted approach: how high the body clears a bar at each distance, and where it takes off;
    the flight and the stride are corrected until the bar sits at the jump's best distance with
    the margin over it. After a standing start (the first hurdle's, on a course with one), the
    zone's steady strides begin once the gait is engaged; where none fit, the start is the zone:
    its alpha and period are the adjusted ones from the first instant, and the jump is asked for
    once it is engaged.

    A zone's strides, measured on the dog running unplanned, do not say exactly where a jump at
    their end takes off: the stride changes over the zone's first steps, and the take-off falls
    on a hind touchdown of the adjusted strides. So each zone is aimed past its take-off point by
    ``shortfalls[count]``, m: how far the take-off fell short of the zone's end on the course's
    last hurdle with a zone of ``count`` strides (none for the first, which its passes correct),
    and the shortfalls with this hurdle's are returned beside the keys. Among close hurdles,
    whose zones are alike, most are then planned in one pass."""
    fps, period = course.fps, course.period
    where, hurdle = f"{course.source}: hurdles[{i}]", course.hurdles[i]
    strides, free, jumps, air = approach.strides, approach.free, approach.jumps, approach.air
    start, direction = approach.start, approach.direction
    # Aim higher than needed: the adjusted approach changes the jump a little.
    flight = flight_for(jumps, max(hurdle["height"] + ALLOWANCE, LOWEST_AIM)) or float(FLIGHTS[-1])
    ideal = hurdle["distance"] - jumps.at(flight, "takeoff")
    # The course as it runs unplanned, far enough to pass the hurdle by a stride: cut short where
    # that is sure to be, else run to its end (where the hurdle is out of reach, the end tells).
    if keys:
        since = keys[-1]["time"]                    # the free stride is back after the previous jump
    else:
        time = np.arange(course.frame_count) / fps
        since = start_end(time, np.full(len(time), period)) if course.standing else 0.0
    ahead = hurdle["distance"] - (course.hurdles[i - 1]["distance"] if i else 0.0) + 2.0 * free
    motion, along, read = _unplanned(course, keys, since + ahead / (APPROACH_SHARE * free / period), start,
                                     direction)
    if read < len(along) and along[read - 1] < hurdle["distance"] + free:
        motion, along, read = _unplanned(course, keys, course.duration, start, direction)
    along = along[:read]
    hind = list(paws_of(HIND))
    stance = motion.engine.joints.stance[:read, hind]
    steps = np.flatnonzero((stance[1:] & ~stance[:-1]).any(axis=1)) + 1
    standing = _standing_start(motion, along, free) if i == 0 and course.standing else None
    # The zone starts at the last hind step that leaves at least three strides to go, after the
    # previous jump has landed; between close hurdles, at the first that leaves one.
    settled = motion.engine.joints.jump_spans[-1][1] if len(motion.engine.joints.jump_spans) else 0
    settled = max(settled, standing.engaged) if standing is not None else settled
    if along[-1] < ideal:
        raise _beyond_reach(where, hurdle, along[-1], course)
    gather_distance = jumps.at(flight, "gather_distance")    # the zone ends that much past the take-off point
    step = ideal + gather_distance                            # where the hind step the jump leaves from lands
    candidates = steps[(steps >= settled) & (along[steps] <= step - FEWEST_STRIDES * free + 1e-9)]
    from_start = standing is not None and not candidates.size
    if not candidates.size and not from_start:
        # (The first hind step after the landing comes later than the zone's start can be.)
        later = steps[steps >= settled]
        left = step - (along[later[0]] if later.size else along[-1])
        raise _too_close(course, i, FEWEST_STRIDES * free, left)
    if from_start:
        first, count = 0, None          # (its count is the first pass's, below)
    else:
        roomy = candidates[along[candidates] <= step - ZONE_STRIDES * free + 1e-9]
        first = int(roomy[-1] if roomy.size else candidates[0])
        count = _stride_count(strides, step - along[first], free, period)
    shortfall = 0.0 if from_start else shortfalls.get(count, 0.0)
    planned = ideal             # the take-off point as planned, before the passes move it

    t0 = first / fps
    if keys and t0 <= keys[-1]["time"] + 1e-9:
        # A zone starting on the sample the previous jump ends on, before the key that would put
        # the free stride back a sample later: that key is not needed (the zone's sets the stride).
        keys = keys[:-1]
    distances = PROFILE_DISTANCES
    wanted = hurdle["height"] + MARGIN
    missed, last_moved = None, 0.0      # how far the last pass's take-off missed, and the step that followed
    switched = False                    # whether a short zone's count has changed once already
    for _ in range(PASSES):
        step = ideal + gather_distance + shortfall
        if from_start:
            nearest = _start_count(strides, step - along[0], free, period, standing.deficit, where, hurdle)
            if count is None:
                count = nearest
            elif _switches(count, nearest, switched, strides, (step - along[0]) / (count - standing.deficit), free,
                           period):
                count, switched, missed = nearest, True, None
            stride = (step - along[0]) / (count - standing.deficit)
        else:
            if count < ZONE_STRIDES:      # a short zone: its take-off point moved, so may its count
                nearest = _stride_count(strides, step - along[first], free, period)
                if _switches(count, nearest, switched, strides, (step - along[first]) / count, free, period):
                    count, switched, missed = nearest, True, None
                    if count in shortfalls:     # its own shortfall stands for what the other's passes moved
                        ideal, shortfall = planned, shortfalls[count]
                        step = ideal + gather_distance + shortfall
            stride = (step - along[first]) / count
        alpha, adjusted = _controls_for(strides, stride, free / period, period, where)
        asked_at = time_at_phase(count - 0.25, adjusted) if from_start else t0 + (count - 0.25) * adjusted
        trial = keys + [{"time": t0, "alpha": alpha, "period": adjusted},
                        {"time": asked_at, "jump": jump_key(flight, 1.0, air)}]
        # Cut short: read up to the latest the jump may end.
        simulation = Simulation(_cut(_trial(course, trial), latest_jump_end(course, trial[-1]) + SETTLING))
        spans = simulation.engine.joints.jump_spans
        if len(spans) < sum("jump" in key for key in keys) + 1:
            reach = _unplanned(course, keys, course.duration, start, direction)[1][-1]
            raise _beyond_reach(where, hurdle, reach, course)
        jump_start, jump_end = spans[-1]
        motion = simulation.run()
        at = (motion["com"][jump_start, :2] - start) @ direction
        profile = clearance_profile(motion, jump_start, direction, distances)
        bar = hurdle["distance"] - at
        if jump_end + RUN_ON * course.fps > course.frame_count:
            raise PlanError(f"{where}: the course ends {(course.frame_count - jump_end) / course.fps:.2f} s after "
                            f"this hurdle's landing; it needs {RUN_ON:g} s to run on")
        profile = np.where(np.isfinite(profile), profile, 0.0)
        clear = float(np.interp(bar, distances, profile))
        if clear >= wanted:
            break
        # The take-off falls on one of the engine's samples: it can be put no closer than the
        # ground the dog covers in one, so a bar is aimed at only where the body clears it over
        # that much, ``window`` of the profile's distances (a narrower clear span swung the
        # take-off from sample to sample), and ``held`` is the most it clears over such a span.
        window = min(len(distances), int(np.ceil(free / period / fps / (distances[1] - distances[0]))) + 1)
        held = float(np.lib.stride_tricks.sliding_window_view(profile, window).min(axis=1).max())
        middle = clear_middle(profile >= wanted, distances, bar, window)
        if middle is not None:  # move the take-off so that the bar falls mid-way over a clear span
            miss = (hurdle["distance"] - middle) - at
            moved = float(np.clip(miss, -0.3 * free, 0.3 * free))          # a step at a time, no skipped step
            if missed is not None and np.sign(missed) != np.sign(miss):
                # The last pass missed the other way: a jump that gathers, or not, moves the
                # take-off by more than the zone moved, so step back at most half as far.
                moved = float(np.sign(miss)) * min(abs(miss), 0.5 * abs(last_moved))
            ideal += moved
            missed, last_moved = miss, moved
        else:                  # fly longer by what the clearance lacks (the table's slope)
            flight = float(np.clip(flight + (wanted - held) / jumps.slope(flight) + 0.01, FLIGHTS[0], FLIGHTS[-1]))
            missed = None      # (another jump: its take-off is not the last one's)
    else:
        raise PlanError(f"{where}: no jump from this approach clears {hurdle['height']:g} m with "
                        f"{MARGIN:g} m to spare (best {held - MARGIN:.2f} m)")
    after = jump_end / fps + 1.0 / fps
    if not from_start:
        shortfalls = {**shortfalls, count: shortfall + ideal - planned}
    return trial + [{"time": after, "alpha": course.alpha, "period": course.period}], shortfalls


def _stride_count(strides, zone, free, period) -> int:
    """How many strides a zone of ``zone`` m is run in: as many as fit it nearest the free
    stride, at least ``ZONE_STRIDES`` where there is room for them; in a short zone, the whole
    number nearer the free stride whose stride the gait's table reaches (:func:`_controls_for`),
    else the other."""
    if zone >= ZONE_STRIDES * free - 1e-9:
        return max(ZONE_STRIDES, int(round(zone / free)))
    counts = sorted({max(FEWEST_STRIDES, int(np.floor(zone / free))), max(FEWEST_STRIDES, int(np.ceil(zone / free)))},
                    key=lambda n: abs(zone / n - free))
    return next((n for n in counts if _reaches(strides, zone / n, free, period)), counts[0])


def _switches(count: int, nearest: int, switched: bool, strides, stride, free, period) -> bool:
    """Whether a short zone (or a standing start that is one) changes its ``count`` of strides
    to the ``nearest`` its moved take-off point has: once only while the count it has still
    reaches (``stride``, at its count). A count changed back and forth swung the take-off from
    one count's reach to the other's, past the bar each time."""
    return nearest != count and not (switched and _reaches(strides, stride, free, period))


def _reaches(strides, stride, free, period) -> bool:
    """Whether the gait's table reaches ``stride`` for an adjustment zone (:func:`_controls_for`)."""
    return _adjusted(strides, stride, free / period, period) is not None


def _start_count(strides, zone, free, period, deficit: float, where, hurdle) -> int:
    """How many strides of phase a standing start that is its first hurdle's zone runs, ``zone``
    m to the step the jump leaves from: the whole number nearest the free stride whose stride
    the gait's table reaches, with the jump asked for (a quarter stride before that step) once
    the gait is engaged."""
    fewest = int(np.ceil(START_PHASE + 0.25 - 1e-9))
    nearest = max(fewest, int(round(zone / free + deficit)))
    counts = {fewest, nearest, nearest + 1, max(fewest, nearest - 1)}
    for n in sorted(counts, key=lambda n: abs(zone / (n - deficit) - free)):
        if _reaches(strides, zone / (n - deficit), free, period):
            return n
    # (A bound from this pass's zone: the hurdle itself, when it falls short by less than a centimetre.)
    least = max(math.ceil((hurdle["distance"] + (fewest - deficit) * float(strides.stride.min()) - zone) * 100) / 100,
                hurdle["distance"] + 0.01)
    raise PlanError(f"{where}: distance {hurdle['distance']:g} m is too close to the standing start: the "
                    f"{strides.gait} is up to speed {fewest} strides in, which at its shortest stride takes it "
                    f"past the step this jump leaves from; a first hurdle at least {least:.2f} m from the start")


def _beyond_reach(where, hurdle, reach, course):
    return PlanError(f"{where}: distance {hurdle['distance']:g} m is out of reach: the dog runs {reach:.1f} m in "
                     f"the course's {course.duration:g} s, and must take off before the bar, land and run on "
                     f"{RUN_ON:g} s after it")


def _trial(course, keys):
    """The course with these keys and no hurdles, so that it runs as it is, unplanned."""
    return replace(course, keys=tuple(keys), hurdles=())


def _cut(course, until: float):
    """The course (at the engine's rate) ending at ``until`` s, if that is before its end."""
    if until >= course.duration:
        return course
    count = replace(course, duration=until).frame_count
    return replace(course, duration=(count - 1) / course.fps,
                   tracks={name: values[:count] for name, values in course.tracks.items()})


def _unplanned(course, keys, until: float, start, direction):
    """The course with these keys run unplanned (its body placed, its legs not solved) to
    ``until`` s and on for ``SETTLING`` (or to its end): (the run, its centre of mass ``along`` the
    course's direction from its ``start``, m, at each sample, how many of them are the whole
    course's)."""
    trial = _cut(_trial(course, keys), until + SETTLING)
    motion = Simulation(trial, legs=False)
    along = (_com_track(motion) - start) @ direction
    cut_short = trial.duration < course.duration
    return motion, along, len(along) - int(round(SETTLING * course.fps)) if cut_short else len(along)


def _controls_for(strides, stride, speed, period, where):
    """(alpha, period) for an adjusted stride (:func:`_adjusted`); one out of the gait's reach is
    a :class:`PlanError` naming the strides it reaches."""
    found = _adjusted(strides, stride, speed, period)
    if found is not None:
        return found
    periods = np.linspace(strides.period[0], strides.period[-1], PERIOD_SEARCH)
    reach = [strides.stride_at(a, p) for a in (strides.alpha[0], strides.alpha[-1]) for p in periods]
    raise PlanError(f"{where}: the stride adjustment needs a stride of {stride:.3f} m, out of reach for the "
                    f"{strides.gait} at any of its periods ({strides.period[0]:g}-{strides.period[-1]:g} s): "
                    f"reachable {min(reach):.3f}-{max(reach):.3f} m")


def _adjusted(strides, stride, speed, period):
    """(alpha, period) for an adjusted stride, or None if the gait's table does not reach it: at
    the free running speed if the gait's periods allow it (the jump that follows depends on the
    approach speed), else at the free period, else at the period nearest the free speed's at
    which the gait's alphas reach it (a longer or shorter period changes the stride too: a
    gallop's suspension carries it further)."""
    try:
        return strides.solve(stride=stride, speed=speed)
    except TargetError:
        pass
    nearest = float(np.clip(stride / speed, strides.period[0], strides.period[-1]))
    periods = np.linspace(strides.period[0], strides.period[-1], PERIOD_SEARCH)
    for candidate in [period, *sorted(np.r_[nearest, periods], key=lambda p: abs(p - nearest))]:
        try:
            return strides.solve(stride=stride, period=float(candidate))
        except TargetError:
            continue
    return None


def clear_middle(clear: np.ndarray, distances: np.ndarray, bar: float, fewest: int = 1) -> float | None:
    """Of the spans of ``distances`` where the body clears the bar (``clear``), the middle of the
    one nearest the bar's distance ``bar`` (None without any): the body can clear a bar in two
    spans, over its forehand and over its hindquarters, and aiming at the middle of both would
    swing the take-off from one to the other. Spans of fewer than ``fewest`` distances are not
    aimed at: the take-off cannot be put that close."""
    spans = [(first, last) for first, last in runs(clear) if last - first >= fewest]
    if not spans:
        return None
    middles = [0.5 * (distances[first] + distances[last - 1]) for first, last in spans]
    return min(middles, key=lambda middle: abs(middle - bar))


def _com_track(simulation):
    return simulation.run()["com"][:, :2]
