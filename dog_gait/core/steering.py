"""Steering along a course's path (no bpy): the turn control over time that keeps the dog on it.

The paper's third control, the turning angle, is the only way the dog turns: the planted legs
untwist and turn the body over the paws (:mod:`.placement`), so on a curve the planted paws stay
where they are and the root is never rotated. A course with a ``path`` is resolved into a turn
track, one value per engine sample, that puts the centre of mass's ground track on the path.

The steering model is the heading the planted legs give the placement
(:func:`~.placement.heading_steps`): each planted leg's untwist turns the body, and a leg's
twist is in proportion to the turn at each sample (the gait's, a jump's push and landing
blending out of it and back, a standing start's or a stop's engaged share), so one run with a
unit turn everywhere gives, through the legs' twists and stances, those steps' response to any
turn: in a jump's push less turning as its twist blends out, in a flight the turning rate it
took off with (the joints' transient limiter, which clips a twist changing faster than the
gait's own, is its only departure from them). On a curve the centre of mass moves a little
off that heading: the placement turns the body about its planted paws, points the pelvis
along the path and bends the paws' paths onto it. How far its direction leads the heading per
degree of turn comes from the unit-turn run against one with no turn (the gait's own sway held
out), following the turn averaged over a stride as the placement's curve does. A direction
off by an angle moves the centre of mass sideways at its speed times that angle; in a
flight it flies on along the line it took off on, so the track to follow is the path with each
flight's stretch replaced by the chord between its take-off and its touchdown. (The landing,
whose track eases from the flight's line back onto the heading, is modelled only as far as the
unit-turn run's lead after a touchdown holds it.)

The first guess is the smooth least-squares turn that keeps the centre of mass on that track
under the model linearised about the track itself (the dog on it, heading along it). Each pass
then runs the course, measures the centre of mass's sideways offset from the track (outside
flights), and corrects the turn by the smooth least-squares change that removes it under the
model linearised about that pass (Gauss-Newton). The turn's rate is penalised
(``SMOOTHING``), so that the legs' twist does not jerk. The runs measure: a pass that comes out
worse than the best is tried again at half the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.sparse import bmat, block_diag, coo_matrix, csr_matrix, diags, eye
from scipy.sparse.linalg import spsolve

from .course import TURN_RANGE, Course, CourseError
from .path import Path, heading_of, make_path
from .placement import heading_steps
from .simulation import Simulation
from .standing import STAND
from .timeline import before, in_flights, last_index, runs

PASSES = 8              # runs of the course at most to steer it
TOLERANCE = 0.005       # m: a pass whose centre of mass stays this close to the path is the last
SMOOTHING = 1.0e-6      # m^2 s^2 per (degree a stride)^2 a sample: the penalty on the turn's rate of change
TIGHTEST_TURN = TURN_RANGE[1]   # degrees a stride the turn control reaches
STRAY = 0.25            # m: a course whose best pass strays further than this from its path is refused
_MIN_SPEED = 0.05       # m/s: slower than this the body's sideways motion is not modelled


def steer(course: Course) -> Course:
    """``course`` (at the engine's rate, with a path) with its turn given at every sample so that
    it follows its path: its sample track ``turn``. A path that bends tighter than the gait in
    effect there can follow, or along which the best pass still strays more than ``STRAY`` (a
    long course's small drifts add up: a trot along a gentle serpentine keeps within 22 mm for 4
    minutes, 83 mm for 10), is a :class:`~.course.CourseError` naming where."""
    path = make_path(course.path)
    dt = 1.0 / course.fps

    def run(turn):
        # The body placed, its legs not solved: the centre of mass's track comes out within a
        # tenth of a millimetre of the solved one's, at about half the cost.
        steered = replace(course, sample_tracks={**course.sample_tracks, "turn": np.clip(turn, *TURN_RANGE)})
        simulation = Simulation(steered, legs=False)
        return steered, simulation.run(), simulation.engine.joints

    # A unit turn everywhere: the legs' twists are in proportion to the turn at each sample, so
    # this run's twists, per degree a stride, give the heading's response to any turn; against
    # a run with none, how far the centre of mass's own direction leads the heading they give.
    _, motion, joints = run(np.ones(course.frame_count))
    unit_twist, stance = joints.yaw, joints.stance
    _, straight, _ = run(np.zeros(course.frame_count))
    lead = _lead(motion, straight, heading_steps(stance, unit_twist), dt)
    travelled = ground_travelled(motion)
    speed = np.gradient(travelled, dt)
    period = motion["period"]
    _check_tightness(course, path, travelled, motion["gait"], speed * period)
    flying = in_flights(motion["time"], motion["jumps"])     # (a gait's own suspensions are steered through)
    # A jump's flight runs straight: the track to follow is the path with each flight's stretch
    # replaced by the straight line between its take-off and its touchdown.
    track = path.with_chords([(travelled[max(first - 1, 0)], travelled[min(end, len(travelled) - 1)])
                              for first, end in runs(flying)])
    model = _Model.of(unit_twist, stance, flying, lead, period, dt)
    weight = model.weight
    turn = _first_turn(model, track, travelled, math.radians(course.start_heading), speed)
    best, best_error, step = None, np.inf, 1.0
    for _ in range(PASSES):
        steered, motion, _ = run(turn)
        along, offset = track.project(motion["com"][:, :2])
        # A pass is judged by its mean square offset: each corrects the course from its start on,
        # and the largest offset, near the end, may lag behind.
        error = float(np.sum(weight * offset ** 2))
        if error < best_error:
            best, best_error, best_turn, step = steered, error, turn, min(1.0, 2.0 * step)
            worst = int(np.argmax(np.abs(offset) * weight))
            best_worst, best_at = float(abs(offset[worst])), float(along[worst])
            if best_worst <= TOLERANCE:
                break
            correction = _correction(model, offset, np.gradient(along, dt))
        elif best is None:
            break                   # (a first pass that is not even finite: nothing to step from)
        else:
            step *= 0.5             # the model overshot: a shorter step from the best track
        turn = best_turn + step * correction
    if best is None:
        raise CourseError(f"{course.source}: path: the dog could not be steered along it: its first pass does not "
                          f"come out finite")
    if best_worst > STRAY:
        raise CourseError(f"{course.source}: path: the dog could not be steered along it: after {PASSES} "
                          f"pass{'es' if PASSES != 1 else ''} it "
                          f"strays {best_worst:.2f} m from it at {best_at:.1f} m along it (a shorter or gentler "
                          f"path, or fewer jumps across its bends, keeps it within {STRAY:g} m)")
    return best


def ground_travelled(motion) -> np.ndarray:
    """(F,) m the centre of mass has travelled over the ground at each frame."""
    step = np.linalg.norm(np.diff(motion["com"][:, :2], axis=0), axis=1)
    return np.r_[0.0, np.cumsum(step)]


def _lead(unit, straight, steps, dt) -> np.ndarray:
    """(F,) radians per degree a stride: how far the direction the centre of mass moves in (from
    each sample to the next) leads the heading the planted legs give (``steps`` (F,), their
    heading steps at a unit turn) in the run ``unit`` at a unit turn, against the run
    ``straight`` at none (whose own sway is the gait's, not the turn's). The placement turns the
    body about its planted paws, points the pelvis along the curve and bends the paws' paths
    onto it (:mod:`.placement`): each moves the centre of mass off the line the heading gives.
    Zero where the dog stands or barely moves."""
    def direction(motion):
        step = np.diff(motion["com"][:, :2], axis=0)
        return heading_of(step), np.linalg.norm(step, axis=1) / dt

    turned, speed = direction(unit)
    ahead, slow = direction(straight)
    # (Each sample's own: a direction is nothing while the dog stands, so none is unwrapped.)
    lead = np.remainder(turned - ahead - np.cumsum(steps)[:-1] + np.pi, 2.0 * np.pi) - np.pi
    lead = np.where((speed > _MIN_SPEED) & (slow > _MIN_SPEED), lead, 0.0)
    return np.r_[lead, lead[-1:]]


def _check_tightness(course: Course, path: Path, along, gait_names, stride) -> None:
    """Refuse a path that bends tighter, where the dog reaches it, than the gait it runs there
    follows (its ``tightest_radius``) or than the turn control turns at its stride: the tightest
    bend between each sample and the next, so that none slips between two samples."""
    curvature = _tightest_between(path, along)
    tightest = np.array([0.0 if name == STAND else course.gaits[name].tightest_radius for name in gait_names])
    needed = np.degrees(curvature * stride)
    bad = np.flatnonzero((curvature * tightest > 1.0 + 1e-9) | (needed > TIGHTEST_TURN))
    if not bad.size:
        return
    k = int(bad[0])
    s = along[k]
    point = int(np.searchsorted(path.knots, s, side="right")) - 1
    where = f"between points {point} and {point + 1}" if point + 1 < len(path.knots) else f"after point {point}"
    radius = 1.0 / curvature[k]
    gait = gait_names[k]
    limit = max(course.gaits[gait].tightest_radius, stride[k] / math.radians(TIGHTEST_TURN))
    raise CourseError(f"{course.source}: path: bends to a radius of {radius:.2f} m at {s:.1f} m along it ({where}); "
                      f"a {gait} at this stride follows no tighter than {limit:.2f} m")


def _tightest_between(path: Path, along) -> np.ndarray:
    """(F,) the largest curvature (1/m) of ``path`` from each distance along it to the next."""
    inside = np.clip(along, 0.0, path.length)
    first = np.searchsorted(path.s, inside)
    last = np.minimum(np.searchsorted(path.s, np.r_[inside[1:], inside[-1]], side="right"), len(path.s))
    bend = np.abs(path.curvature)
    out = np.abs(path.curvature_at(along))
    for k in np.flatnonzero(last > first + 1):
        out[k] = max(out[k], float(bend[first[k]:last[k]].max()))
    return np.where((along < 0.0) | (along > path.length), 0.0, out)


def _first_turn(model: _Model, track: Path, along, start_heading, speed) -> np.ndarray:
    """(F,) degrees a stride: the turn that keeps the centre of mass on ``track`` under the
    steering model linearised about the track itself (the dog on it, heading along it, at the
    distances ``along`` it has run at each sample, at ``speed``), from ``start_heading`` (radians)."""
    _, aim = track.at(along)
    first = math.remainder(start_heading - aim[0], 2.0 * math.pi)
    return model.solve(np.zeros(len(along)), speed, aim, first)


def _correction(model: _Model, offset, speed) -> np.ndarray:
    """(F,) degrees a stride to add to this pass's turn so that the centre of mass's ``offset``
    from the track (m, left positive) goes, under the steering model linearised about this pass."""
    return model.solve(offset, speed, np.zeros(len(offset)), 0.0)


@dataclass(frozen=True)
class _Model:
    """The steering model's parts that a unit-turn run (and one with no turn) fix: the
    heading's response to the turn (:func:`_heading_response`), the centre of mass's lead on it
    (:func:`_lead`), each sample's take-off sample (its own, or in a jump's flight the last on
    the ground), the offsets' weights (none in flights) and the fixed part of the least-squares
    objective."""

    now: np.ndarray
    then: np.ndarray
    source: np.ndarray
    takeoff: np.ndarray
    weight: np.ndarray
    leading: object         # sparse (F, F): the centre of mass's lead at each sample (radians) from the turn
    objective: object       # sparse (3F, 3F)
    dt: float

    @classmethod
    def of(cls, unit_twist, stance, flying, lead, period, dt) -> _Model:
        """The model from the unit-turn run's legs' twists (F, 4), radians per degree a stride,
        their ``stance``, the samples ``flying`` in a jump's flight and the centre of mass's
        ``lead`` (F,), radians per degree a stride (:func:`_lead`), which follows the turn as
        the placement's curve does: averaged over a stride (``period`` (F,) s) around each
        sample."""
        F = len(flying)
        takeoff = np.arange(F)
        for start, last in runs(flying):
            takeoff[start:last] = max(start - 1, 0)
        weight = (~flying).astype(float)
        rate = diags([-1.0, 1.0], [0, 1], shape=(F - 1, F)) / dt
        objective = block_diag([SMOOTHING * (rate.T @ rate) + 1e-9 * eye(F), 1e-9 * eye(F), diags(weight)])
        half = np.maximum(1, np.round(0.5 * period / dt)).astype(np.int64)
        lo, hi = np.clip(np.arange(F) - half, 0, F), np.clip(np.arange(F) + half + 1, 0, F)
        rows = np.repeat(np.arange(F), hi - lo)
        cols = np.concatenate([np.arange(a, b) for a, b in zip(lo, hi)])
        leading = csr_matrix(((lead / (hi - lo))[rows], (rows, cols)), shape=(F, F))
        return cls(*_heading_response(unit_twist, stance), takeoff=takeoff, weight=weight, leading=leading,
                   objective=objective, dt=dt)

    def solve(self, offset, speed, aim, first) -> np.ndarray:
        """(F,) degrees a stride of turn u (or of change to it) that minimises the sum of the
        weights times the squared offset, ``offset`` + d (m, left positive), plus ``SMOOTHING``
        times the turn's rate squared, under the steering model. In it the heading's departure h
        (radians) from ``aim`` (F,) is ``first`` at the start and takes the placement's heading
        steps (:func:`~.placement.heading_steps`: each planted leg's untwist; without a paw down,
        the step the body left the ground with) less the aim's own; d starts at zero and moves by
        the ground covered at ``speed`` (F,) times h and the centre of mass's lead, except that
        in a jump's flight the centre of mass flies on along the line it took off on. About a pass, ``aim`` is zero,
        ``offset`` that pass's and u a change; about the track, ``aim`` its heading, ``offset``
        zero and u the turn itself. One sparse linear (KKT) system."""
        F, takeoff = len(offset), self.takeoff
        moves = np.maximum(speed, _MIN_SPEED) * self.dt
        u, h, d = np.arange(F), F + np.arange(F), 2 * F + np.arange(F)
        k = np.arange(1, F)
        j = self.source[1:]
        moving = j >= 1                          # a step from a supported sample; none before any
        # The heading: h[k] - h[k - 1] = now[j] u[j] + then[j] u[j - 1] less the aim's step, j the
        # latest supported sample at or before k (unsupported, the body keeps the step it left
        # the ground with).
        rows = [np.array([0]), k, k, k[moving], k[moving]]
        cols = [np.array([h[0]]), h[k], h[k - 1], u[j[moving]], u[j[moving] - 1]]
        vals = [np.array([1.0]), np.ones(F - 1), -np.ones(F - 1), -self.now[j[moving]], -self.then[j[moving]]]
        # The centre of mass sideways: d[k] - d[k - 1] = moves[k - 1] (h + aim)[takeoff[k - 1]] - aim[k - 1].
        rows += [np.array([F]), F + k, F + k, F + k]
        cols += [np.array([d[0]]), d[k], d[k - 1], h[takeoff[k - 1]]]
        vals += [np.array([1.0]), np.ones(F - 1), -np.ones(F - 1), -moves[k - 1]]
        constraints = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                 shape=(2 * F, 3 * F)).tocsr()
        # The centre of mass moves along the heading and its lead, the lead the turn gives it.
        led = coo_matrix(-diags(moves[:-1]) @ self.leading[takeoff[:-1]])
        constraints = constraints + coo_matrix((led.data, (F + 1 + led.row, led.col)), shape=(2 * F, 3 * F))
        given = np.r_[first, -np.diff(aim), 0.0, moves[:-1] * (aim[takeoff[:-1]] - aim[:-1])]
        system = bmat([[self.objective, constraints.T], [constraints, None]]).tocsc()
        right = np.r_[np.zeros(2 * F), -self.weight * offset, given]
        return spsolve(system, right)[:F]


def _heading_response(unit_twist, stance):
    """How the placement's heading step into each sample (:func:`~.placement.heading_steps`)
    changes with the turn: by ``now[k] du[k] + then[k] du[k - 1]`` at a sample ``k`` with a paw
    planted, and at one without by the step of ``source[k]``, the latest sample with one (-1 if none)."""
    planted = stance & before(stance)
    count = np.maximum(planted.sum(axis=1), 1)
    now = -(planted * unit_twist).sum(axis=1) / count
    then = (planted * np.roll(unit_twist, 1, axis=0)).sum(axis=1) / count
    return now, then, last_index(planted.any(axis=1))
