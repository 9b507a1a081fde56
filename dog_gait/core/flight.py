"""The body's height through the ground and the air (no bpy): one curve in time for the supported
body, its pushes, its flights and its landings.

The centre of mass falls freely from take-off to touchdown (the paper's section 4.2.3); on the
ground the body stands where its legs put it, no higher than its planted legs reach. The two
meet in one least-squares curve over the whole course: close to the supported height, with the
centre of mass's squared vertical acceleration weighted by ``SMOOTHING_TIME`` ** 4, and exactly
a free fall in the air. So a push is spread over the steps before take-off and a landing over
the steps after touchdown, with no frame that drops and pops, and the curve is the same in time
at any sampling rate: a planned jump's landing is smoothed from the fall's own velocity at its
touchdown instant, so that it decelerates over the steps after it rather than in the step the
instant falls in. The flight's speed at take-off is whatever carries it from where the push
leaves it to where the landing takes it. A planned jump's fall reaches its landing height at its
touchdown instant, between frames, and its first frame down goes on from it, so that the jump's
size grows smoothly with its flight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solveh_banded

from .gait import G
from .timeline import runs

SMOOTHING_TIME = 0.12      # s; the centre of mass bends no faster than this allows [EST]
_FREE_FALL = 1e6           # weight, beside the smoothing's, that keeps a flight on its parabola
_PIN = 1e6                 # and that holds the curve to a bound where it binds
_MAX_PINS = 200            # rounds of binding points; each binds one more per run of violations
_STEPS_A_FRAME = 2         # and active-set steps after them, a frame, beyond those (each one feasible)
_SHORTEST_LANDING = 1e-3   # of a frame, the nearest a touchdown instant is taken to the first frame down
_UNSUPPORTED = 1e-6        # a flight frame's pull towards the supported height (only to be solvable)


def ballistic(position: np.ndarray, velocity: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(M, 3) free-fall positions ``tau`` (M,) seconds after leaving ``position`` at ``velocity``."""
    tau = np.asarray(tau)[:, None]
    return position + velocity * tau - 0.5 * np.array([0.0, 0.0, G]) * tau * tau


@dataclass(frozen=True)
class Fall:
    """A free fall under gravity: where the centre of mass is, and its velocity, at ``start`` (s)."""

    start: float
    place: np.ndarray      # (3,) m
    launch: np.ndarray     # (3,) m/s

    def position(self, t: np.ndarray) -> np.ndarray:
        """(M, 3) where it is at the instants ``t`` (M,), s."""
        return ballistic(self.place, self.launch, np.asarray(t) - self.start)

    def velocity(self, t: float) -> np.ndarray:
        """(3,) its velocity at the instant ``t``, s."""
        return self.launch - np.array([0.0, 0.0, G]) * (t - self.start)


@dataclass(frozen=True)
class Touchdown:
    """A planned landing between two frames: where the centre of mass is when the first paws land."""

    frame: int      # the first frame on the ground again, after two or more in the air
    at: float       # the instant, in frames: frame - 1 < at <= frame
    height: float   # m, the centre of mass's height then


