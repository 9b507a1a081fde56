"""A jump (no bpy): what is asked for, the clock that times its postures, its postures written
into the joint motion, and when it leaves and meets the ground.

A jump takes off from the next hind step of the gait it interrupts, gathered: where a suspension
comes before that step (a trot's), its paws land earlier, as the last paws of the step before
lift, so that the body is carried from the approach's last step into the push (a gallop's step
before ends on its forepaws, and is not gathered yet). The hind paws push while the
body speeds up to its speed in the air, the postures run through the flight, and the forepaws then
the hind paws land while it slows back to the approach's speed. The paws that would lift last
before the first suspension of the gait it lands into stay down into it, as far as they have
been down in the gait, and catch up over their next swing, so that the body is not launched
again before it is back up (a trot's first stride stays on the ground; a gallop's paws are not
down long enough, and its suspension only comes later). The clock runs the jump's
normalised time so that the planted paws sweep back under the centre of mass at the body's
speed over the ground, so that the legs' postures match the body's travel.

The body turns about its centre of mass in the air (the paper's section 4.2.3): it leaves pitched
nose-up, the forehand lifted by the push, and its angular momentum about the centre of mass,
kept through the flight, turns it nose-down by the touchdown, faster while the legs are tucked
(the posture's moment of inertia, from the rig's masses, smaller) and against the limbs' own
swing. On the ground either side the pitch eases in over the push, from the hind touchdown the
jump leaves from, and out by the hind paws' landing, meeting the flight's pitch and rate at
take-off and touchdown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .course import JumpRequest
from .gait import ALIGNMENT_SHIFTS, G, Gait, GaitFunction, stance_schedule
from .leg_ik import leg_reach, leg_roots
from .names import FORE, HIND, PAW_ORDER, SPINE_BONES, TRUNK_LINE, girdle, paws_of
from .skeleton import Skeleton, line_pitch, pitch_matrix
from .timeline import quintic, smoothstep

JUMP_BLEND = 0.15    # fraction of a jump over which its postures take over from the gait
PUSH_TIME = (0.04, 0.30)      # s, bounds on the push
PUSH_FRAMES = 2      # frames at least that a push leaves the planted paw down, room to launch from
LANDING_TIME_RANGE = (0.02, 0.40)  # s, bounds on the landing
LANDING_BLEND = 0.15  # s over which the gait takes over from the landing posture
# Of a swing, the most the gather shortens the last swing of the paws a jump leaves from, so that
# they land as the last paws of the step before lift and no suspension comes before the push [EST].
GATHER_SHARE = 0.35
# And the most the stride after a landing shortens the next swing of the paws it keeps down, so
# that the gait does not leave the ground again before the body is back up [EST].
STRIDE_SHARE = 0.35
_PAST_TOUCHDOWN = 1e-9  # strides a gathered paw is put past its touchdown, so that rounding keeps it down
INSTANT = 1e-9          # s: instants nearer than this are one
_CLOCK_SAMPLES = 401  # normalised times at which a jump's paw sweep is measured
_KEPT_MEASURES = 32   # alphas whose posture measures a jump's postures keep (about 100 kB each), the
                      # first measured going first
_STRIDE_SAMPLES = 4001  # phases at which the stride after a landing is searched for its suspension


@dataclass(frozen=True)
class JumpTiming:
    """When a jump happens and how fast it flies, as the joint motion planned it."""

    first: int             # its first frame
    end: int               # the frame after its last
    takeoff: float         # s, the instant its last push ends (between frames)
    touchdown: float       # s, the instant its first paws land
    speed: float           # m/s over the ground in the air
    landing_height: float  # m, the centre of mass above the ground when the first paws land
    gather_distance: float  # m the body travels from the gathered touchdown the jump begins at
                            # to the one the gait would have made (0 without a gather)


@dataclass(frozen=True)
class LeftGait:
    """The gait a jump leaves, over the jump's frames as if it went on: the jump blends in from it."""

    angles: np.ndarray     # (M, J, 3) its steady joint angles
    yaw: np.ndarray        # (M, 4) its legs' twists
    stance: np.ndarray     # (M, 4) bool
    progress: np.ndarray   # (M, 4) through each paw's stance or swing
    duty: np.ndarray       # (4,) its paws' duty factors


