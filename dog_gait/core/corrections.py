"""Corrections after the leg IK (no bpy): the IK moves the limbs and so, a little, the centre of
mass, and where the body is out of a planted leg's reach it leaves the paw short. These move the
body back onto each flight's parabola, and over the ground to the paws, and solve the legs again."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .legs import LegSolve, LegSolveEach
from .placement import Placement
from .timeline import runs, smoothstep

LANDING_TIME = 0.03         # s; a flight's correction eases out over ten of these after its landing
_FLIGHT_PASSES = 8
_FLIGHT_TOLERANCE = 1e-7   # m
_SHIFT_GAIN = (0.5, 1.5)   # the range trusted of a body shift's effect on the centre of mass
_CURVE_PASSES = 4
_CURVE_TOLERANCE = 1e-5    # m
_REACH_PASSES = 3
_REACH_TOLERANCE = 1e-5    # m a planted paw may be left short of where it touched down
_REACH_EASE = 0.1          # s over which a body moved into a planted leg's reach eases in and out


class FlightFrames(NamedTuple):
    """The frames the flights' corrections move, flight after flight, each flight's run-up,
    take-off, time in the air and landing in order. A frame moves by ``weights`` times the shift
    of its ``sources`` (a place in these lists) plus ``slopes`` times the change from that to
    its ``neighbours``' shift; a frame moved in full is its own source, with no slope. ``flights``
    numbers each frame's flight."""

    frames: np.ndarray
    weights: np.ndarray
    sources: np.ndarray
    slopes: np.ndarray
    neighbours: np.ndarray
    flights: np.ndarray

    @property
    def full(self) -> np.ndarray:
        """Which of them move in full: the take-off frames and the flights."""
        return self.weights >= 1.0

    def subset(self, entries: np.ndarray) -> FlightFrames:
        """Those of ``entries`` (a mask; whole flights), their sources and neighbours renumbered."""
        renumbered = np.cumsum(entries) - 1
        return FlightFrames(self.frames[entries], self.weights[entries], renumbered[self.sources[entries]],
                            self.slopes[entries], renumbered[self.neighbours[entries]], self.flights[entries])


