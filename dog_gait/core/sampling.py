"""Frames as samples of the engine's motion in time (no bpy).

The engine runs every course at one rate, :data:`~.course.ENGINE_RATE` samples a second, whatever
the frame rate asked for, so that a course is one motion in time: its contacts, flights and body
placement do not move with the frames. A frame rate that divides the engine's (24, 30, 40, 60,
120 fps) puts every frame on a sample, and the frame is that sample exactly; any other (25, 50,
29.97 fps, or above the engine's rate) falls between two, and the frame blends them: positions
linearly, rotations along the shorter arc (normalised quaternion interpolation), and what
cannot be blended (contacts, the gait, the controls in effect) from the nearer sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .skeleton import matrix_to_quaternion, quaternion_matrix

_ON_SAMPLE = 1e-6      # of a sample step: a frame this close to a sample is on it


@dataclass(frozen=True)
class Sampling:
    """Where each of F frames falls among the engine's samples."""

    low: np.ndarray        # (F,) the sample at or before the frame
    weight: np.ndarray     # (F,) how far on towards the next sample, in [0, 1); 0 on a sample
    nearest: np.ndarray    # (F,) the nearer of the two

    @property
    def exact(self) -> bool:
        """Every frame is on a sample."""
        return not self.weight.any()

    def __getitem__(self, frames) -> Sampling:
        return Sampling(low=self.low[frames], weight=self.weight[frames], nearest=self.nearest[frames])

    def values(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame values of ``samples`` (S, ...), blended linearly."""
        if self.exact:
            return samples[self.low]
        high = np.minimum(self.low + 1, len(samples) - 1)
        w = self.weight.reshape((-1,) + (1,) * (samples.ndim - 1))
        return (1.0 - w) * samples[self.low] + w * samples[high]

    def states(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame values of ``samples`` (S, ...) that do not blend: the nearer sample's."""
        return samples[self.nearest]

    def quaternions(self, samples: np.ndarray) -> np.ndarray:
        """Per-frame unit quaternions (..., 4) of ``samples`` (S, ..., 4), along the shorter arc."""
        if self.exact:
            return samples[self.low]
        return along_shorter_arc(samples[self.low], samples[np.minimum(self.low + 1, len(samples) - 1)], self.weight)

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


def along_shorter_arc(low: np.ndarray, high: np.ndarray, weight) -> np.ndarray:
    """Unit quaternions (..., 4) ``weight`` (a number, or one per leading entry) of the way from
    ``low`` to ``high``, the shorter way round."""
    high = np.where((low * high).sum(axis=-1, keepdims=True) < 0.0, -high, high)
    w = np.reshape(weight, np.shape(weight) + (1,) * (low.ndim - np.ndim(weight)))
    q = (1.0 - w) * low + w * high
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def sampling(frame_count: int, fps: float, rate: float, sample_count: int) -> Sampling:
    """Where frames 0..``frame_count`` - 1 at ``fps`` fall among ``sample_count`` samples at ``rate``."""
    at = np.arange(frame_count) * (rate / fps)
    on = np.round(at)
    at = np.where(np.abs(at - on) < _ON_SAMPLE, on, at)
    low = np.minimum(np.floor(at).astype(np.int64), sample_count - 1)
    weight = np.where(low < sample_count - 1, at - low, 0.0)
    nearest = np.minimum(np.round(at).astype(np.int64), sample_count - 1)
    return Sampling(low=low, weight=weight, nearest=nearest)