@dataclass(frozen=True)
class JumpClock:
    """How a jump's normalised time u runs in seconds, piecewise linear through ``seconds`` and
    ``u``. While the hind paws push and while the forepaws land, u runs so that the planted paws
    sweep back under the centre of mass at the body's speed over the ground, so that the legs'
    postures match the body's travel. In the air u runs evenly for the flight's length."""

    seconds: np.ndarray
    u: np.ndarray
    touchdown: float    # u at which the first paw lands

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, self.seconds, self.u)

    def at(self, u: float) -> float:
        return float(np.interp(u, self.u, self.seconds))

    @property
    def duration(self) -> float:
        return float(self.seconds[-1])


@dataclass(frozen=True)
class PostureMeasures:
    """The jump's postures at its normalised times (M,), unpitched, about their centre of mass."""

    relative: np.ndarray   # (M, 4, 3) each paw's place relative to the centre of mass, m
    hips: np.ndarray       # (M, 4, 3) and each leg's root's
    # (The rig's masses are shares of the body's, so these are per unit of mass.)
    inertia: np.ndarray    # (M,) the moment of inertia about the lateral axis, m^2
    spin: np.ndarray       # (M,) the limbs' own angular momentum about it (+X), m^2 per unit of normalised time
    trunk: np.ndarray      # (M,) the trunk line's pitch, nose-up, from its pitch at rest, radians


@dataclass(frozen=True)
class JumpPitch:
    """The body's own pitch (radians, nose-up) through a jump, against seconds into it: a quintic
    from level at its start (the hind touchdown it leaves from) to the flight's pitch and rate at
    ``takeoff``, the flight's pitch (``values`` at ``seconds``) to ``touchdown``, and a quintic
    from its pitch and rate there back to level at ``settled``, when the hind paws land (held
    pitched, the body would lift the hind legs' hips out of their reach)."""

    takeoff: float
    touchdown: float
    settled: float
    seconds: np.ndarray
    values: np.ndarray
    rates: tuple           # rad/s at take-off and at touchdown

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        push = max(self.takeoff, 1e-9)
        landing = max(self.settled - self.touchdown, 1e-9)
        rising = quintic(np.clip(t / push, 0.0, 1.0), 0.0, 0.0, self.values[0], self.rates[0] * push)
        settling = quintic(np.clip((t - self.touchdown) / landing, 0.0, 1.0), self.values[-1],
                           self.rates[1] * landing, 0.0, 0.0)
        return np.where(t < self.takeoff, rising,
                        np.where(t > self.touchdown, settling, np.interp(t, self.seconds, self.values)))


@dataclass(frozen=True)
class ScheduledJump:
    """A jump placed on the frames: what was asked, its clock, its frames, and how long before its
    first frame it began (at the hind touchdown it leaves from)."""

    request: JumpRequest
    clock: JumpClock
    start: int             # its first frame
    length: int            # its frames
    lag: float             # s
    early: float = 0.0     # s its gather brought its first paws down early (:class:`Gather`)


