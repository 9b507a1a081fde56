"""Joint motion over time from per-frame control values (no bpy).

This is the joint-angle half of the paper's motion generation: gait functions read at an
accumulated phase, scaled by alpha, twisted for the turn, blended across gait changes, and kept
free of jumps when a control value changes mid-cycle. Placing the body in the world from these
angles is the contact solver's job.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gait import (
    LEG_TWIST_BONES, Gait, GaitFunction, accumulate_phase, leg_twist, slew_limit, stance_schedule,
    twist_amplitude)
from .rigspec import Rig
from .skeleton import axis_angle_matrix, euler_xyz_matrix

_STEADY_CYCLES = 3   # the steady motion after a change is measured over this many strides
_ALIGNMENT_STEPS = 200
_MIN_SLEW = 1e-3     # rad per frame, so that every transient ends


@dataclass
class JointMotion:
    phase: np.ndarray      # (F,) phase of the gait in effect (LH touchdown = 0)
    angles: np.ndarray     # (F, J, 3) local joint angles, radians
    yaw: np.ndarray        # (F, 4) leg twists, LF, RF, LH, RH, radians
    stance: np.ndarray     # (F, 4) bool
    progress: np.ndarray   # (F, 4) progress through the current stance or swing
    gait: np.ndarray       # (F,) gait name in effect (the new one from mid-blend on)


class JointTrack:
    """Evaluates joint motion for one rig and its gaits."""

    def __init__(self, rig: Rig, gaits: dict[str, Gait]):
        self.rig = rig
        self.gaits = gaits
        self.functions = {name: GaitFunction(g, rig) for name, g in gaits.items() if g.kind == "cyclic"}
        self.twist_bones = np.array([rig.index(b) for b in LEG_TWIST_BONES])

    def evaluate(self, gait_names, alpha, period, turn_degrees, fps: float, start_phase: float = 0.0) -> JointMotion:
        gait_names = np.asarray(gait_names, dtype=object)
        alpha = np.asarray(alpha, dtype=float)
        period = np.asarray(period, dtype=float)
        turn = np.radians(np.asarray(turn_degrees, dtype=float))
        F = len(alpha)
        J = self.rig.bone_count
        dt = 1.0 / fps
        phase = accumulate_phase(period, dt, start_phase)

        starts = np.flatnonzero(np.r_[True, gait_names[1:] != gait_names[:-1]])
        ends = np.r_[starts[1:], F]
        shift = np.zeros(F)                  # phase offset of the gait in effect
        angles = np.zeros((F, J, 3))
        stance = np.zeros((F, 4), dtype=bool)
        progress = np.zeros((F, 4))
        yaw = np.zeros((F, 4))
        settle = np.zeros(F, dtype=np.int64)   # frames a blend starting here takes
        active = gait_names.copy()
        offset = 0.0
        previous = None
        for start, end in zip(starts, ends):
            name = gait_names[start]
            gait = self._gait(name)
            if previous is not None:
                offset += self._alignment(self.gaits[previous], gait, phase[start] + offset)
            frames = slice(start, end)
            shift[frames] = offset
            own = self._steady(name, phase[frames] + offset, alpha[frames], turn[frames])
            angles[frames], yaw[frames], stance[frames], progress[frames] = own
            if previous is not None:
                settle[start] = self._blend_in(previous, start, end, phase, shift, alpha, turn, period, dt,
                                               angles, yaw, stance, progress, active)
            previous = name

        target = np.concatenate([angles.reshape(F, -1), yaw], axis=1)
        limited = self._limit_transients(target, settle, alpha, turn, period, gait_names, dt)
        return JointMotion(
            phase=phase + shift, angles=limited[:, : J * 3].reshape(F, J, 3), yaw=limited[:, J * 3:],
            stance=stance, progress=progress, gait=active)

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
        u = (np.arange(start, stop) - start + 1) / length
        w = u * u * (3.0 - 2.0 * u)
        angles[frames] = (1.0 - w)[:, None, None] * old_angles + w[:, None, None] * angles[frames]
        yaw[frames] = (1.0 - w)[:, None] * old_yaw + w[:, None] * yaw[frames]
        early = w < 0.5
        stance[frames][early] = old_stance[early]
        progress[frames][early] = old_progress[early]
        active[frames][early] = old
        shift[frames][early] = old_shift
        return stop - start

    def _limit_transients(self, target, settle, alpha, turn, period, gait_names, dt):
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
        n = 0
        for start, following in zip(changed, next_change):
            if start < n:
                continue  # already inside a transient that is being followed
            cycle = int(np.ceil(period[start] / dt))
            steady = slice(start + settle[start], min(following, start + settle[start] + _STEADY_CYCLES * cycle) - 1)
            limit = steps[steady].max(axis=0, initial=0.0)
            old = steps[max(0, start - cycle): start - 1].max(axis=0, initial=0.0)
            limit = np.maximum(limit, old) if settle[start] else np.where(limit == 0.0, old, limit)
            limit = np.maximum(limit, _MIN_SLEW)
            n = start
            current = out[n - 1]
            while n < F:
                stop = min(F, n + 32)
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
