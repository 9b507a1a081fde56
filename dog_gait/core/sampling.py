"""Frames as samples of the engine's motion in time (no bpy).

The engine runs a course at one rate, its ``engine_rate`` samples a second (by default
:data:`~.course.ENGINE_RATE`, 30), whatever the frame rate asked for, so that a course is one
motion in time: its contacts, flights and body placement do not move with the frames. A frame on
a sample (at the default rate every frame at 30 or 15 fps, every other one at 60, every fourth
at 24) is that sample exactly. Between two samples, what moves
smoothly (the joint angles, the body's turn) follows a cubic through the four samples around the
frame, so that its speed changes smoothly from frame to frame: Catmull-Rom, which carries a free
fall's parabola exactly. The centre of mass, whose acceleration is what a landing or a push is
judged by, takes the cubic spline through every sample (:func:`spline_tangents`), whose
acceleration has no step at the samples. Rotations take the same cubic in their quaternions, kept on one
side of the sphere, normalised. What cannot be blended (the gait, the controls in effect) comes
from the nearer sample, and a state that must hold over the whole step (a paw planted) from
both. What must hold exactly between samples (a planted paw) is not interpolated here: the
simulation solves the legs again at the frame's own time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded

from .skeleton import matrix_to_quaternion, quaternion_matrix
from .timeline import hermite

_ON_SAMPLE = 1e-6      # of a sample step: a frame this close to a sample is on it


@dataclass(frozen=True)
class Sampling:
    """Where each of F frames falls among the engine's S samples."""

    low: np.ndarray        # (F,) the sample at or before the frame
    weight: np.ndarray     # (F,) how far on towards the next sample, in [0, 1); 0 on a sample
    nearest: np.ndarray    # (F,) the nearer of the two
    count: int             # S

    @property
    def exact(self) -> bool:
        """Every frame is on a sample."""
        return not self.weight.any()

    def __getitem__(self, frames) -> Sampling:
        return Sampling(low=self.low[frames], weight=self.weight[frames], nearest=self.nearest[frames],
                        count=self.count)

    def around(self) -> np.ndarray:
        """(4, F) the samples a frame's cubic runs through: the one before its step, the step's two
        and the one after (clipped to the course: :meth:`cubic` extends the course past its ends)."""
        return np.clip(self.low + np.arange(-1, 3)[:, None], 0, self.count - 1)

    def values(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame values of ``samples`` (S, ...), on the cubic between samples."""
        if self.exact:
            return samples[self.low]
        return self.cubic(samples[self.around()])

    def cubic(self, four: np.ndarray) -> np.ndarray:
        """Per-frame values from ``four`` (4, F, ...), each frame's samples as :meth:`around` gives
        them: the Catmull-Rom cubic, its tangent at each sample half the change across it. Past
        the course's first and last samples the course goes on as it was going (a sample one step
        beyond, on the line through the last two), so that the first and last steps keep their
        speed."""
        p0, p1, p2, p3 = four
        shape = (-1,) + (1,) * (p1.ndim - 1)
        p0 = np.where((self.low == 0).reshape(shape), 2.0 * p1 - p2, p0)
        p3 = np.where((self.low + 2 > self.count - 1).reshape(shape), 2.0 * p2 - p1, p3)
        return hermite(self.weight.reshape(shape), p1, 0.5 * (p2 - p0), p2, 0.5 * (p3 - p1))

    def hermite(self, samples: np.ndarray, tangents: np.ndarray) -> np.ndarray:
        """Per-frame values on the cubic Hermite through ``samples`` (S, ...) with ``tangents``
        (S, ..., per sample step) at them; with :func:`catmull_rom_tangents`, :meth:`cubic`'s."""
        after = np.minimum(self.low + 1, self.count - 1)
        s = self.weight.reshape((-1,) + (1,) * (samples.ndim - 1))
        return hermite(s, samples[self.low], tangents[self.low], samples[after], tangents[after])

    def states(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame values of ``samples`` (S, ...) that do not blend: the nearer sample's."""
        return samples[self.nearest]

    def clock(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame values of a clock (S,) that runs forward and may be set back (a gait's phase,
        at a change of gait): linear between its samples, the nearer one's across a setting back."""
        high = samples[np.minimum(self.low + 1, self.count - 1)]
        low = samples[self.low]
        return np.where(high >= low, low + self.weight * (high - low), samples[self.nearest])

    def throughout(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame flags from ``samples`` (S, ...) of a state that holds over a frame's whole
        step, so at both its samples (a paw planted: one that lifts off or touches down between
        them is moving)."""
        between = (self.weight > 0.0).reshape((-1,) + (1,) * (samples.ndim - 1))
        return samples[self.low] & (samples[np.minimum(self.low + 1, self.count - 1)] | ~between)

    def quaternions(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame unit quaternions (..., 4) of ``samples`` (S, ..., 4)."""
        if self.exact:
            return samples[self.low]
        return self.cubic_quaternions(samples[self.around()])

    def cubic_quaternions(self, four: np.ndarray) -> np.ndarray:
        """Per-frame unit quaternions from ``four`` (4, F, ..., 4), as :meth:`cubic` takes them,
        each turned to the side of the sphere of the one before (q and -q are one rotation)."""
        four = four.copy()
        for n in (0, 2, 3):
            reference = four[1] if n == 0 else four[n - 1]
            four[n] = np.where((four[n] * reference).sum(axis=-1, keepdims=True) < 0.0, -four[n], four[n])
        q = self.cubic(four)
        return q / np.linalg.norm(q, axis=-1, keepdims=True)

    def rotations(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame rotation matrices (..., 3, 3) of ``samples`` (S, ..., 3, 3)."""
        if self.exact:
            return samples[self.low]
        return quaternion_matrix(self.quaternions(matrix_to_quaternion(samples)))

    def transforms(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame rigid transforms (..., 4, 4) of ``samples`` (S, ..., 4, 4)."""
        if self.exact:
            return samples[self.low]
        out = np.zeros((len(self.low),) + samples.shape[1:])
        out[..., :3, :3] = self.rotations(samples[..., :3, :3])
        out[..., :3, 3] = self.values(samples[..., :3, 3])
        out[..., 3, 3] = 1.0
        return out


def catmull_rom_tangents(samples: np.ndarray) -> np.ndarray:
    """(S, ...) Catmull-Rom's tangent at each of ``samples`` (S, ...), per sample step: half the
    change across it, and at the first and last the step beside it (the course goes on as it was
    going, as :meth:`Sampling.cubic` extends it)."""
    tangents = np.empty_like(samples, dtype=float)
    if len(samples) < 2:
        tangents[:] = 0.0
        return tangents
    tangents[1:-1] = 0.5 * (samples[2:] - samples[:-2])
    tangents[0], tangents[-1] = samples[1] - samples[0], samples[-1] - samples[-2]
    return tangents


def spline_tangents(samples: np.ndarray, fixed: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(S, ...) the tangents, per sample step, of the cubic spline through ``samples`` (S, ...):
    the Hermite cubic through them whose second derivative is continuous at every sample but
    those where ``fixed`` (S,) holds the tangent at ``values`` (S, ...); the first and last
    samples' tangents are the steps beside them, as :func:`catmull_rom_tangents` has them. Its
    acceleration then changes by no step at the samples, so frames between them do not sharpen
    it as they get finer (Catmull-Rom's jumps at every sample)."""
    S = len(samples)
    tangents = catmull_rom_tangents(samples)
    if S < 3:
        return tangents
    held = fixed.copy()
    held[[0, -1]] = True
    tangents[fixed] = values[fixed]
    # m[i-1] + 4 m[i] + m[i+1] = 3 (p[i+1] - p[i-1]) where the tangent is free; m[i] = given where held.
    band = np.zeros((3, S))
    band[1] = np.where(held, 1.0, 4.0)
    band[0, 1:] = np.where(held[:-1], 0.0, 1.0)          # the row above's coefficient of the next
    band[2, :-1] = np.where(held[1:], 0.0, 1.0)          # the row below's coefficient of the one before
    rhs = np.empty_like(tangents)
    rhs[held] = tangents[held]
    free = np.flatnonzero(~held)
    rhs[free] = 3.0 * (samples[free + 1] - samples[free - 1])
    flat = solve_banded((1, 1), band, rhs.reshape(S, -1), check_finite=False)
    return flat.reshape(tangents.shape)


def sampling(frame_count: int, fps: float, rate: float, sample_count: int) -> Sampling:
    """Where frames 0..``frame_count`` - 1 at ``fps`` fall among ``sample_count`` samples at ``rate``."""
    at = np.arange(frame_count) * (rate / fps)
    on = np.round(at)
    at = np.where(np.abs(at - on) < _ON_SAMPLE, on, at)
    low = np.minimum(np.floor(at).astype(np.int64), sample_count - 1)
    weight = np.where(low < sample_count - 1, at - low, 0.0)
    nearest = np.minimum(np.floor(at + 0.5).astype(np.int64), sample_count - 1)   # halves round up
    return Sampling(low=low, weight=weight, nearest=nearest, count=sample_count)
