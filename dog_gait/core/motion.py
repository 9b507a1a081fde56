"""Joint motion over time from per-frame control values (no bpy).

This is the joint-angle half of the paper's motion generation: gait functions read at an
accumulated phase, scaled by alpha, twisted for the turn, blended across gait changes, and kept
free of jumps when a control value changes mid-cycle. Placing the body in the world from these
angles is the contact solver's job.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .jump import JumpTiming
from .gait import (
    SLOPE_MARGIN, Gait, GaitFunction, accumulate_phase, leg_twist, slew_limit, stance_schedule, twist_amplitude)
from .names import FORE, HIND, PAW_ORDER, TWIST_BONES, girdle, paws_of
from .rigspec import Rig
from .skeleton import Skeleton, axis_angle_matrix, euler_xyz_matrix, euler_xyz_quaternion, quaternion_product
from .timeline import smoothstep

_STEADY_CYCLES = 3   # the steady motion after a change is measured over this many strides
_ALIGNMENT_STEPS = 200
_MIN_SLEW = 1e-3     # rad per frame, so that every transient ends
JUMP_BLEND = 0.15    # fraction of a jump over which its postures take over from the gait
PUSH_TIME = (0.04, 0.30)      # s, bounds on the push
PUSH_FRAMES = 2      # frames at least that a push leaves the planted paw down, room to launch from
LANDING_TIME_RANGE = (0.02, 0.40)  # s, bounds on the landing
LANDING_BLEND = 0.15  # s over which the gait takes over from the landing posture
_CLOCK_SAMPLES = 401  # normalised times at which a jump's paw sweep is measured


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


@dataclass
class JointMotion:
    phase: np.ndarray      # (F,) phase of the gait in effect (LH touchdown = 0)
    angles: np.ndarray     # (F, J, 3) local joint angles, radians
    yaw: np.ndarray        # (F, 4) leg twists, LF, RF, LH, RH, radians
    stance: np.ndarray     # (F, 4) bool
    progress: np.ndarray   # (F, 4) progress through the current stance or swing
    gait: np.ndarray       # (F,) gait name in effect (the new one from mid-blend on)
    jumps: np.ndarray      # (N, 2) first frame and end frame of each jump
    timings: tuple         # (N,) JumpTiming of each jump
    alpha: np.ndarray      # (F,) alpha in effect, a jump's own during the jump


class JointTrack:
    """Evaluates joint motion for one rig and its gaits."""

    def __init__(self, rig: Rig, gaits: dict[str, Gait]):
        self.rig = rig
        self.gaits = gaits
        self.functions = {name: GaitFunction(g, rig) for name, g in gaits.items() if g.kind == "cyclic"}
        self.jumps = {name: GaitFunction(g, rig) for name, g in gaits.items() if g.kind == "jump"}
        self.twist_bones = np.array([rig.index(b) for b in TWIST_BONES])
        self._skeleton = Skeleton(rig)
        self._sweeps: dict[tuple[str, float], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def jump_clock(self, name: str, flight: float, alpha: float, approach: float, air: float,
                   lag: float = 0.0, dt: float = 0.0) -> JumpClock:
        """The clock of jump gait ``name`` at ``alpha``: a push that takes the body from the
        ``approach`` speed to the ``air`` speed (m/s, over the ground), ``flight`` seconds in the
        air, and a landing that brings it back to the approach speed, each speed changing evenly
        with time. With a frame step ``dt``, the push is drawn out or cut (by half a frame at
        most) so that the jump, begun ``lag`` seconds before a frame, leaves the ground exactly on
        a frame: wherever the frames fall, the last frame down is then as far through the push."""
        gait = self.gaits[name]
        takeoff = max(gait.contact[paw][0][1] for paw in PAW_ORDER if girdle(paw) == HIND)
        touchdown = min(gait.contact[paw][1][0] for paw in PAW_ORDER)
        hind, fore, _ = self._sweep(name, alpha)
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
                length = max(float(np.round((length - lag) / dt)), PUSH_FRAMES) * dt + lag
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

    def _sweep(self, name, alpha):
        """(hind, fore, height): how far behind the centre of mass, in the body frame, the hind
        paws and the forepaws are (M,), and how far below it each paw is (M, 4), at each of the
        jump's normalised times, at ``alpha``."""
        key = (name, round(float(alpha), 9))
        if key not in self._sweeps:
            gait, function = self.gaits[name], self.jumps[name]
            grid = np.linspace(0.0, 1.0, _CLOCK_SAMPLES)
            angles = np.zeros((len(grid), self.rig.bone_count, 3))
            angles[:, gait.channel_bone, gait.channel_axis] = function.angles(grid, alpha)
            skeleton = self._skeleton
            world = skeleton.forward(self.compose(skeleton, angles, np.zeros((len(grid), 4))),
                                     np.broadcast_to(skeleton.rest_root(), (len(grid), 4, 4)))
            # How far behind the centre of mass: a planted paw's sweep is the body's travel.
            relative = skeleton.paws(world) - skeleton.centre_of_mass(world)[:, None, :]
            back = relative[..., 1]                               # +Y is backwards: the dog faces -Y
            self._sweeps[key] = (back[:, list(paws_of(HIND))].mean(axis=1), back[:, list(paws_of(FORE))].mean(axis=1),
                                 -relative[..., 2])
        return self._sweeps[key]

    def evaluate(self, gait_names, alpha, period, turn_degrees, fps: float, start_phase: float = 0.0,
                 jumps=()) -> JointMotion:
        """Joint motion for per-frame controls. ``jumps`` are ``(frame, flight, alpha, approach,
        air)``: a jump asked for at ``frame``, ``flight`` seconds in the air, approached at
        ``approach`` m/s and flown at ``air`` m/s over the ground (see :meth:`jump_clock`); it takes
        off from the next hind-paw touchdown of the gait it interrupts, so that a planted hind leg
        pushes."""
        gait_names = np.asarray(gait_names, dtype=object)
        alpha = np.array(alpha, dtype=float)
        period = np.asarray(period, dtype=float)
        turn = np.radians(np.asarray(turn_degrees, dtype=float))
        F = len(alpha)
        J = self.rig.bone_count
        dt = 1.0 / fps
        phase = accumulate_phase(period, dt, start_phase)

        shift = np.zeros(F)                  # phase offset of the gait in effect
        angles = np.zeros((F, J, 3))
        stance = np.zeros((F, 4), dtype=bool)
        progress = np.zeros((F, 4))
        yaw = np.zeros((F, 4))
        settle = np.zeros(F, dtype=np.int64)   # frames a blend starting here takes
        active = gait_names.copy()           # the gait in effect, switching mid-blend
        asked = gait_names.copy()            # the gait asked for, with the jumps in it
        jumping = np.zeros(F, dtype=bool)    # jump frames and the blend out of them
        jump_spans, timings = [], []
        pending = sorted(jumps)
        offset = 0.0
        down = np.zeros(4)                   # s each paw has been down at the last jump's end
        previous = None
        cursor = 0
        while cursor < F:
            name = gait_names[cursor]
            end = cursor + 1 + int(np.argmax(np.r_[gait_names[cursor + 1:] != name, True]))
            gait = self._gait(name)
            if previous in self.jumps:
                offset += self._alignment_after_jump(gait, phase[cursor] + offset, period[cursor], down)
            elif previous is not None and previous != name:
                offset += self._alignment(self.gaits[previous], gait, phase[cursor] + offset)
            jump = None
            if pending and pending[0][0] < end:
                wanted, flight, jump_alpha, approach, air = pending.pop(0)
                takeoff, lag = self._next_hind_touchdown(gait, phase, offset, max(wanted, cursor + 1), F, dt)
                clock = self.jump_clock(next(iter(self.jumps)), flight, jump_alpha, approach, air, lag, dt)
                length = int(np.ceil((clock.duration - lag) * fps))
                if takeoff + length <= F:
                    end, jump = takeoff, (length, jump_alpha, clock, lag, air)
            frames = slice(cursor, end)
            shift[frames] = offset
            own = self._steady(name, phase[frames] + offset, alpha[frames], turn[frames])
            angles[frames], yaw[frames], stance[frames], progress[frames] = own
            if previous in self.jumps:
                jumping[cursor:cursor + self._land(cursor, end, dt, angles, yaw)] = True
            elif previous is not None and previous != name:
                settle[cursor] = self._blend_in(previous, cursor, end, phase, shift, alpha, turn, period, dt,
                                                angles, yaw, stance, progress, active)
            previous, cursor = name, end
            if jump is not None:
                length, jump_alpha, clock, lag, air = jump
                jump_name = next(iter(self.jumps))
                frames = slice(cursor, cursor + length)
                shift[frames] = offset
                alpha[frames] = jump_alpha
                active[frames] = asked[frames] = jump_name
                jumping[frames] = True
                timings.append(self._jump(jump_name, name, cursor, cursor + length, phase, shift, alpha, turn,
                                          angles, yaw, stance, progress, clock, lag, air, dt))
                jump_spans.append((cursor, cursor + length))
                landed = np.array([clock.at(self.gaits[jump_name].contact[paw][1][0]) for paw in PAW_ORDER])
                down = np.maximum(length * dt + lag - landed, 0.0)
                previous, cursor = jump_name, cursor + length

        target = np.concatenate([angles.reshape(F, -1), yaw], axis=1)
        limited = self._limit_transients(target, settle, alpha, turn, period, asked, dt, jumping)
        return JointMotion(
            phase=phase + shift, angles=limited[:, : J * 3].reshape(F, J, 3), yaw=limited[:, J * 3:],
            stance=stance, progress=progress, gait=active,
            jumps=np.array(jump_spans, dtype=np.int64).reshape(-1, 2),
            timings=tuple(timings), alpha=alpha)

    def _jump(self, name, previous, start, end, phase, shift, alpha, turn, angles, yaw, stance, progress,
              clock, lag, air, dt):
        """A jump over frames start..end, begun ``lag`` seconds before frame ``start`` (at the hind
        touchdown it leaves from, so that its timing does not depend on where the frames fall):
        its postures at normalised time u as ``clock`` runs it, blended in from the gait it
        leaves. A paw planted when the jump begins stays planted until its girdle's take-off span
        ends (the later of the pair's, so that a left and a right entry are mirror images) and
        pushes; one in the air stays in the air; every paw lands at its landing span's start and
        stays down to the end.
        Returns its timing: the last push ends and the first paws land between frames; it flies
        at ``air`` m/s."""
        gait, function = self.gaits[name], self.jumps[name]
        frames = slice(start, end)
        u = clock(np.arange(end - start) * dt + lag)
        own = np.zeros((end - start, self.rig.bone_count, 3))
        own[:, gait.channel_bone, gait.channel_axis] = function.angles(u, alpha[frames])
        leaving, leaving_yaw, leaving_stance, leaving_progress = self._steady(
            previous, phase[frames] + shift[start - 1], alpha[start - 1:start].repeat(end - start), turn[frames])
        w = smoothstep(np.arange(end - start) / max(1, round(JUMP_BLEND * (end - start))))
        angles[frames] = (1.0 - w)[:, None, None] * leaving + w[:, None, None] * own
        yaw[frames] = (1.0 - w)[:, None] * leaving_yaw
        planted = leaving_stance[0]
        girdle_push = {paw: max(gait.contact[other][0][1] for other in PAW_ORDER if girdle(other) == girdle(paw))
                       for paw in PAW_ORDER}
        # A paw that was down before the step the jump leaves from lifts when the gait would have
        # lifted it, if that comes first: held through the whole push, it would be left behind.
        cycles = (phase[start] - phase[start - 1]) / dt                    # strides per second
        entering = planted & ~stance[start - 1]
        remaining = np.where(entering, np.inf,
                             (1.0 - leaving_progress[0]) * self.gaits[previous].duty / max(cycles, 1e-9))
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
        below = self._sweep(name, alpha[start])[2][:, lands].mean(axis=1)
        height = float(np.interp(clock.touchdown, np.linspace(0.0, 1.0, _CLOCK_SAMPLES), below))
        return JumpTiming(first=start, end=end, takeoff=began + lifted,
                          touchdown=began + clock.at(clock.touchdown), speed=float(air), landing_height=height)

    def _next_hind_touchdown(self, gait: Gait, phase, offset, start, F, dt) -> tuple[int, float]:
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

    def _alignment_after_jump(self, gait: Gait, phase: float, period: float, down: np.ndarray) -> float:
        """The phase shift that starts the gait after a jump, whose paws have been on the ground
        for ``down`` (4,) seconds at its end: each paw the gait keeps planted stays so only as long
        as the gait's own stance, counted from its landing, so that the body does not outrun it;
        among the shifts that manage that best, the one that keeps the most paws down."""
        shifts = np.arange(_ALIGNMENT_STEPS) / _ALIGNMENT_STEPS
        stance, progress = stance_schedule(phase + shifts, gait.offsets, gait.duty)
        left = np.where(stance, (1.0 - progress) * gait.duty[None, :] * period, 0.0)   # s still to go
        over = np.maximum(down[None, :] + left - gait.duty[None, :] * period, 0.0).max(axis=1)
        best = np.flatnonzero(over <= over.min() + 1e-9)
        chosen = shifts[best[np.argmax(stance[best].sum(axis=1))]]
        return float(chosen if chosen <= 0.5 else chosen - 1.0)

    def _land(self, start, end, dt, angles, yaw) -> int:
        """Blend from the jump's last posture into the gait after it; return the blend's length."""
        length = min(end - start, max(2, int(round(LANDING_BLEND / dt))))
        frames = slice(start, start + length)
        w = smoothstep((np.arange(length) + 1) / length)
        angles[frames] = (1.0 - w)[:, None, None] * angles[start - 1] + w[:, None, None] * angles[frames]
        yaw[frames] = w[:, None] * yaw[frames]
        return length

    def _gait(self, name) -> Gait:
        if name not in self.functions:
            known = ", ".join(sorted(self.functions))
            raise KeyError(f"unknown gait '{name}' (known: {known})")
        return self.gaits[name]

    def _steady(self, name, phase, alpha, turn):
        """Angles (M, J, 3), yaw (M, 4), stance and progress of one gait at steady controls."""
        gait, function = self.gaits[name], self.functions[name]
        angles = np.zeros((len(phase), self.rig.bone_count, 3))
        angles[:, gait.channel_bone, gait.channel_axis] = function.angles(phase, alpha)
        stance, progress = stance_schedule(phase, gait.offsets, gait.duty)
        yaw = leg_twist(progress, stance, twist_amplitude(turn, gait)[:, None])
        return angles, yaw, stance, progress

    def _alignment(self, old: Gait, new: Gait, phase: float) -> float:
        """The phase shift of the new gait that best keeps each paw's stance over the next stride,
        so that a planted paw is not dragged by the change."""
        ahead = phase + np.linspace(0.0, 1.0, 64, endpoint=False)
        old_stance, _ = stance_schedule(ahead, old.offsets, old.duty)
        shifts = np.arange(_ALIGNMENT_STEPS) / _ALIGNMENT_STEPS
        new_stance, _ = stance_schedule((ahead[None, :] + shifts[:, None]).ravel(), new.offsets, new.duty)
        weights = np.linspace(1.0, 0.2, len(ahead))[None, :, None]   # the near future matters most
        agreement = ((new_stance.reshape(_ALIGNMENT_STEPS, len(ahead), 4) == old_stance[None]) * weights).sum(axis=(1, 2))
        best = shifts[np.argmax(agreement + 1e-6 * np.cos(2 * np.pi * shifts))]
        return float(best if best <= 0.5 else best - 1.0)

    def _blend_in(self, old, start, end, phase, shift, alpha, turn, period, dt,
                  angles, yaw, stance, progress, active) -> int:
        """Blend from the old gait into the new over one stride of the new gait; return its length."""
        length = max(2, int(round(period[start] / dt)))
        stop = min(end, start + length)
        frames = slice(start, stop)
        old_shift = shift[start - 1]
        old_angles, old_yaw, old_stance, old_progress = self._steady(
            old, phase[frames] + old_shift, alpha[frames], turn[frames])
        w = smoothstep((np.arange(start, stop) - start + 1) / length)
        angles[frames] = (1.0 - w)[:, None, None] * old_angles + w[:, None, None] * angles[frames]
        yaw[frames] = (1.0 - w)[:, None] * old_yaw + w[:, None] * yaw[frames]
        early = w < 0.5
        stance[frames][early] = old_stance[early]
        progress[frames][early] = old_progress[early]
        active[frames][early] = old
        shift[frames][early] = old_shift
        return stop - start

    def _limit_transients(self, target, settle, alpha, turn, period, gait_names, dt, jumping):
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
                steady = slice(start + settle[start], min(following, start + settle[start] + _STEADY_CYCLES * cycle) - 1)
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
