"""A standing start and a stop (no bpy): how far the gait is engaged at each instant.

A dog standing square holds its gait's reference posture (each joint at its mean over the
stride) on four planted paws. ``engaged`` (0 standing, 1 the gait) scales each joint's motion
about that posture and the legs' twist, and stretches each paw's stance over a share
``1 - engaged (1 - duty)`` of its cycle, so that a slowly engaged gait keeps most paws down and
its swings short: each paw lifts off from the gait's own lift-off posture when its stance's
share shrinks to where it is in its cycle, and swings at the gait's own rate through a swing as
much shorter as its motion is smaller (the phase is each paw's own; no paw is dragged). Let go,
each swing ends on a touchdown and the paws stay down. The cadence slows with the square root of
``engaged``, so that a short swing still takes about the gait's own time; the speed over the
ground goes about as ``engaged`` to the power 1.5.

The start stands ``STAND_TIME`` and engages the gait over ``START_STRIDES`` strides; a stop lets
it go over ``STOP_STRIDES`` strides ending at the instant the dog is at rest, where its paws
stand wherever they last came down: each then steps, one at a time, onto its place in the
standing posture (``squaring_steps``), so that the dog stands square. Both eases are
quintic (smooth to their second derivative), and slow enough that a paw's point in its cycle
only moves on, at a steady period (a stop's ease is refused where the period changes in it,
:func:`~.prepare.resolve_stop`).
"""

from __future__ import annotations

import numpy as np

from .timeline import runs, smootherstep

STAND_TIME = 0.5        # s a standing start stands square before it moves [EST]
START_STRIDES = 2.5     # strides of the course's gait over which a standing start engages it [EST]
STOP_STRIDES = 3.0      # strides over which a stop lets the gait go, braking less sharply [EST]
SHORTEST_SWING = 0.1    # s: a swing of a barely engaged gait shorter than this is not taken [EST]
SQUARE_STEP = 0.25      # s each paw takes to step square once the dog is at rest [EST]
SQUARE_ORDER = (2, 3, 0, 1)   # the paws (PAW_ORDER) in the order they step: the hind pair under first
SQUARING = SQUARE_STEP * len(SQUARE_ORDER)   # s from coming to rest to standing square
FINISH_HOLD = SQUARING + 0.5  # s before the course's end a finish without a path comes to rest
STAND = "stand"         # the motion file's gait track while the dog stands


def start_end(time: np.ndarray, period: np.ndarray) -> float:
    """The instant (s) a standing start has the gait engaged fully: ``START_STRIDES`` strides at
    the period in effect (``period`` (F,) at ``time`` (F,)) when it starts to move."""
    return STAND_TIME + START_STRIDES * _at(time, period, STAND_TIME)


def stop_begins(time: np.ndarray, period: np.ndarray, stop: float) -> float:
    """The instant (s) a stop that brings the dog to rest at ``stop`` starts letting the gait go."""
    return stop - STOP_STRIDES * _at(time, period, stop)


def _at(time: np.ndarray, values: np.ndarray, instant: float) -> float:
    """``values`` (F,) at the first of ``time`` (F,) at or after ``instant`` (the last after the end)."""
    return float(values[min(int(np.searchsorted(time, instant - 1e-9)), len(time) - 1)])


def engagement(time: np.ndarray, period: np.ndarray, standing: bool, stop: float | None) -> np.ndarray | None:
    """(F,) how far the gait is engaged at each instant of ``time`` for a course that starts
    ``standing`` and comes to rest at ``stop`` (s, None for none); None for a course with
    neither (the gait fully engaged throughout)."""
    if not standing and stop is None:
        return None
    engaged = np.ones(len(time))
    if standing:
        ends = start_end(time, period)
        engaged *= smootherstep((time - STAND_TIME) / (ends - STAND_TIME))
    if stop is not None:
        begins = stop_begins(time, period, stop)
        engaged *= 1.0 - smootherstep((time - begins) / (stop - begins))
    return engaged