class JumpPostures:
    """The jump gait's postures on one rig, and the clock that runs them: the paper's jump,
    timed so that the planted paws sweep under the body at its speed."""

    def __init__(self, gait: Gait, function: GaitFunction, skeleton: Skeleton, compose):
        self.gait = gait
        self.function = function
        self.skeleton = skeleton
        self.compose = compose      # (angles (M, J, 3), yaw (M, 4)) -> local rotations (M, J, 3, 3)
        self._measures: dict[float, PostureMeasures] = {}
        self.roots = leg_roots(skeleton.rig)
        self.reach = leg_reach(skeleton, self.roots)
        rest = skeleton.rest_pose()
        self._level = _trunk_pitch(skeleton, rest)[0]          # the trunk line's pitch at rest

    def landings(self, clock: JumpClock) -> np.ndarray:
        """(4,) s into the jump at which each paw lands."""
        return np.array([clock.at(self.gait.contact[paw][1][0]) for paw in PAW_ORDER])

    def clock(self, flight: float, alpha: float, approach: float, air: float, lag: float = 0.0,
              dt: float = 0.0) -> JumpClock:
        """The jump's clock at ``alpha``: a push that takes the body from the
        ``approach`` speed to the ``air`` speed (m/s, over the ground), ``flight`` seconds in the
        air, and a landing that brings it back to the approach speed, each speed changing evenly
        with time. With a frame step ``dt``, the push waits (less than a frame, u held at 0) so
        that the jump, begun ``lag`` seconds before a frame, leaves the ground exactly on a frame:
        wherever the frames fall, the push is as long and the last frame down as far through it.
        (The one frame that can fall in the wait shows the gait the jump leaves: the jump blends
        in from it.) A push that would leave the paws down for fewer than ``PUSH_FRAMES`` frames
        is drawn out to them instead."""
        takeoff, touchdown = _in_the_air(self.gait)
        hind, fore = self.sweep(alpha)
        grid = np.linspace(0.0, 1.0, _CLOCK_SAMPLES)
        approach, air = max(approach, 0.1), max(air, 0.1)
        share = np.linspace(0.0, 1.0, 33)[1:]
        seconds, u = [np.zeros(1)], [np.zeros(1)]
        for sweep, (a, b), (v0, v1), bounds in ((hind, (0.0, takeoff), (approach, air), PUSH_TIME),
                                                (fore, (touchdown, 1.0), (air, approach), LANDING_TIME_RANGE)):
            inside = (grid >= a) & (grid <= b)
            back = np.maximum.accumulate(sweep[inside])      # where a planted paw has swept to
            length = float(np.clip(2.0 * (back[-1] - back[0]) / (v0 + v1), *bounds))
            if a == 0.0 and dt > 0.0:
                down = float(np.ceil((length - lag) / dt - 1e-9))        # frames from the first to the take-off
                if down < PUSH_FRAMES:
                    length = PUSH_FRAMES * dt + lag
                elif down * dt + lag > length:
                    seconds.append(np.array([down * dt + lag - length]))
                    u.append(np.zeros(1))
            swept = v0 * share + 0.5 * (v1 - v0) * share ** 2   # the speed changes evenly with time
            # Strictly increasing for the inverse; where the sweep stalls, u runs evenly.
            key = back + 1e-6 * (back[-1] - back[0] + 1e-3) * np.linspace(0.0, 1.0, len(back))
            part = np.interp(key[0] + swept / swept[-1] * (key[-1] - key[0]), key, grid[inside])
            part[-1] = b
            if a > 0.0:       # the flight: from the take-off to the first touchdown, evenly
                seconds.append(seconds[-1][-1:] + flight)
                u.append(np.array([a]))
            seconds.append(seconds[-1][-1] + share * length)
            u.append(part)
        return JumpClock(seconds=np.concatenate(seconds), u=np.concatenate(u), touchdown=touchdown)

    def sweep(self, alpha):
        """(hind, fore): how far behind the centre of mass, in the body frame, the hind paws and
        the forepaws are (M,) at each of the jump's normalised times, at ``alpha``."""
        back = self.measures(alpha).relative[..., 1]               # +Y is backwards: the dog faces -Y
        return back[:, list(paws_of(HIND))].mean(axis=1), back[:, list(paws_of(FORE))].mean(axis=1)

    def measures(self, alpha) -> PostureMeasures:
        """What the postures at each of the jump's normalised times (``_CLOCK_SAMPLES``) are, at
        ``alpha``, unpitched, as :class:`PostureMeasures` gives them."""
        key = round(float(alpha), 9)
        if key not in self._measures:
            if len(self._measures) >= _KEPT_MEASURES:       # (a slider dragged over many alphas)
                del self._measures[next(iter(self._measures))]
            gait, function = self.gait, self.function
            grid = np.linspace(0.0, 1.0, _CLOCK_SAMPLES)
            skeleton = self.skeleton
            angles = np.zeros((len(grid), skeleton.rig.bone_count, 3))
            angles[:, gait.channel_bone, gait.channel_axis] = function.angles(grid, alpha)
            world = skeleton.forward(self.compose(angles, np.zeros((len(grid), 4))),
                                     np.broadcast_to(skeleton.rest_root(), (len(grid), 4, 4)))
            com = skeleton.centre_of_mass(world)
            # Each segment's mass at its midpoint, about the lateral axis through the centre of mass.
            mass = skeleton.rig.mass
            arm = skeleton.midpoints(world, np.arange(skeleton.rig.bone_count)) - com[:, None, :]
            swing = np.gradient(arm, grid, axis=0)
            self._measures[key] = PostureMeasures(
                relative=skeleton.paws(world) - com[:, None, :],
                hips=world[:, self.roots][..., :3, 3] - com[:, None, :],
                inertia=np.einsum("j,fj->f", mass, arm[..., 1] ** 2 + arm[..., 2] ** 2),
                spin=np.einsum("j,fj->f", mass, arm[..., 1] * swing[..., 2] - arm[..., 2] * swing[..., 1]),
                trunk=_trunk_pitch(skeleton, world) - self._level)
        return self._measures[key]

    def pitch(self, clock: JumpClock, alpha: float, flight: float) -> tuple[JumpPitch, np.ndarray]:
        """The body's own pitch through a jump run by ``clock`` at ``alpha`` with ``flight`` s in
        the air, and how high above the ground (M, 4) the centre of mass is when each paw
        touches it at the jump's normalised times, with the touchdown's pitch and the leg no
        longer than it reaches (the leg IK's ``REACH``: a posture's longer leg lands as far as it
        reaches, the body that much lower).
        The trunk line (``names.TRUNK_LINE``) leaves pitched nose-up and lands nose-down by the
        gait's ``pitch`` per m/s of the lift (the vertical speed a flight of that length leaves
        with), both measured from its pitch at rest; in between, the body turns with the
        angular momentum about the centre of mass that takes it from one to the other, kept:
        its rate is that momentum, less the limbs' own, over the posture's moment of inertia."""
        gait, measures = self.gait, self.measures(alpha)
        grid = np.linspace(0.0, 1.0, _CLOCK_SAMPLES)
        leaves, lands = _in_the_air(gait)
        hindquarters = max(gait.contact[paw][1][0] for paw in PAW_ORDER if girdle(paw) == HIND)
        lift = 0.5 * G * flight                      # m/s: the vertical speed such a flight leaves with
        inside = (grid >= leaves) & (grid <= lands)
        u = grid[inside]
        rate = (lands - leaves) / flight                     # normalised time per second in the air
        inertia, spin = measures.inertia[inside], measures.spin[inside] * rate
        # Nose-up pitch p; the momentum about the lateral axis (+X, nose-down) is -I p' + h.
        seconds = (u - leaves) / rate
        compliance = _integral(1.0 / inertia, seconds)       # the integral of 1 / I over time
        own = _integral(spin / inertia, seconds)
        start = gait.pitch[0] * lift - float(np.interp(leaves, grid, measures.trunk))
        end = -gait.pitch[1] * lift - float(np.interp(lands, grid, measures.trunk))
        momentum = (own[-1] - (end - start)) / compliance[-1]
        curve = start + own - momentum * compliance
        turning = (spin - momentum) / inertia
        pitch = JumpPitch(takeoff=clock.at(leaves), touchdown=clock.at(lands),
                          settled=clock.at(hindquarters), seconds=clock.at(leaves) + seconds, values=curve,
                          rates=(float(turning[0]), float(turning[-1])))
        # The paws and the hips as the pitch at touchdown turns them about the centre of mass.
        paws, hips = (points @ pitch_matrix(curve[-1]).T for points in (measures.relative, measures.hips))
        across = np.linalg.norm((paws - hips)[..., :2], axis=-1)
        drop = np.minimum(hips[..., 2] - paws[..., 2], np.sqrt(np.maximum(self.reach ** 2 - across ** 2, 0.0)))
        return pitch, drop - hips[..., 2]

    def write(self, arrays, scheduled: ScheduledJump, leaving: LeftGait, dt: float) -> JumpTiming:
        """The jump into ``arrays`` (the joint motion's working arrays, :class:`.joints.JointArrays`)
        over the frames ``scheduled`` gives it, begun its ``lag`` seconds before the first (at the
        hind touchdown it leaves from, so that its timing does not depend on where the frames
        fall): its postures at normalised time u as its clock runs them, blended in from the gait
        it leaves. A paw planted when the jump begins stays planted until its girdle's take-off span
        ends (the later of the pair's, so that a left and a right entry are mirror images) and
        pushes; one in the air stays in the air; every paw lands at its landing span's start and
        stays down to the end.
        Returns its timing: the last push ends and the first paws land between frames; it flies
        at the speed asked for."""
        gait, function = self.gait, self.function
        start, end, clock, lag = scheduled.start, scheduled.start + scheduled.length, scheduled.clock, scheduled.lag
        leaving_duty = leaving.duty
        phase, alpha, angles, yaw, stance, progress = (arrays.phase, arrays.alpha, arrays.angles, arrays.yaw,
                                                       arrays.stance, arrays.progress)
        frames = slice(start, end)
        u = clock(np.arange(end - start) * dt + lag)
        pitch, above = self.pitch(clock, alpha[start], scheduled.request.flight)
        arrays.pitch[frames] = pitch(np.arange(end - start) * dt + lag)
        own = np.zeros((end - start, self.skeleton.rig.bone_count, 3))
        own[:, gait.channel_bone, gait.channel_axis] = function.angles(u, alpha[frames])
        leaving_yaw, leaving_stance, leaving_progress = leaving.yaw, leaving.stance, leaving.progress
        w = smoothstep(np.arange(end - start) / max(1, round(JUMP_BLEND * (end - start))))
        angles[frames] = (1.0 - w)[:, None, None] * leaving.angles + w[:, None, None] * own
        yaw[frames] = (1.0 - w)[:, None] * leaving_yaw
        planted = leaving_stance[0]
        girdle_push = {paw: max(gait.contact[other][0][1] for other in PAW_ORDER if girdle(other) == girdle(paw))
                       for paw in PAW_ORDER}
        # A paw that was down before the step the jump leaves from lifts when the gait would have
        # lifted it, if that comes first: held through the whole push, it would be left behind.
        cycles = (phase[start] - phase[start - 1]) / dt                    # strides per second
        entering = planted & ~stance[start - 1]
        remaining = np.where(entering, np.inf,
                             (1.0 - leaving_progress[0]) * leaving_duty / max(cycles, 1e-9))
        elapsed = np.arange(end - start) * dt
        for k, paw in enumerate(PAW_ORDER):
            push_end = girdle_push[paw]
            land_start, land_end = gait.contact[paw][1]
            # A push that ends on a frame has left the ground by it, whatever the rounding.
            pushing = planted[k] & (u < push_end - 1e-9) & (elapsed < remaining[k] - 1e-9)
            landed = u >= land_start - 1e-9
            stance[frames, k] = pushing | landed
            progress[frames, k] = np.where(landed, 0.5 * (u - land_start) / (land_end - land_start),
                                           0.5 + 0.5 * u / push_end)
        began = start * dt - lag
        lifted = max(min(clock.at(girdle_push[paw]), lag + remaining[k]) for k, paw in enumerate(PAW_ORDER)
                     if planted[k])
        lands = [k for k, paw in enumerate(PAW_ORDER) if gait.contact[paw][1][0] <= clock.touchdown]
        height = float(np.interp(clock.touchdown, np.linspace(0.0, 1.0, _CLOCK_SAMPLES), above[:, lands].mean(axis=1)))
        return JumpTiming(first=start, end=end, takeoff=began + lifted,
                          touchdown=began + clock.at(clock.touchdown), speed=float(scheduled.request.air),
                          landing_height=height, gather_distance=scheduled.early * float(scheduled.request.approach))