def flight_frames(placement: Placement, fps: float) -> FlightFrames | None:
    """The frames each flight's correction moves. The two take-off frames and the flight move in
    full; the run-up before them eases in and the landing after them eases out (gone before the
    next take-off, so that flights stay independent), from the shift of the nearest full frame,
    its source, and the rate the shift changes at there, towards the full frame next to it (its
    neighbour): a cubic that meets the full frames' shifts in value and rate, so the body's
    speed does not step where the easing meets them (a step that would grow with the rate the
    engine samples at). None without flights."""
    fade = max(2, int(np.ceil(10 * LANDING_TIME * fps)))
    flights = np.array([(start, end) for start, end in runs(placement.flight) if start >= 3])
    if not flights.size:
        return None
    takeoff, end = flights[:, 0] - 2, flights[:, 1]
    # Frames after each flight to ease out over: ``fade``, or where the next take-off is nearer,
    # the first half of the frames before it (the next flight eases in over the rest), so that
    # each easing ends at rest, not cut short; the last flight's, over ``fade`` as far as the
    # course goes (nothing follows it to meet).
    landing = np.clip(np.minimum(fade, np.r_[(takeoff[1:] - end[:-1]) // 2, len(placement.flight) - end[-1]]), 0, None)
    lead = np.minimum(np.maximum(np.r_[0, end[:-1] + landing[:-1]], takeoff - fade), takeoff)
    # Each flight's frames run from its lead's first to its landing's last.
    length = end + landing - lead
    first = np.r_[0, np.cumsum(length)[:-1]]                  # each flight's place in the lists
    flight = np.repeat(np.arange(len(flights)), length)
    frames = lead[flight] + np.arange(length.sum()) - first[flight]
    before, after = frames < takeoff[flight], frames >= end[flight]
    # In from nothing at rest to the first take-off frame's shift and rate; out from the last
    # flight frame's to nothing at rest (Hermite's cubic, u along the easing).
    run_up = (takeoff - lead + 1)[flight]
    run_out = np.r_[np.maximum(landing[:-1], 1), fade][flight]
    u = np.where(before, (frames - lead[flight] + 1) / run_up, np.clip((frames - end[flight] + 1) / run_out, 0.0, 1.0))
    weights = np.where(before, smoothstep(u), np.where(after, 1.0 - smoothstep(u), 1.0))
    slopes = np.where(before, (u ** 3 - u ** 2) * run_up, np.where(after, -(u - 2 * u ** 2 + u ** 3) * run_out, 0.0))
    indices = np.arange(len(frames))
    sources = np.where(before, (first + takeoff - lead)[flight],
                       np.where(after, (first + end - 1 - lead)[flight], indices))
    neighbours = np.where(before, sources + 1, np.where(after, sources - 1, indices))
    return FlightFrames(frames, weights, sources, slopes, neighbours, flight)


def keep_flights_ballistic(solve: LegSolve, flights: FlightFrames, planned, solve_eased=True):
    """The leg IK moves the limbs and so, a little, the centre of mass: shift the body so that
    the centre of mass, as last solved, is where the plan puts it (``planned``) at
    the two take-off frames and through the flight; so it leaves with the planned velocity
    and flies the planned parabola to the planned touchdown. The IK after a shift moves the
    limbs again (a planted leg keeps part of its mass back), so this repeats, for all flights
    at once, each frame's shift scaled by how far the last one moved its centre of mass,
    until each flight's shift is negligible. The frames that ease in and out take their share of
    their flight's whole shift once, at the end: nothing is measured on them (and without
    ``solve_eased`` they are only moved, to be solved later)."""
    moved, weight, source, slope, neighbour, flight = flights
    full = flights.full
    core, planned, flight = moved[full], planned[full], np.unique(flight[full], return_inverse=True)[1]
    com = solve.com[core]
    total = np.zeros((len(core), 3))     # the body's shift so far at each of the core frames
    best = np.full(flight.max(initial=-1) + 1, np.inf)
    kept = (solve.state(core), total.copy())
    gain = np.ones((len(core), 3))
    for n in range(_FLIGHT_PASSES + 1):
        shift = planned - com
        off = np.zeros(len(best))
        np.maximum.at(off, flight, np.abs(shift).max(axis=1))
        # The legs' lifts can make the passes wander: each flight keeps its closest pass, and one
        # within the tolerance is done (so that a flight's shift does not depend on how the
        # others converge, nor an early flight on what comes after it).
        better = (off < best)[flight]
        best = np.minimum(best, off)
        if better.any():
            for array, values in zip(kept[0], solve.state(core[better])):
                array[better] = values
            kept[1][better] = total[better]
        going = best[flight] >= _FLIGHT_TOLERANCE
        if not going.any() or n == _FLIGHT_PASSES:
            break
        step = shift / gain
        # Frames already where they belong need no new IK.
        needed = np.flatnonzero(going & (np.abs(step).max(axis=1) > 0.1 * _FLIGHT_TOLERANCE))
        before = com[needed]
        com[needed] = solve.shift(core[needed], step[needed])
        total[needed] += step[needed]
        gain[needed] = _shift_gain(before, com[needed], step[needed], gain[needed], _FLIGHT_TOLERANCE)
    state, total = kept
    solve.state(core, state)
    # Each easing frame's source and neighbour are core frames: their places among them.
    eased = ~full
    place = np.cumsum(full) - 1
    at, next_to = total[place[source[eased]]], total[place[neighbour[eased]]]
    step = at * weight[eased, None] + (next_to - at) * slope[eased, None]
    needed = np.abs(step).max(axis=1) > 0.1 * _FLIGHT_TOLERANCE
    if needed.any():
        solve.shift(moved[eased][needed], step[needed], solve=solve_eased)


def keep_planted_paws_in_reach(solve: LegSolve, flights: FlightFrames | None, planned, fps: float):
    """Where the placement puts the body out of a planted leg's reach (a joint at its limit),
    the IK leaves the paw short of where it touched down, and it would slide: move the body
    over the ground by the planted paws' shortfall there, eased in and out over the frames
    around, and solve the legs again. A flight's take-off and time in the air move together,
    and its planned parabola (``planned``, at ``flights``' frames) with them, kept to again."""
    F = len(solve.angles)
    ease = max(2, int(round(_REACH_EASE * fps)))
    number = np.zeros(F, dtype=int)                  # each frame's flight, from 1
    place = np.full(F, -1)                           # and its place in ``planned``
    if flights is not None:
        core = np.flatnonzero(flights.full)
        place[flights.frames[core]] = core
        for n, (start, end) in enumerate(runs(place >= 0)):
            number[start:end] = n + 1
    frames = np.arange(F)
    for _ in range(_REACH_PASSES):
        off = np.abs(solve.short).max(axis=2) > _REACH_TOLERANCE             # (F, 4)
        short = np.flatnonzero(off.any(axis=1))
        if not short.size:
            return
        weight, step = np.zeros(F), np.zeros((F, 3))
        # The frames furthest short first: a flight moves as a whole, by the most that any of
        # its frames is short, and a frame eased towards two takes the nearer one's step.
        shortfalls = [solve.short[frame][off[frame]].mean(axis=0) * (1.0, 1.0, 0.0) for frame in short]
        for n in np.argsort([-np.linalg.norm(shortfall) for shortfall in shortfalls], kind="stable"):
            frame, shortfall = short[n], shortfalls[n]
            span = np.flatnonzero(number == number[frame]) if number[frame] else np.array([frame])
            distance = np.maximum(span[0] - frames, frames - span[-1]).clip(0)
            eased = np.where((number > 0) & (number != number[frame]), 0.0,
                             1.0 - smoothstep(distance / (ease + 1)))
            nearer = eased > weight
            weight[nearer], step[nearer] = eased[nearer], eased[nearer, None] * shortfall
        moved = np.flatnonzero(weight > 0.0)
        solve.shift(moved, step[moved])
        carried = moved[place[moved] >= 0]
        if carried.size:
            planned[place[carried]] += step[carried]
            # Those flights, with the frames that ease into and out of them, kept to again.
            entries = np.isin(number[flights.frames[flights.sources]], number[carried])
            keep_flights_ballistic(solve, flights.subset(entries), planned[entries])


def keep_on_curve(solve: LegSolveEach, wanted: np.ndarray) -> None:
    """Move the body at every frame of ``solve`` so that its centre of mass, as the legs are
    solved there, is at ``wanted`` (F, 3), the legs solved again after each move, a frame's
    shift scaled by how far its last one moved the centre of mass, until each frame is within
    ``_CURVE_TOLERANCE`` of it (or the passes run out)."""
    com = solve.com.copy()
    gain = np.ones_like(wanted)
    for _ in range(_CURVE_PASSES):
        going = np.flatnonzero(np.abs(wanted - com).max(axis=1) > _CURVE_TOLERANCE)
        if not going.size:
            return
        step = (wanted[going] - com[going]) / gain[going]
        before = com[going]
        com[going] = solve.move_body(going, step)
        gain[going] = _shift_gain(before, com[going], step, gain[going], _CURVE_TOLERANCE)


def _shift_gain(before, after, step, gain, tolerance):
    """(N, 3) how far a body shift of ``step`` (N, 3) moved the centre of mass, from ``before`` to
    ``after``, per coordinate, within ``_SHIFT_GAIN``, where the step was larger than
    ``tolerance`` to measure it by; elsewhere ``gain`` as it was."""
    measured = np.abs(step) > tolerance
    response = np.divide(after - before, step, out=np.ones_like(step), where=measured)
    return np.where(measured, np.clip(response, *_SHIFT_GAIN), gain)
