"""The body off the ground (no bpy): the push that launches a flight, the free fall of the centre
of mass, and the landing that carries the fall's speed back into the supported body.

The body pushes off, in the last frames before take-off, with the vertical speed whose free fall
meets the supported height at the scheduled touchdown; the centre of mass then falls freely from
its take-off position and velocity (the paper's section 4.2.3), and the body turns about it at
its take-off rate; the touchdown ends it, and the difference in vertical speed is absorbed
before the next take-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gait import G
from .timeline import laid_out

LANDING_TIME = 0.03        # s; a landing is absorbed within ten of these, or before the next take-off


def ballistic(position: np.ndarray, velocity: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(M, 3) free-fall positions ``tau`` (M,) seconds after leaving ``position`` at ``velocity``."""
    tau = np.asarray(tau)[:, None]
    return position + velocity * tau - 0.5 * np.array([0.0, 0.0, G]) * tau * tau


@dataclass(frozen=True)
class Launch:
    """Flights as they leave the ground, each an entry of these (N,) arrays."""

    takeoff: np.ndarray   # the last frame on the ground
    start: np.ndarray     # the first frame in the air
    end: np.ndarray       # the touchdown frame
    lift: np.ndarray      # the centre of mass's height at take-off, m
    climb: np.ndarray     # and its vertical speed, m/s


@dataclass(frozen=True)
class Landings:
    """Flights as they meet the ground, each an entry of these (N,) arrays."""

    value: np.ndarray      # the fall's value at the touchdown frame
    step: np.ndarray       # and its last step into it
    touchdown: np.ndarray  # the touchdown frame
    settled: np.ndarray    # the frame by which the landing is absorbed


def ballistic_fit(points: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The position and velocity at the first of ``points`` (M, 3), ``dt`` apart, of the free
    fall under gravity that comes closest to them all (least squares; M >= 2)."""
    tau = np.arange(len(points)) * dt
    fallen = points.copy()
    fallen[:, 2] += 0.5 * G * tau * tau
    design = np.stack([np.ones_like(tau), tau], axis=1)
    (position, velocity), *_ = np.linalg.lstsq(design, fallen, rcond=None)
    return position, velocity


def fall(height, com_z, launch: Launch, dt):
    """The flights' free falls written into ``height`` (the centre of mass leaving as
    ``launch`` says); each one's value at its touchdown frame and its last step into it."""
    takeoff, start, end = launch.takeoff, launch.start, launch.end
    F = len(height)
    stop = np.minimum(end + 1, F)       # the touchdown frame too, to measure the landing's offset
    count = stop - start
    flight, step = laid_out(count)
    frames = start[flight] + step
    tau = (frames - takeoff[flight]) * dt
    air = launch.lift[flight] + launch.climb[flight] * tau - 0.5 * G * tau * tau - com_z[frames]
    inside = frames < end[flight]
    height[frames[inside]] = air[inside]
    last = np.cumsum(count) - 1
    return air[last], air[last] - np.where(count > 1, air[last - 1], height[takeoff])


def launch_bends(change, takeoff, first, chosen, dt):
    """The supported curve's bends over frames ``first``..``takeoff`` of the ``chosen`` flights
    (cubic Hermite, zero value and rate at the start, zero value at take-off) that make their
    take-off rates, the backward differences at ``takeoff``, grow by ``change``: (values,
    frames), the frames increasing."""
    length = np.where(chosen, takeoff - first, 0)
    single = length == 1
    many = np.flatnonzero(length >= 2)
    count = length[many] + 1
    run, step = laid_out(count)
    flight = many[run]
    u = step / length[flight]
    amplitude = change[flight] * length[flight] * dt / (1.0 - 1.0 / length[flight]) ** 2
    frames = np.r_[first[flight] + step, takeoff[single] - 1]
    values = np.r_[amplitude * (u ** 3 - u ** 2), -(change[single] * dt)]
    order = np.argsort(frames, kind="stable")
    return values[order], frames[order]


def absorb_landings(curve, original, landings: Landings, dt, floor):
    """Carry each flight's value and rate at touchdown into the supported ``curve`` and let the
    difference die away (cubic Hermite), so neither position nor velocity jumps. It is gone, with
    zero rate, by frame ``settled``, so the next take-off leaves with the gait's own velocity and
    one landing's error does not feed the next flight; and sooner, a harder landing, where a
    longer one would fold a planted leg below ``floor``. Measured on the ``original`` curve."""
    touchdown = landings.touchdown
    length = np.minimum(landings.settled, touchdown + int(np.ceil(10 * LANDING_TIME / dt))) - touchdown
    keep = length >= 1
    air_value, air_step, touchdown, length = landings.value[keep], landings.step[keep], touchdown[keep], length[keep]
    offset = air_value - original[touchdown]
    rate = (air_step - (original[touchdown + 1] - original[touchdown])) / dt
    pending = np.ones(len(touchdown), dtype=bool)
    while True:
        # Each landing at its current length: kept if short, or if no planted leg folds too far.
        count = length + 1
        landing, step = laid_out(count)
        u = step / length[landing]
        change = (offset[landing] * (2 * u ** 3 - 3 * u ** 2 + 1)
                  + rate[landing] * length[landing] * dt * (u ** 3 - 2 * u ** 2 + u))
        frames = touchdown[landing] + step
        low = original[frames] + change < np.minimum(floor[frames], original[frames] + offset[landing])
        folds = np.zeros(len(touchdown), dtype=bool)
        np.logical_or.at(folds, landing, low)
        shorten = pending & folds & (length > 2)
        if not shorten.any():
            break
        pending &= shorten
        length = np.where(shorten, length - 1, length)
    curve[frames] += change