def stance_shifts(phase: np.ndarray, offsets: np.ndarray, duty: np.ndarray, engaged: np.ndarray) -> np.ndarray:
    """(M, 4) the phase shift that puts each paw at the point of its gait's cycle where it is
    at ``engaged`` (M,): at ``phase`` (M,), a paw ``offsets`` (4,) into its cycle, whose stance
    is ``duty`` (4,) of it, is that far through a stance stretched to ``1 - engaged (1 - duty)``
    or through the swing that is left; 0 where the gait is fully engaged."""
    local = np.mod(phase[:, None] - offsets[None, :], 1.0)
    share = 1.0 - engaged[:, None] * (1.0 - duty[None, :])
    standing = local < share
    through_stance = local * duty / share
    swing_left = np.maximum(1.0 - share, 1e-12)
    through_swing = duty + (local - share) * (1.0 - duty) / swing_left
    shifted = np.where(standing, through_stance, through_swing) - local
    return np.where(engaged[:, None] >= 1.0, 0.0, shifted)


def _start_phases(count: int = 2001):
    """(u, phase): a standing start's phase (strides) at each share ``u`` of its ease."""
    u = np.linspace(0.0, 1.0, count)
    rate = np.sqrt(smootherstep(u)) * START_STRIDES        # strides of phase per unit of u
    return u, np.r_[0.0, np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(u))]


_EASE, _EASED_PHASE = _start_phases()
START_PHASE = float(_EASED_PHASE[-1])     # strides of phase a standing start has run when engaged


def time_at_phase(phase: float, period: float) -> float:
    """The instant (s) at which a standing start run at a steady ``period`` has run ``phase``
    strides of its gait (its cadence slows with the gait: ``START_PHASE`` by the time it is
    fully engaged)."""
    if phase >= START_PHASE:
        return STAND_TIME + START_STRIDES * period + (phase - START_PHASE) * period
    return STAND_TIME + START_STRIDES * period * float(np.interp(phase, _EASED_PHASE, _EASE))


def short_swings(stance: np.ndarray, engaged: np.ndarray, dt: float) -> np.ndarray:
    """(F, 4) bool: the samples of each swing, at ``dt`` s a sample, that ``stance`` (F, 4) makes
    shorter than ``SHORTEST_SWING`` while the gait is not fully engaged (``engaged`` (F,)): the
    barely engaged gait's first and last swings are short in time too, and a swing of a sample or
    two flicked the paw up (6 mm in one sample at a pace); such a paw stays down instead."""
    out = np.zeros_like(stance)
    for paw in range(stance.shape[1]):
        for first, end in runs(~stance[:, paw]):
            if (end - first) * dt < SHORTEST_SWING - 1e-9 and (engaged[first:end] < 1.0).any():
                out[first:end, paw] = True
    return out


def squaring_steps(time: np.ndarray, engaged: np.ndarray):
    """(swinging (F, 4) bool, progress (F, 4)) the paws' steps onto their standing places after
    a stop: from the first instant of ``time`` at which the gait is let go (``engaged`` back to
    0 after it was engaged), each paw in ``SQUARE_ORDER`` swings for ``SQUARE_STEP`` s in turn,
    ``progress`` running through its swing; None for a course that does not stop."""
    moved = np.maximum.accumulate(engaged > 0.0)
    stopped = np.flatnonzero(moved & (engaged <= 0.0))
    if not stopped.size:
        return None
    rest = time[stopped[0]]
    swinging, progress = np.zeros((len(time), 4), dtype=bool), np.zeros((len(time), 4))
    for n, paw in enumerate(SQUARE_ORDER):
        through = (time - rest - n * SQUARE_STEP) / SQUARE_STEP
        swinging[:, paw] = (through > 0.0) & (through < 1.0)
        progress[:, paw] = np.where(swinging[:, paw], through, 0.0)
    return swinging, progress


def still_frames(gait: np.ndarray, standing: bool, stops: bool) -> np.ndarray:
    """(2,) the motion file's ``start_stop`` from its ``gait`` track (F,): the last frame a
    standing start stands on before it moves, and the first of the frames a finish stands on to
    the end; -1 for a course without one."""
    still = gait == STAND
    moves = int(np.argmin(still)) - 1 if standing and not still.all() else -1
    rests = len(still) - int(np.argmin(still[::-1])) if stops and not still.all() else -1
    return np.array([moves, rests], dtype=np.int64)
