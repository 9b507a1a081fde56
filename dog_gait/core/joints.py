"""Joint motion over time from per-frame control values (no bpy).

This is the joint-angle half of the paper's motion generation: gait functions read at an
accumulated phase, scaled by alpha, twisted for the turn, blended across gait changes, with the
jumps asked for (:mod:`.jump`) written in, and kept free of jumps when a control value changes
mid-cycle. Placing the body in the world from these angles is :mod:`.placement`'s job.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .gait import (
    ALIGNMENT_SHIFTS, SLOPE_MARGIN, Gait, GaitFunction, accumulate_phase, leg_twist, slew_limit, stance_schedule,
    twist_amplitude)
from .jump import (
    INSTANT, JumpPostures, LeftGait, ScheduledJump, alignment_after_jump, gather_before, land, next_hind_touchdown,
    landing_stride)
from .names import PAW_ORDER, TWIST_BONES, leg_bone_names
from .rigspec import Rig
from .skeleton import (
    axis_angle_matrix, euler_xyz_matrix, euler_xyz_quaternion, quaternion_product, skeleton_of)
from .standing import STAND, short_swings, squaring_steps, stance_shifts
from .timeline import hold_last, smoothstep

_STEADY_CYCLES = 3   # the steady motion after a change is measured over this many strides
_MIN_SLEW = 1e-3     # rad per frame, so that every transient ends


@dataclass
class JointArrays:
    """The joint motion's working arrays over a course's F frames, as it is made."""

    phase: np.ndarray      # (F,) the accumulated phase, before each gait's shift
    shift: np.ndarray      # (F,) the phase offset of the gait in effect
    alpha: np.ndarray      # (F,) alpha in effect, a jump's own during the jump
    turn: np.ndarray       # (F,) radians per stride
    angles: np.ndarray     # (F, J, 3)
    yaw: np.ndarray        # (F, 4)
    stance: np.ndarray     # (F, 4) bool
    progress: np.ndarray   # (F, 4)
    active: np.ndarray     # (F,) the gait in effect, switching mid-blend
    asked: np.ndarray      # (F,) the gait asked for, with the jumps in it
    jumping: np.ndarray    # (F,) bool: jump frames and the blend out of them
    settle: np.ndarray     # (F,) frames a blend starting here takes
    pitch: np.ndarray      # (F,) radians, nose-up: the body's own pitch (a jump's)
    engaged: np.ndarray | None = None   # (F,) how far the gait is engaged (standing.py), None: fully


@dataclass
class JointMotion:
    phase: np.ndarray      # (F,) phase of the gait in effect (LH touchdown = 0)
    angles: np.ndarray     # (F, J, 3) local joint angles, radians
    yaw: np.ndarray        # (F, 4) leg twists, LF, RF, LH, RH, radians
    stance: np.ndarray     # (F, 4) bool
    progress: np.ndarray   # (F, 4) progress through the current stance or swing
    gait: np.ndarray       # (F,) gait name in effect (the new one from mid-blend on)
    jump_spans: np.ndarray  # (N, 2) first frame and end frame of each jump
    timings: tuple         # (N,) JumpTiming of each jump
    alpha: np.ndarray      # (F,) alpha in effect, a jump's own during the jump
    pitch: np.ndarray      # (F,) radians, nose-up: the body's own pitch about its centre of mass (a jump's)
    engaged: np.ndarray    # (F,) how far the gait is engaged, 0 standing (standing.py)


_JUMP = object()      # in evaluate: what came before was a jump


def joint_track(rig: Rig, gaits: dict[str, Gait]) -> JointTrack:
    """The :class:`JointTrack` of a rig and its gaits, made once for the runs of a course and
    its plans (the rig and the gaits hashed by identity; the few last kept), so that what it
    measures on first use (the gaits' rate bounds, the jump's postures) is measured once."""
    return _joint_track(rig, tuple(gaits.items()))


@lru_cache(maxsize=8)
def _joint_track(rig: Rig, gaits: tuple) -> JointTrack:
    return JointTrack(rig, dict(gaits))


class JointTrack:
    """Evaluates joint motion for one rig and its gaits."""

    def __init__(self, rig: Rig, gaits: dict[str, Gait]):
        self.rig = rig
        self.gaits = gaits
        self.functions = {name: GaitFunction(g, rig) for name, g in gaits.items() if g.kind == "cyclic"}
        self.twist_bones = np.array([rig.index(b) for b in TWIST_BONES])
        self.leg_bones = [np.array([rig.index(b) for b in leg_bone_names(paw) if b in rig.names], dtype=np.int64)
                          for paw in PAW_ORDER]
        skeleton = skeleton_of(rig)
        # The rig's jump gait (the first, if it has several).
        jump = next((g for g in gaits.values() if g.kind == "jump"), None)
        self.jump = None if jump is None else JumpPostures(
            jump, GaitFunction(jump, rig), skeleton, lambda angles, yaw: self.compose(skeleton, angles, yaw))

    def evaluate(self, gait_names, alpha, period, turn_degrees, fps: float, start_phase: float = 0.0,
                 jumps=(), engaged=None) -> JointMotion:
        """Joint motion for per-frame controls. ``jumps`` are the jumps asked for
        (:class:`~.course.JumpRequest`, their approach and air speeds known): each takes off from
        the next hind-paw touchdown of the gait it interrupts, so that a planted hind leg pushes,
        and the gait after it keeps down the paws that would lift last before its first suspension
        (:func:`~.jump.landing_stride`). ``engaged`` (F,) is how far the gait is engaged at each
        frame, for a standing start and a stop (:mod:`.standing`; fully, without it)."""
        gait_names = np.asarray(gait_names, dtype=object)
        alpha = np.array(alpha, dtype=float)
        period = np.asarray(period, dtype=float)
        turn = np.radians(np.asarray(turn_degrees, dtype=float))
        F = len(alpha)
        J = self.rig.bone_count
        dt = 1.0 / fps
        eased = _eased_across_gait_changes(gait_names, period, dt)
        if engaged is not None:
            with np.errstate(divide="ignore"):
                eased = eased / np.sqrt(engaged)     # the cadence slows as the gait goes (standing.py)
        phase = accumulate_phase(eased, dt, start_phase)

        arrays = JointArrays(phase=phase, shift=np.zeros(F), alpha=alpha, turn=turn, angles=np.zeros((F, J, 3)),
                             yaw=np.zeros((F, 4)), stance=np.zeros((F, 4), dtype=bool), progress=np.zeros((F, 4)),
                             active=gait_names.copy(), asked=gait_names.copy(), jumping=np.zeros(F, dtype=bool),
                             settle=np.zeros(F, dtype=np.int64), pitch=np.zeros(F),
                             engaged=None if engaged is None else np.asarray(engaged, dtype=float))
        shift, angles, yaw, stance, progress = arrays.shift, arrays.angles, arrays.yaw, arrays.stance, arrays.progress
        active, asked, jumping, settle = arrays.active, arrays.asked, arrays.jumping, arrays.settle
        jump_spans, timings = [], []
        pending = sorted(jumps, key=lambda request: request.frame)
        offset = 0.0
        down = np.zeros(4)                   # s each paw has been down at the last jump's end
        previous = None
        cursor = 0
        while cursor < F:
            name = gait_names[cursor]
            end = cursor + 1 + int(np.argmax(np.r_[gait_names[cursor + 1:] != name, True]))
            gait = self._gait(name)
            after_landing = None
            if previous == _JUMP:
                offset += alignment_after_jump(gait, phase[cursor] + offset, period[cursor], down)
                after_landing = landing_stride(gait, phase, offset, cursor, dt)
            elif previous is not None and previous != name:
                offset += self._alignment(self.gaits[previous], gait, phase[cursor] + offset)
            jump, gather = None, None
            if pending and pending[0].frame < end:
                request = pending.pop(0)
                earliest = max(request.frame, cursor + 1)
                takeoff, lag, gather = self._gathered(gait, phase, offset, earliest, cursor, F, dt)
                clock = self.jump.clock(request.flight, request.alpha, request.approach, request.air, lag, dt)
                length = int(np.ceil((clock.duration - lag) * fps))
                if takeoff + length <= F:
                    end, jump = takeoff, ScheduledJump(request=request, clock=clock, start=takeoff, length=length,
                                                       lag=lag, early=0.0 if gather is None else gather.early)
                else:
                    gather = None
            if after_landing is not None and after_landing.lands > end * dt:
                # Cut short by a change of gait or a jump, whose blend and gather take the gait
                # as it is (a course's keys are too far apart for it): none is begun.
                after_landing = None
            frames = slice(cursor, end)
            shift[frames] = offset
            own = self._steady(name, phase[frames] + offset, alpha[frames], turn[frames],
                               _leg_shifts((gather, after_landing), np.arange(cursor, end), dt),
                               _part(arrays.engaged, frames))
            angles[frames], yaw[frames], stance[frames], progress[frames] = own
            # The gathered swing and the swing the landing stride catches up in run faster than
            # the gait's rates: the jump's own, not transients to limit.
            if gather is not None:
                jumping[max(cursor, int(np.floor(gather.swung[gather.paws].min() / dt))):end] = True
            if after_landing is not None:
                catching_up = int(np.floor(after_landing.lifts / dt)), int(np.ceil(after_landing.lands / dt)) + 1
                jumping[catching_up[0]:min(end, catching_up[1])] = True
            if previous == _JUMP:
                jumping[cursor:cursor + land(arrays, cursor, end, dt)] = True
            elif previous is not None and previous != name:
                settle[cursor] = self._blend_in(arrays, previous, cursor, end, period, dt)
            previous, cursor = name, end
            if jump is not None:
                length = jump.length
                frames = slice(cursor, cursor + length)
                shift[frames] = offset
                alpha[frames] = jump.request.alpha
                active[frames] = asked[frames] = self.jump.gait.name
                jumping[frames] = True
                ahead = _leg_shifts((gather, after_landing), np.arange(cursor, cursor + length), dt)
                leaving = LeftGait(*self._steady(name, phase[frames] + shift[cursor - 1],
                                                 alpha[cursor - 1:cursor].repeat(length), turn[frames], ahead,
                                                 _part(arrays.engaged, frames)),
                                   duty=self.gaits[name].duty)
                timings.append(self.jump.write(arrays, jump, leaving, dt))
                jump_spans.append((cursor, cursor + length))
                down = np.maximum(length * dt + jump.lag - self.jump.landings(jump.clock), 0.0)
                previous, cursor = _JUMP, cursor + length

        if arrays.engaged is not None:
            held = short_swings(stance, arrays.engaged, dt)
            # A paw kept down holds its stance's progress (and its weight, eased out by then).
            progress[held] = hold_last(np.where(held, np.nan, progress))[held]
            stance[held] = True
            squaring = squaring_steps(np.arange(F) * dt, arrays.engaged)
            if squaring is not None:        # at rest after a stop, the paws step square one by one
                swinging, through = squaring
                stance[swinging], progress[swinging] = False, through[swinging]
        target = np.concatenate([angles.reshape(F, -1), yaw], axis=1)
        limited = self._limit_transients(target, arrays, period, dt)
        engaged = np.ones(F) if arrays.engaged is None else arrays.engaged
        active[engaged <= 0.0] = STAND
        return JointMotion(
            phase=phase + shift, angles=limited[:, : J * 3].reshape(F, J, 3), yaw=limited[:, J * 3:],
            stance=stance, progress=progress, gait=active,
            jump_spans=np.array(jump_spans, dtype=np.int64).reshape(-1, 2),
            timings=tuple(timings), alpha=alpha, pitch=arrays.pitch, engaged=engaged)

    def _gait(self, name) -> Gait:
        if name not in self.functions:
            known = ", ".join(sorted(self.functions))
            raise KeyError(f"unknown gait '{name}' (known: {known})")
        return self.gaits[name]

    def _steady(self, name, phase, alpha, turn, shifts=None, engaged=None):
        """Angles (M, J, 3), yaw (M, 4), stance and progress of one gait at steady controls; with
        ``shifts`` (M, 4), each paw's leg (its bones, stance, progress and twist) at the phase
        shifted by its own (a gather's, a landing stride's), where it has one; with ``engaged``
        (M,), the gait engaged that far (:mod:`.standing`: its motion scaled about the reference
        posture, each paw at its own point of the stretched stance or the shortened swing)."""
        gait = self.gaits[name]
        if engaged is not None:
            warp = stance_shifts(phase, gait.offsets, gait.duty, engaged)
            shifts = warp if shifts is None else shifts + warp
        angles, yaw, stance, progress = self._at_phase(name, phase, alpha, turn, engaged)
        shifted = np.flatnonzero(np.any(shifts, axis=0)) if shifts is not None else np.zeros(0, dtype=np.int64)
        # Paws shifted alike (a trot's diagonal pair) take one evaluation of the gait between them.
        for column in np.unique(shifts[:, shifted], axis=1).T if shifted.size else ():
            paws = shifted[(shifts[:, shifted] == column[:, None]).all(axis=0)]
            rows = np.flatnonzero(column)
            moved, moved_yaw, moved_stance, moved_progress = self._at_phase(
                name, phase[rows] + column[rows], alpha[rows], turn[rows], None if engaged is None else engaged[rows])
            bones = np.concatenate([self.leg_bones[k] for k in paws])
            angles[rows[:, None], bones] = moved[:, bones]
            yaw[rows[:, None], paws], stance[rows[:, None], paws], progress[rows[:, None], paws] = (
                moved_yaw[:, paws], moved_stance[:, paws], moved_progress[:, paws])
        return angles, yaw, stance, progress

    def _at_phase(self, name, phase, alpha, turn, engaged=None):
        """:meth:`_steady` of every paw at ``phase`` itself."""
        gait, function = self.gaits[name], self.functions[name]
        angles = np.zeros((len(phase), self.rig.bone_count, 3))
        values = function.angles(phase, alpha)
        twist = twist_amplitude(turn, gait)[:, None]
        if engaged is not None:
            values = function.reference + engaged[:, None] * (values - function.reference)
            twist = twist * engaged[:, None]
        angles[:, gait.channel_bone, gait.channel_axis] = values
        stance, progress = stance_schedule(phase, gait.offsets, gait.duty)
        return angles, leg_twist(progress, stance, twist), stance, progress

    @staticmethod
    def _gathered(gait: Gait, phase, offset, earliest: int, cursor: int, F: int, dt: float):
        """(first frame, lag, :class:`~.jump.Gather` or None) of a jump that leaves from the first
        hind touchdown from frame ``earliest`` on: where a suspension comes before that
        touchdown, its paws land earlier, at the last lift-off before it, and the jump begins
        there (the approach's last step gathered; its last swing eased in from no earlier than
        ``cursor``, where this run of the gait begins)."""
        frame, lag = next_hind_touchdown(gait, phase, offset, earliest, F, dt)
        gather = gather_before(gait, phase, offset, frame, lag, dt, since=cursor * dt) if frame < F else None
        if gather is None:
            return frame, lag, None
        first = int(np.ceil((gather.at - INSTANT) / dt))
        if first <= cursor:
            return frame, lag, None
        return first, max(first * dt - gather.at, 0.0), gather

    def _alignment(self, old: Gait, new: Gait, phase: float) -> float:
        """The phase shift of the new gait that best keeps each paw's stance over the next stride,
        so that a planted paw is not dragged by the change."""
        ahead = phase + np.linspace(0.0, 1.0, 64, endpoint=False)
        old_stance, _ = stance_schedule(ahead, old.offsets, old.duty)
        shifts = ALIGNMENT_SHIFTS
        new_stance, _ = stance_schedule((ahead[None, :] + shifts[:, None]).ravel(), new.offsets, new.duty)
        weights = np.linspace(1.0, 0.2, len(ahead))[None, :, None]   # the near future matters most
        same = new_stance.reshape(len(shifts), len(ahead), 4) == old_stance[None]
        agreement = (same * weights).sum(axis=(1, 2))
        best = shifts[np.argmax(agreement + 1e-6 * np.cos(2 * np.pi * shifts))]
        return float(best if best <= 0.5 else best - 1.0)

    def _blend_in(self, arrays: JointArrays, old: str, start: int, end: int, period, dt: float) -> int:
        """Blend ``arrays`` from the old gait into the new over one stride of the new gait; return
        its length."""
        phase, shift, alpha, turn = arrays.phase, arrays.shift, arrays.alpha, arrays.turn
        angles, yaw, stance, progress, active = arrays.angles, arrays.yaw, arrays.stance, arrays.progress, arrays.active
        w = _blend_weights(period, start, end, dt)
        stop = start + len(w)
        frames = slice(start, stop)
        old_shift = shift[start - 1]
        old_angles, old_yaw, old_stance, old_progress = self._steady(
            old, phase[frames] + old_shift, alpha[frames], turn[frames], engaged=_part(arrays.engaged, frames))
        angles[frames] = (1.0 - w)[:, None, None] * old_angles + w[:, None, None] * angles[frames]
        yaw[frames] = (1.0 - w)[:, None] * old_yaw + w[:, None] * yaw[frames]
        early = w < 0.5
        stance[frames][early] = old_stance[early]
        progress[frames][early] = old_progress[early]
        active[frames][early] = old
        shift[frames][early] = old_shift
        return stop - start

    def _limit_transients(self, target, arrays: JointArrays, period, dt):
        """Rate-limit the frames after a change of a control, or of the gait, where the motion
        would otherwise jump, until the motion is back on its target; everywhere else the target is
        returned exactly.

        After a change that then holds for at least a stride, each channel's limit is the largest
        per-frame change that channel takes in the steady motion at the new setting (and, across a
        gait change or where it is still at the new setting, at the old one too), measured on the
        target itself. Where the controls go on changing (a keyframed slider eased between its
        keys changes them on every frame), there is no steady motion to measure: a change is then
        limited only where it outruns the bound the gait's rates give at each frame's controls
        (:meth:`_step_bound`), and followed at that bound.
        """
        settle, alpha, turn, jumping = arrays.settle, arrays.alpha, arrays.turn, arrays.jumping
        gait_names = arrays.asked
        out = target.copy()
        F = len(target)
        steps = np.abs(np.diff(target, axis=0))                  # steps[i]: frame i -> i + 1
        changed = np.flatnonzero(
            (alpha[1:] != alpha[:-1]) | (turn[1:] != turn[:-1]) | (gait_names[1:] != gait_names[:-1])) + 1
        next_change = np.r_[changed[1:], F]
        inside = jumping[changed] | jumping[changed - 1]                  # a jump blends itself
        changed, next_change = changed[~inside], next_change[~inside]
        jump_starts = np.flatnonzero(jumping & ~np.r_[False, jumping[:-1]])
        cycles = np.ceil(period[changed] / dt).astype(np.int64)
        held = next_change - (changed + settle[changed]) > cycles      # a stride of steady motion to measure
        bound = self._step_bound(gait_names, alpha, turn, period, dt, jumping) if not held.all() else None
        # Where the controls go on changing, only a change that outruns the bound, or a gait's blend.
        attended = held | (settle[changed] > 0)
        if bound is not None:
            attended |= (steps[changed - 1] > bound[changed]).any(axis=1)
        n = 0
        for start, following, cycle, steady_after in zip(changed[attended], next_change[attended], cycles[attended],
                                                         held[attended]):
            if start < n:
                continue  # inside a transient being followed
            horizon = jump_starts[jump_starts > start][:1]
            horizon = int(horizon[0]) if horizon.size else F
            old = steps[max(0, start - cycle): start - 1].max(axis=0, initial=0.0)
            if steady_after:
                begin = start + settle[start]
                steady = slice(begin, min(following, begin + _STEADY_CYCLES * cycle) - 1)
                limit = steps[steady].max(axis=0, initial=0.0)
                limit = np.maximum(limit, old) if settle[start] else np.where(limit == 0.0, old, limit)
                limit, per_frame = np.maximum(limit, _MIN_SLEW), False
            else:
                # Each frame at the bound of its own controls; a channel that the new setting
                # leaves still goes back at the old one's rate, and a gait change's blend is
                # limited to the old gait's steps too.
                per_frame, before, floor = True, bound[start - 1], np.maximum(old if settle[start] else 0.0, _MIN_SLEW)
            n = start
            current = out[n - 1]
            length = 4          # most transients settle within a few frames; longer ones in longer blocks
            while n < horizon:
                stop = min(horizon, n + length)
                if per_frame:
                    own = bound[n:stop]
                    limit = np.maximum(np.where(own == 0.0, before, own), floor)
                block = slew_limit(target[n:stop], current, limit)
                out[n:stop] = block
                current = block[-1]
                settled = np.flatnonzero(np.all(block == target[n:stop], axis=1))
                if settled.size:
                    n = n + settled[0] + 1
                    break
                n, length = stop, min(2 * length, 64)
        return out

    def _step_bound(self, gait_names, alpha, turn, period, dt, jumping) -> np.ndarray:
        """(F, C) a bound on each channel's change per frame in the steady motion at each frame's
        gait and controls, and at the frame before's (so that a step between two settings is
        bounded by the faster): the gait's largest rates (:meth:`GaitFunction.slope_bound`) times
        the phase a frame advances; zero in jumps."""
        F, J = len(alpha), self.rig.bone_count
        bound = np.zeros((F, J * 3 + 4))
        phase_step = dt / period
        for name, function in self.functions.items():
            frames = np.flatnonzero((gait_names == name) & ~jumping)
            if not frames.size:
                continue
            gait = self.gaits[name]
            columns = gait.channel_bone * 3 + gait.channel_axis
            bound[frames[:, None], columns] = function.slope_bound(alpha[frames]) * phase_step[frames, None]
            # A leg's twist runs from +a to -a through its stance and back through its swing.
            rate = np.maximum(2.0 / gait.duty, np.pi / (1.0 - gait.duty))
            amplitude = np.abs(twist_amplitude(np.asarray(turn)[frames], gait))
            bound[frames, J * 3:] = SLOPE_MARGIN * amplitude[:, None] * rate[None, :] * phase_step[frames, None]
        bound[1:] = np.maximum(bound[1:], bound[:-1])
        return bound

    def compose(self, skeleton, angles: np.ndarray, yaw: np.ndarray, bones=None) -> np.ndarray:
        """(F, J, 3, 3) local rotations: Euler XYZ angles, then each leg's yaw about the body's
        vertical axis at its shoulder or hip. With ``bones``, only theirs: (F, len(bones), 3, 3)."""
        bones = np.arange(angles.shape[1]) if bones is None else bones
        return self.compose_bones(skeleton, angles[:, bones], yaw, bones)

    def compose_bones(self, skeleton, angles: np.ndarray, yaw: np.ndarray, bones: np.ndarray) -> np.ndarray:
        """:meth:`compose` of ``bones`` from their own angles (F, len(bones), 3)."""
        rotations = euler_xyz_matrix(angles)
        twisted, legs = np.nonzero(bones[:, None] == self.twist_bones[None, :])
        up_local = skeleton.rest[bones[twisted], 2, :3]    # the world's up in each bone's rest frame
        twist = axis_angle_matrix(up_local[None, :, :], yaw[:, legs])
        rotations[:, twisted] = twist @ rotations[:, twisted]
        return rotations

    def compose_quaternions(self, skeleton, angles: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """:meth:`compose` as unit quaternions (F, J, 4), (w, x, y, z) with w >= 0: the same
        rotations without the matrices."""
        quaternions = euler_xyz_quaternion(angles)
        up_local = skeleton.rest[self.twist_bones, 2, :3]
        half = 0.5 * yaw[..., None]
        twist = np.concatenate([np.cos(half), np.sin(half) * up_local], axis=-1)       # (F, 4, 4)
        quaternions[:, self.twist_bones] = quaternion_product(twist, quaternions[:, self.twist_bones])
        return np.where(quaternions[..., :1] < 0.0, -quaternions, quaternions)


def _part(values, frames: slice):
    """``values[frames]``, or None without ``values``."""
    return None if values is None else values[frames]


def _leg_shifts(steps, frames: np.ndarray, dt: float):
    """(M, 4) the phase shifts that ``steps`` (a jump's :class:`~.jump.Gather` and a
    :class:`~.jump.LandingStride`, None where there is none) give each paw at ``frames`` (M,),
    or None without any."""
    shifts = [step.shifts(frames * dt) for step in steps if step is not None]
    return sum(shifts) if shifts else None


def _eased_across_gait_changes(gait_names, period, dt: float):
    """The period the phase runs at: across a change of gait it eases from the old period to the
    new over the blend (one stride of the new gait), its rate weighted as the postures are.
    Stepped at the change, the old gait's steps ran at the new cadence before the new gait took
    over: a walk's swing into a trot ran 43 % faster than a walk's, a pop."""
    eased = period.copy()
    changes = np.flatnonzero(gait_names[1:] != gait_names[:-1]) + 1
    for change, end in zip(changes, np.r_[changes[1:], len(period)]):
        w = _blend_weights(period, change, end, dt)
        frames = slice(change, change + len(w))
        eased[frames] = 1.0 / ((1.0 - w) / period[change - 1] + w / period[frames])
    return eased


def _blend_weights(period, start: int, end: int, dt: float) -> np.ndarray:
    """The new gait's weight at each frame of a change of gait's blend, from ``start`` over one
    stride of the new gait (at least two frames), cut at ``end``."""
    length = max(2, int(round(period[start] / dt)))
    return smoothstep((np.arange(start, min(end, start + length)) - start + 1) / length)