def ballistic_fit(points: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The position and velocity at the first of ``points`` (M, 3), ``dt`` apart, of the free
    fall under gravity that comes closest to them all (least squares; M >= 2)."""
    tau = np.arange(len(points)) * dt
    fallen = points.copy()
    fallen[:, 2] += 0.5 * G * tau * tau
    design = np.stack([np.ones_like(tau), tau], axis=1)
    (position, velocity), *_ = np.linalg.lstsq(design, fallen, rcond=None)
    return position, velocity


def height_curve(supported, offset, flight, ceiling, floor, dt, touchdowns=()) -> np.ndarray:
    """(F,) the body origin's height: near ``supported`` (F,) on the ground and between
    ``floor`` and ``ceiling`` (F,) there (the ceiling first, where they cross), its centre of
    mass (``offset`` (F,) above it) in free fall through each run of ``flight`` frames, from
    the frame before it to the frame after, and smooth in time: the least-squares curve of
    the module's docstring. Each of ``touchdowns`` ends its flight's fall at its instant, at
    its height, the frame after on the ground, and the landing's acceleration smoothed there is
    the one from the fall's velocity at the instant, so that it cannot bend sharply between
    the two frames where their own second difference does not see it.
    Within the bounds it is the least-squares optimum (:func:`_bounded_least_squares`)."""
    F = len(supported)
    band, rhs = np.zeros((4, F)), np.zeros(F)
    on_ground = ~flight
    _add_rows(band, rhs, np.arange(F), np.ones((F, 1)), supported, np.where(on_ground, 1.0, _UNSUPPORTED))
    if F >= 3:           # (as any touchdown has: its last two frames in the air and its first down)
        centre = np.arange(1, F - 1)
        second = np.array([1.0, -2.0, 1.0])
        bend = offset[:-2] - 2.0 * offset[1:-1] + offset[2:]       # the offset's own second difference
        falls = flight[1:-1].copy()
        target, weight = np.where(falls, -G * dt * dt, 0.0), np.ones(F - 2)
        smooth = (SMOOTHING_TIME / dt) ** 4
        landings = []        # (first, coefficients, target, weight): each touchdown's own rows
        for touchdown in touchdowns:
            k = touchdown.frame - 2
            falls[k] = False
            exact = float(np.clip(touchdown.at - k, 1.0, 2.0))
            z = min(exact, 2.0 - _SHORTEST_LANDING)
            # Its first frame down is past the instant, d = 2 - z frames on: from the instant the
            # body goes on at the fall's velocity, less what the landing takes off it. That
            # acceleration, 2 r / d^2 with r the second difference across the instant less the
            # fall's share of it, is smoothed as any other over the first half of the d frames
            # it lasts (the first frame down's own row takes the second half).
            d = 2.0 - z
            target[k] = -0.5 * G * dt * dt * (4.0 * z - z * z - 2.0)
            weight[k] = 2.0 / d ** 3
            if k + 3 < F:
                # And at the first frame down its acceleration is from the instant to the frame
                # after (a second difference over steps d and 1), with the fall's place at the
                # instant in place of the frame before, which falls short of the landing: this
                # row takes the place of that frame's own.
                scale = 2.0 / (1.0 + d)
                coefficients = scale * np.array([(1.0 - z) / d, z / d, -1.0 - 1.0 / d, 1.0])
                falling = -scale / d * 0.5 * G * dt * dt * z * (z - 1.0)
                landings.append((k, coefficients, -falling - coefficients @ offset[k:k + 4], 0.5 * (1.0 + d) * smooth))
                weight[k + 1] = 0.0
            # The fall through its last two frames in the air, on to the instant z frames after
            # the first of them: their line, less g dt^2 z (z - 1) / 2.
            landings.append((k, np.array([1.0 - exact, exact]),
                             touchdown.height - 0.5 * G * dt * dt * exact * (1.0 - exact)
                             - (1.0 - exact) * offset[k] - exact * offset[k + 1], _FREE_FALL * (1.0 + smooth)))
        _add_rows(band, rhs, centre - 1, np.tile(second, (F - 2, 1)), target - bend,
                  np.where(falls, _FREE_FALL * (1.0 + smooth), weight * smooth))
        for k, coefficients, at, row_weight in landings:
            _add_rows(band, rhs, np.array([k]), coefficients[None, :], np.array([at]), np.array([row_weight]))
    # A landing's first frame down goes on from the fall, within the legs' reach or not (the
    # corrections after the leg IK bring the body to a paw it cannot reach): no bound holds it,
    # or the bound would stop the fall in the fraction of a frame after the instant.
    bounded = on_ground.copy()
    bounded[[touchdown.frame for touchdown in touchdowns]] = False
    low = np.where(bounded, np.minimum(floor, ceiling), -np.inf)
    high = np.where(bounded, ceiling, np.inf)
    return _exact_falls(_bounded_least_squares(band, rhs, low, high), offset, flight, dt)


def _bounded_least_squares(band, rhs, low, high) -> np.ndarray:
    """The least-squares problem (``band``, ``rhs``: :func:`_add_rows`'s normal equations) solved
    within ``low`` <= x <= ``high``: the constrained optimum, which moves continuously with its
    inputs. Bounds bind first a round at a time, the worst point of each run that crosses one (a
    start near the optimum in a few solves); from there the primal active-set method lets go, one
    at a time, of a bound that holds the curve towards itself rather than off, stepping only as
    far as the next bound it meets, so every step is feasible and no worse than the last."""
    pin = _PIN * band[-1].max()
    pinned, above = np.zeros(len(rhs), dtype=bool), np.zeros(len(rhs), dtype=bool)

    def solve():
        held = band.copy()
        held[-1] += np.where(pinned, pin, 0.0)
        return solveh_banded(held, rhs + np.where(pinned, pin * np.where(above, high, low), 0.0), check_finite=False)

    for _ in range(_MAX_PINS):
        curve = solve()
        excess = np.maximum(curve - high, low - curve)
        over = np.flatnonzero((excess > 1e-7) & ~pinned)
        if not over.size:
            break
        run = np.cumsum(np.r_[True, np.diff(over) > 1])
        worst = np.lexsort((-excess[over], run))
        chosen = over[worst[np.r_[True, np.diff(run[worst]) > 0]]]
        pinned[chosen] = True
        above[chosen] = curve[chosen] > high[chosen]
    curve = np.clip(curve, low, high)
    releasable = low < high
    tolerance = 1e-9 * band[-1]          # of a bound's force: rounding, at the point's own scale
    for _ in range(_MAX_PINS + _STEPS_A_FRAME * len(rhs)):
        target = solve()
        step = target - curve
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(step > 0.0, (high - curve) / step, (low - curve) / step)
        room = np.where(pinned | (step == 0.0), np.inf, np.maximum(room, 0.0))
        blocking = int(np.argmin(room))
        if room[blocking] < 1.0:
            curve = curve + room[blocking] * step
            pinned[blocking], above[blocking] = True, step[blocking] > 0.0
            continue
        curve = target
        # A bound's force on the curve: towards the inside where it holds the curve off it.
        force = (rhs - _banded_product(band, curve)) * np.where(above, 1.0, -1.0)
        wrong = np.flatnonzero(pinned & releasable & (force < -tolerance))
        if not wrong.size:
            break
        pinned[wrong[np.argmin(force[wrong] / band[-1][wrong])]] = False
    return np.clip(curve, low, high)


def _banded_product(band, x) -> np.ndarray:
    """The symmetric banded matrix ``band`` (``solveh_banded``'s upper form) times ``x``."""
    diagonal = len(band) - 1
    product = band[diagonal] * x
    for offset in range(1, diagonal + 1):
        upper = band[diagonal - offset, offset:]
        product[:-offset] += upper * x[offset:]
        product[offset:] += upper * x[:-offset]
    return product


def _add_rows(band, rhs, first, coefficients, targets, weights) -> None:
    """Add the rows ``weights`` * (``coefficients`` . x[first:first + L] - ``targets``)^2 to a
    least-squares problem in x, as its normal equations: ``band`` the upper bands of the
    symmetric matrix (``solveh_banded``'s form), ``rhs`` their right-hand side."""
    width = coefficients.shape[1]
    for a in range(width):
        np.add.at(rhs, first + a, weights * coefficients[:, a] * targets)
        for b in range(a, width):
            np.add.at(band[len(band) - 1 - (b - a)], first + b, weights * coefficients[:, a] * coefficients[:, b])


def _exact_falls(curve, offset, flight, dt):
    """``curve`` with each flight's frames put exactly on the free fall through its take-off
    frame and its first frame in the air (the least squares leaves them a hair off it)."""
    com = curve + offset
    for start, end in runs(flight):
        if start >= 1 and end - start >= 2:
            j = np.arange(2, end - start + 1)                  # frames start + 1 .. end - 1
            fall = com[start - 1] + j * (com[start] - com[start - 1]) - 0.5 * G * dt * dt * j * (j - 1)
            curve[start + 1:end] = fall - offset[start + 1:end]
    return curve
