"""Joint motion over time from per-frame control values (no bpy).

This is the joint-angle half of the paper's motion generation: gait functions read at an
accumulated phase, scaled by alpha, twisted for the turn, blended across gait changes, and kept
free of jumps when a control value changes mid-cycle. Placing the body in the world from these
angles is the contact solver's job.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contact import smoothstep
from .gait import (
    LEG_TWIST_BONES, Gait, GaitFunction, accumulate_phase, leg_twist, slew_limit, stance_schedule,
    twist_amplitude)
from .rigspec import PAW_ORDER, Rig
from .skeleton import axis_angle_matrix, euler_xyz_matrix

_STEADY_CYCLES = 3   # the steady motion after a change is measured over this many strides
_ALIGNMENT_STEPS = 200
_MIN_SLEW = 1e-3     # rad per frame, so that every transient ends
JUMP_BLEND = 0.15    # fraction of a jump over which its postures take over from the gait
PUSH_PASS = 0.35     # m the body travels over the pushing hind paw [EST]
LANDING_PASS = 0.5   # m it travels over the landing forepaws [EST]
PUSH_TIME = (0.08, 0.30)      # s, bounds on the push
LANDING_TIME_RANGE = (0.15, 0.40)  # s, bounds on the landing


def jump_times(flight: float, speed: float) -> np.ndarray:
    """(3,) ends of a jump's take-off, flight and landing, s: the push and the landing last as
    long as the body takes to pass over the planted paws at ``speed``."""
    speed = max(speed, 0.1)
    push = float(np.clip(PUSH_PASS / speed, *PUSH_TIME))
    landing = float(np.clip(LANDING_PASS / speed, *LANDING_TIME_RANGE))
    return np.cumsum([push, flight, landing])
LANDING_BLEND = 0.15  # s over which the gait takes over from the landing posture


@dataclass
class JointMotion:
    phase: np.ndarray      # (F,) phase of the gait in effect (LH touchdown = 0)
    angles: np.ndarray     # (F, J, 3) local joint angles, radians
    yaw: np.ndarray        # (F, 4) leg twists, LF, RF, LH, RH, radians
    stance: np.ndarray     # (F, 4) bool
    progress: np.ndarray   # (F, 4) progress through the current stance or swing
    gait: np.ndarray       # (F,) gait name in effect (the new one from mid-blend on)
    jumps: np.ndarray      # (N, 2) first frame and end frame of each jump
    alpha: np.ndarray      # (F,) alpha in effect, a jump's own during the jump


class JointTrack:
    """Evaluates joint motion for one rig and its gaits."""

    def __init__(self, rig: Rig, gaits: dict[str, Gait]):
        self.rig = rig
        self.gaits = gaits
        self.functions = {name: GaitFunction(g, rig) for name, g in gaits.items() if g.kind == "cyclic"}
        self.jumps = {name: GaitFunction(g, rig) for name, g in gaits.items() if g.kind == "jump"}
        self.twist_bones = np.array([rig.index(b) for b in LEG_TWIST_BONES])

    def evaluate(self, gait_names, alpha, period, turn_degrees, fps: float, start_phase: float = 0.0,
                 jumps=()) -> JointMotion:
        """Joint motion for per-frame controls. ``jumps`` are ``(frame, flight, alpha, speed)``: a
        jump asked for at ``frame``, ``flight`` seconds in the air, approached at ``speed``; it
        takes off from the next hind-paw touchdown of the gait it interrupts, so that a planted
        hind leg pushes, and its push and landing last as long as the body takes to pass over a
        planted paw at that speed."""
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
        jump_spans = []
        pending = sorted(jumps)
        offset = 0.0
        previous = None
        cursor = 0
        while cursor < F:
            name = gait_names[cursor]
            end = cursor + 1 + int(np.argmax(np.r_[gait_names[cursor + 1:] != name, True]))
            gait = self._gait(name)
            if previous in self.jumps:
                offset += self._alignment_after_jump(gait, phase[cursor] + offset)
            elif previous is not None and previous != name:
                offset += self._alignment(self.gaits[previous], gait, phase[cursor] + offset)
            jump = None
            if pending and pending[0][0] < end:
                wanted, flight, jump_alpha, speed = pending.pop(0)
                times = jump_times(flight, speed)
                length = int(np.ceil(times[-1] * fps)) + 1
                takeoff = self._next_hind_touchdown(gait, phase, offset, max(wanted, cursor + 1), F)
                if takeoff + length <= F:
                    end, jump = takeoff, (length, jump_alpha, times)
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
                length, jump_alpha, times = jump
                jump_name = next(iter(self.jumps))
                frames = slice(cursor, cursor + length)
                shift[frames] = offset
                alpha[frames] = jump_alpha
                active[frames] = asked[frames] = jump_name
                jumping[frames] = True
                self._jump(jump_name, name, cursor, cursor + length, phase, shift, alpha, turn, angles, yaw,
                           stance, progress, times, dt)
                jump_spans.append((cursor, cursor + length))
                previous, cursor = jump_name, cursor + length

        target = np.concatenate([angles.reshape(F, -1), yaw], axis=1)
        limited = self._limit_transients(target, settle, alpha, turn, period, asked, dt, jumping)
        return JointMotion(
            phase=phase + shift, angles=limited[:, : J * 3].reshape(F, J, 3), yaw=limited[:, J * 3:],
            stance=stance, progress=progress, gait=active,
            jumps=np.array(jump_spans, dtype=np.int64).reshape(-1, 2), alpha=alpha)

    def _jump(self, name, previous, start, end, phase, shift, alpha, turn, angles, yaw, stance, progress,
              times, dt):
        """A jump over frames start..end: its postures at normalised time u, the file's take-off,
        flight and landing phases stretched to last ``times`` (their ends, s), blended in from the
        gait it leaves. A paw planted when the jump begins stays planted until its take-off span
        ends (so the planted legs push); one in the air stays in the air; every paw lands at its
        landing span's start and stays down to the end."""
        gait, function = self.gaits[name], self.jumps[name]
        frames = slice(start, end)
        ends = [gait.phases[key][1] for key in ("takeoff", "flight", "landing")]
        u = np.interp(np.arange(end - start) * dt, np.r_[0.0, times], np.r_[0.0, ends])
        own = np.zeros((end - start, self.rig.bone_count, 3))
        own[:, gait.channel_bone, gait.channel_axis] = function.angles(u, alpha[frames])
        leaving, leaving_yaw, leaving_stance, _ = self._steady(
            previous, phase[frames] + shift[start - 1], alpha[start - 1:start].repeat(end - start), turn[frames])
        w = smoothstep(np.arange(end - start) / max(1, round(JUMP_BLEND * (end - start))))
        angles[frames] = (1.0 - w)[:, None, None] * leaving + w[:, None, None] * own
        yaw[frames] = (1.0 - w)[:, None] * leaving_yaw
        planted = leaving_stance[0]
        for k, paw in enumerate(PAW_ORDER):
            (push_start, push_end), (land_start, land_end) = gait.contact[paw]
            pushing = planted[k] & (u < push_end)
            landed = u >= land_start
            stance[frames, k] = pushing | landed
            progress[frames, k] = np.where(landed, 0.5 * (u - land_start) / (land_end - land_start),
                                           0.5 + 0.5 * u / push_end)

    def _next_hind_touchdown(self, gait: Gait, phase, offset, start, F) -> int:
        """The first frame from ``start`` on at which a hind paw of ``gait`` touches down."""
        frames = np.arange(start - 1, F)
        stance, _ = stance_schedule(phase[frames] + offset, gait.offsets, gait.duty)
        hind = stance[:, [PAW_ORDER.index("LH"), PAW_ORDER.index("RH")]]
        down = np.flatnonzero((hind[1:] & ~hind[:-1]).any(axis=1))
        return int(frames[1 + down[0]]) if down.size else F

    def _alignment_after_jump(self, gait: Gait, phase: float) -> float:
        """The phase shift that starts the gait with as many paws down as possible: the jump
        ends with all four planted."""
        shifts = np.arange(_ALIGNMENT_STEPS) / _ALIGNMENT_STEPS
        ahead = phase + shifts[:, None] + np.linspace(0.0, 0.1, 8)[None, :]
        down, _ = stance_schedule(ahead.ravel(), gait.offsets, gait.duty)
        best = shifts[np.argmax(down.reshape(_ALIGNMENT_STEPS, -1).sum(axis=1))]
        return float(best if best <= 0.5 else best - 1.0)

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
        """Rate-limit the frames after each step change of a control, or gait change, until the
        motion is back on its target; everywhere else the target is returned exactly.

        Each channel's limit is the largest per-frame change that channel takes in the steady
        motion at the new setting (and, across a gait change or where it is still at the new
        setting, at the old one too), measured on the target itself.
        """
        out = target.copy()
        F = len(target)
        steps = np.abs(np.diff(target, axis=0))                  # steps[i]: frame i -> i + 1
        changed = np.flatnonzero(
            (alpha[1:] != alpha[:-1]) | (turn[1:] != turn[:-1]) | (gait_names[1:] != gait_names[:-1])) + 1
        next_change = np.r_[changed[1:], F]
        jump_starts = np.flatnonzero(jumping & ~np.r_[False, jumping[:-1]])
        n = 0
        for start, following in zip(changed, next_change):
            if start < n or jumping[start] or jumping[start - 1]:
                continue  # inside a transient being followed, or a jump, which blends itself
            horizon = jump_starts[jump_starts > start][:1]
            horizon = int(horizon[0]) if horizon.size else F
            cycle = int(np.ceil(period[start] / dt))
            steady = slice(start + settle[start], min(following, start + settle[start] + _STEADY_CYCLES * cycle) - 1)
            limit = steps[steady].max(axis=0, initial=0.0)
            old = steps[max(0, start - cycle): start - 1].max(axis=0, initial=0.0)
            limit = np.maximum(limit, old) if settle[start] else np.where(limit == 0.0, old, limit)
            limit = np.maximum(limit, _MIN_SLEW)
            n = start
            current = out[n - 1]
            while n < horizon:
                stop = min(horizon, n + 32)
                block = slew_limit(target[n:stop], current, limit)
                out[n:stop] = block
                current = block[-1]
                settled = np.flatnonzero(np.all(block == target[n:stop], axis=1))
                if settled.size:
                    n = n + settled[0] + 1
                    break
                n = stop
        return out

    def compose(self, skeleton, angles: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """(F, J, 3, 3) local rotations: Euler XYZ angles, then each leg's yaw about the body's
        vertical axis at its shoulder or hip."""
        rotations = euler_xyz_matrix(angles)
        up_local = np.einsum("jba,b->ja", skeleton.rest[self.twist_bones, :3, :3], np.array([0.0, 0.0, 1.0]))
        twist = axis_angle_matrix(up_local[None, :, :], yaw)       # (F, 4, 3, 3)
        rotations[:, self.twist_bones] = twist @ rotations[:, self.twist_bones]
        return rotations
