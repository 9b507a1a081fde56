"""Steering along a course's path (no bpy): the turn control over time that keeps the dog on it.

The paper's third control, the turning angle, is the only way the dog turns: the planted legs
untwist and turn the body over the paws (:mod:`.placement`), so on a curve the planted paws stay
where they are and the root is never rotated. A course with a ``path`` is resolved into a turn
track, one value per engine sample, that puts the centre of mass's ground track on the path.

The first guess is the path's curvature at the distance a straight run has reached, times the
stride. Each pass then runs the course, measures the centre of mass's sideways offset from the
path (outside jumps' flights, which fly straight on), and corrects the track by the smooth
least-squares change that removes the offset under a model of how a turn moves the body
(Gauss-Newton with that model as its Jacobian): a turn of u degrees a stride turns the heading u / T degrees a second,
``RESPONSE`` s later (the planted legs untwist through their stance; a step in the turn reaches
the heading about that much later at a trot, a pace and a gallop, and the heading's change is
within 5 % of the model's), and a heading off by an angle moves the body sideways at its speed
times that angle. The change's rate is penalised (``SMOOTHING``) and it is averaged over a
stride, so that the legs' twist does not jerk and the change does not depend on which legs
happen to be down (a change within a stance turns the heading by more or less as the planted
legs are early or late in it). A jump is not turned: its postures do not twist the legs, so its
push, flight and landing run straight on, the approach aiming it. The model only has to point
the right way; the runs measure: a pass that comes out worse than the best is tried again at
half the step.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.sparse import bmat, block_diag, coo_matrix, diags, eye
from scipy.sparse.linalg import spsolve

from .course import TURN_RANGE, Course, CourseError
from .path import Path, make_path
from .simulation import Simulation
from .standing import STAND, turning_share
from .timeline import in_flights, runs, stride_average

PASSES = 8              # runs of the course at most to steer it
TOLERANCE = 0.005       # m: a pass whose centre of mass stays this close to the path is the last
RESPONSE = 0.1          # s from a turn to the heading's change, about half a stance
SMOOTHING = 1.0e-6      # m^2 s^2 per (degree a stride)^2 a sample: the penalty on the turn's rate of change
TIGHTEST_TURN = TURN_RANGE[1]   # degrees a stride the turn control reaches
STRAY = 0.25            # m: a course whose best pass strays further than this from its path is refused
_MIN_SPEED = 0.05       # m/s: slower than this the body's sideways motion is not modelled


def steer(course: Course) -> Course:
    """``course`` (at the engine's rate, with a path) with its turn given at every sample so that
    it follows its path: its sample track ``turn``. A path that bends tighter than the gait in
    effect there can follow, or along which the best pass still strays more than ``STRAY`` (a
    long course's small drifts add up: a 4-minute trot along a gentle path keeps within 15 mm,
    a 10-minute one does not), is a :class:`~.course.CourseError` naming where."""
    path = make_path(course.path)
    dt = 1.0 / course.fps

    def run(turn):
        # The body placed, its legs not solved: the centre of mass's track comes out within a
        # tenth of a millimetre of the solved one's, at about half the cost.
        steered = replace(course, sample_tracks={**course.sample_tracks, "turn": np.clip(turn, *TURN_RANGE)})
        simulation = Simulation(steered, legs=False)
        return steered, simulation.run(), simulation.engine.joints

    _, motion, joints = run(np.zeros(course.frame_count))
    spans = joints.jump_spans
    along = _travelled(motion)
    speed = np.gradient(along, dt)
    period = motion["period"]
    _check_tightness(course, path, along, motion["gait"], speed * period)
    flying = in_flights(motion["time"], motion["jumps"])     # (a gait's own suspensions are steered through)
    jumping = np.zeros(course.frame_count, dtype=bool)
    for first, end in spans:
        jumping[first:end] = True
    turn = np.degrees(path.curvature_at(along) * speed * period)
    duty = np.array([1.0 if name == STAND else float(np.mean(course.gaits[name].duty)) for name in motion["gait"]])
    # A jump runs straight (its postures do not twist the legs): the track to follow is the path
    # with each jump's stretch replaced by the straight line between its ends.
    track = path.with_chords([(along[first], along[min(end, len(along) - 1)]) for first, end in spans])
    best, best_error, step = None, np.inf, 1.0
    for _ in range(PASSES):
        steered, motion, _ = run(turn)
        along, offset = track.project(motion["com"][:, :2])
        weight = (~flying).astype(float)
        # A pass is judged by its mean square offset: each corrects the course from its start on,
        # and the largest offset, near the end, may lag behind.
        error = float(np.sum(weight * offset ** 2))
        if error < best_error:
            best, best_error, best_turn, step = steered, error, turn, min(1.0, 2.0 * step)
            worst = int(np.argmax(np.abs(offset) * weight))
            best_worst, best_at = float(abs(offset[worst])), float(along[worst])
            if best_worst <= TOLERANCE:
                break
            gains = _gains(jumping, period, dt) * turning_share(joints.engaged, duty)
            change = _correction(offset, weight, flying, gains, np.gradient(along, dt), dt)
            correction = stride_average(change, period, dt)
        else:
            step *= 0.5             # the model overshot: a shorter step from the best track
        turn = best_turn + step * correction
    if best_worst > STRAY:
        raise CourseError(f"{course.source}: path: the dog could not be steered along it: after {PASSES} "
                          f"pass{'es' if PASSES != 1 else ''} it "
                          f"strays {best_worst:.2f} m from it at {best_at:.1f} m along it (a shorter or gentler "
                          f"path, or fewer jumps across its bends, keeps it within {STRAY:g} m)")
    return best


def _travelled(motion) -> np.ndarray:
    """(F,) m the centre of mass has travelled over the ground at each frame."""
    step = np.linalg.norm(np.diff(motion["com"][:, :2], axis=0), axis=1)
    return np.r_[0.0, np.cumsum(step)]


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


def _lag(dt) -> int:
    """Samples from a turn to the heading's change."""
    return max(1, int(round(RESPONSE / dt)))


def _gains(jumping, period, dt) -> np.ndarray:
    """(F,) the heading's change a sample, radians, per degree a stride of turn: none in a jump,
    whose postures do not twist the legs."""
    return np.where(jumping, 0.0, np.radians(dt / period))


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


def _correction(offset, weight, flying, gain, speed, dt) -> np.ndarray:
    """(F,) degrees a stride to add to the turn so that the centre of mass's ``offset`` from the
    path (m, left positive; counted where ``weight`` is 1) goes, under the steering model: the
    least-squares sideways change d, plus ``SMOOTHING`` times the turn's change's rate squared.

    The model, in the changes u (turn), h (heading, radians) and d (sideways, m) from this pass:
    h[t] - h[t - 1] = gain[t] u[t - lag] and d[t + 1] - d[t] = moves[t] h[t], except that in a
    jump's flight (``flying``) the heading's change holds and the centre of mass flies on along the direction it
    took off in. Nothing changes before ``lag`` samples. Minimising under these constraints is one
    sparse linear (KKT) system."""
    F = len(offset)
    lag = _lag(dt)
    moves = np.maximum(speed, _MIN_SPEED) * dt
    takeoff = np.arange(F)                  # each flight's samples: the last sample on the ground
    for first, last in runs(flying):
        takeoff[first:last] = max(first - 1, 1)
    u, h, d = np.arange(F), F + np.arange(F), 2 * F + np.arange(F)
    rows, cols, vals = [], [], []

    def equation(n, entries):
        for col, val in entries:
            rows.append(n)
            cols.append(col)
            vals.append(val)

    n = 0
    for k in range(F):                       # the heading
        if k <= lag:
            equation(n, [(h[k], 1.0)])
        elif flying[k]:
            equation(n, [(h[k], 1.0), (h[k - 1], -1.0)])
        else:
            equation(n, [(h[k], 1.0), (h[k - 1], -1.0), (u[k - lag], -gain[k])])
        n += 1
    equation(n, [(d[0], 1.0)])
    n += 1
    for k in range(F - 1):                   # the centre of mass sideways
        equation(n, [(d[k + 1], 1.0), (d[k], -1.0), (h[takeoff[k]], -moves[k])])
        n += 1
    constraints = coo_matrix((vals, (rows, cols)), shape=(n, 3 * F)).tocsr()
    rate = diags([-1.0, 1.0], [0, 1], shape=(F - 1, F)) / dt
    objective = block_diag([SMOOTHING * (rate.T @ rate) + 1e-9 * eye(F), 1e-9 * eye(F), diags(weight)])
    system = bmat([[objective, constraints.T], [constraints, None]]).tocsc()
    right = np.r_[np.zeros(2 * F), -weight * offset, np.zeros(n)]
    return spsolve(system, right)[:F]