def _in_the_air(gait: Gait) -> tuple[float, float]:
    """The normalised times a jump leaves the ground, its hind paws' push over, and meets it
    again, its first paws down."""
    return (max(gait.contact[paw][0][1] for paw in PAW_ORDER if girdle(paw) == HIND),
            min(gait.contact[paw][1][0] for paw in PAW_ORDER))


def _trunk_pitch(skeleton: Skeleton, world: np.ndarray) -> np.ndarray:
    """(M,) the trunk line's pitch (``names.TRUNK_LINE``: from the pelvis to the tail of the last
    spine bone, which every rig has), nose-up, radians, in ``world`` (M, J, 4, 4)."""
    rig = skeleton.rig
    spine = rig.index(SPINE_BONES[-1])
    front = world[:, spine, :3, 3] + world[:, spine, :3, 1] * rig.length[spine]
    return line_pitch(front - world[:, rig.index(TRUNK_LINE[0]), :3, 3])


def _integral(values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The running integral of ``values`` over ``at`` (trapezoids), from zero."""
    return np.r_[0.0, np.cumsum(0.5 * (values[1:] + values[:-1]) * np.diff(at))]


def next_hind_touchdown(gait: Gait, phase, offset, start, F, dt) -> tuple[int, float]:
    """The first frame from ``start`` on at which a hind paw of ``gait`` is down after being
    up, and how long before that frame (s) the paw touched down."""
    frames = np.arange(start - 1, F)
    stance, _ = stance_schedule(phase[frames] + offset, gait.offsets, gait.duty)
    hind = list(paws_of(HIND))
    down = np.flatnonzero((stance[1:, hind] & ~stance[:-1, hind]).any(axis=1))
    if not down.size:
        return F, 0.0
    frame = int(frames[1 + down[0]])
    local = np.mod(phase[frame] + offset - gait.offsets[hind], 1.0)
    touched = stance[1 + down[0], hind] & ~stance[down[0], hind]
    rate = (phase[frame] - phase[frame - 1]) / dt
    return frame, float(local[touched].min() / rate)


@dataclass(frozen=True)
class Gather:
    """The approach's last step made continuous: the paws a jump leaves from (``paws`` (4,) bool)
    land at ``at`` (s), ``early`` s before the gait would have set them down, as the last paws of
    the step before lift (so that no suspension comes before the push). Their last swing runs
    ahead of the gait by a phase shift that eases in from ``swung`` (4,) s (when each swing began,
    or the run of the gait did) to ``shift`` strides at ``at``, and holds it from then on."""

    paws: np.ndarray
    early: float
    at: float
    swung: np.ndarray
    shift: float

    def shifts(self, time: np.ndarray) -> np.ndarray:
        """(M, 4) each paw's phase shift at the instants ``time`` (M,), s."""
        time = np.asarray(time)[:, None]
        span = np.maximum(self.at - self.swung, INSTANT)
        share = smoothstep((time - self.swung[None, :]) / span[None, :])
        # From the instant on, a hair past the touchdown, so that rounding cannot leave a paw
        # at the very end of its swing.
        shift = self.shift * share + np.where(time >= self.at - INSTANT, _PAST_TOUCHDOWN, 0.0)
        return np.where(self.paws[None, :], shift, 0.0)


def gather_before(gait: Gait, phase, offset, frame: int, lag: float, dt: float,
                  since: float = 0.0) -> Gather | None:
    """The :class:`Gather` of a jump leaving from the hind touchdown ``lag`` s before ``frame``
    (``phase`` (F,) the accumulated phase at frames ``dt`` apart, the gait at ``offset`` from it,
    run since ``since`` s), or None where a paw is down until that touchdown (no suspension
    before it) or the step before ends on forepaws alone: the paws that touch down then land when
    the last of the others lifts, at most ``GATHER_SHARE`` of their swing since ``since``
    earlier. Instants come from the phase itself, so that a cadence changing over the step is
    followed."""
    time = np.arange(len(phase)) * dt
    touchdown = frame * dt - lag
    reached = float(np.interp(touchdown, time, phase)) + offset             # the gait's phase then
    local = np.mod(reached - gait.offsets, 1.0)
    landing = np.minimum(local, 1.0 - local) < 1e-6
    others = ~landing
    if not others.any() or (local[others] < gait.duty[others]).any():
        return None
    # Each other paw's lift-off, where its phase passed its duty.
    lifted = np.interp(reached - offset - (local[others] - gait.duty[others]), phase, time)
    last = np.flatnonzero(others)[lifted >= lifted.max() - INSTANT]
    if not any(girdle(PAW_ORDER[k]) == HIND for k in last):
        # The step before ends on forepaws (a gallop's): gathered, they would leave the ground
        # only as the push begins, and fold for the flight within it.
        return None
    swung = np.maximum(np.interp(reached - offset - (1.0 - gait.duty), phase, time), since)
    early = min(touchdown - float(lifted.max()), GATHER_SHARE * float((touchdown - swung[landing]).min()))
    if early <= INSTANT:
        return None
    at = touchdown - early
    return Gather(paws=landing, early=early, at=at, swung=np.where(landing, swung, touchdown),
                  shift=reached - (float(np.interp(at, time, phase)) + offset))


@dataclass(frozen=True)
class LandingStride:
    """The gait's first suspension after a landing taken away: the paws that would lift last
    before it (``paws`` (4,) bool) stay down ``shift`` strides longer, behind the gait from the
    jump's end, and catch up over their next swing, from their lift-off at ``lifts`` to their
    touchdown at ``lands`` (s), which the gait keeps."""

    paws: np.ndarray
    shift: float
    lifts: float
    lands: float

    def shifts(self, time: np.ndarray) -> np.ndarray:
        """(M, 4) each paw's phase shift at the instants ``time`` (M,), s."""
        time = np.asarray(time)[:, None]
        behind = 1.0 - smoothstep((time - self.lifts) / max(self.lands - self.lifts, INSTANT))
        return np.where(self.paws[None, :], -self.shift * behind, 0.0)


def landing_stride(gait: Gait, phase, offset, start: int, dt: float) -> LandingStride | None:
    """The :class:`LandingStride` of ``gait`` resuming at frame ``start`` after a jump (``phase`` (F,)
    the accumulated phase at frames ``dt`` apart, the gait at ``offset`` from it), or None where
    its first stride has no suspension, or the paws that lift last before it were not down when
    it resumed. They stay down for as much of the suspension as ``STRIDE_SHARE`` of their swing
    allows, and no more than they have been down in the gait (held back further, they would be
    in their swing before it)."""
    time = np.arange(len(phase)) * dt
    resumed = float(phase[start]) + offset
    ahead = resumed + np.linspace(0.0, 1.0, _STRIDE_SAMPLES)
    stance, _ = stance_schedule(ahead, gait.offsets, gait.duty)
    up = ~stance.any(axis=1)
    lifted = int(np.argmax(up))                      # the suspension's first sample, 0 without one
    if lifted == 0:
        return None
    landed = lifted + int(np.argmax(~up[lifted:]))
    paws = stance[lifted - 1]
    if landed == lifted or (paws & ~stance[0]).any():
        return None
    into_stance = np.mod(resumed - gait.offsets[paws], 1.0)
    shift = min(float(ahead[landed] - ahead[lifted]), STRIDE_SHARE * float((1.0 - gait.duty[paws]).min()),
                float(into_stance.min()))
    if shift <= 0.0:
        return None
    touchdown = ahead[lifted] + float((1.0 - np.mod(ahead[lifted] - gait.offsets[paws], 1.0)).min())

    def instant(reached):
        return float(np.interp(reached - offset, phase, time))

    return LandingStride(paws=paws, shift=shift, lifts=instant(ahead[lifted] + shift), lands=instant(touchdown))


def alignment_after_jump(gait: Gait, phase: float, period: float, down: np.ndarray) -> float:
    """The phase shift that starts the gait after a jump, whose paws have been on the ground
    for ``down`` (4,) seconds at its end: each paw the gait keeps planted stays so only as long
    as the gait's own stance, counted from its landing, so that the body does not outrun it;
    among the shifts that manage that best, the one that keeps the most paws down."""
    shifts = ALIGNMENT_SHIFTS
    stance, progress = stance_schedule(phase + shifts, gait.offsets, gait.duty)
    left = np.where(stance, (1.0 - progress) * gait.duty[None, :] * period, 0.0)   # s still to go
    over = np.maximum(down[None, :] + left - gait.duty[None, :] * period, 0.0).max(axis=1)
    best = np.flatnonzero(over <= over.min() + 1e-9)
    chosen = shifts[best[np.argmax(stance[best].sum(axis=1))]]
    return float(chosen if chosen <= 0.5 else chosen - 1.0)


def land(arrays, start, end, dt) -> int:
    """Blend ``arrays`` from the jump's last posture into the gait after it; return the blend's length."""
    angles, yaw = arrays.angles, arrays.yaw
    length = min(end - start, max(2, int(round(LANDING_BLEND / dt))))
    frames = slice(start, start + length)
    w = smoothstep((np.arange(length) + 1) / length)
    angles[frames] = (1.0 - w)[:, None, None] * angles[start - 1] + w[:, None, None] * angles[frames]
    yaw[frames] = w[:, None] * yaw[frames]
    return length
