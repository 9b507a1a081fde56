"""Frame-by-frame bookkeeping shared by the placement, the flights and the leg solve (no bpy):
eases, runs of frames, the latest frame where something held, strides' averages."""

from __future__ import annotations

import numpy as np


def smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def smootherstep(u: np.ndarray) -> np.ndarray:
    """The quintic ease from 0 to 1: flat to its second derivative at both ends."""
    return quintic(np.clip(u, 0.0, 1.0), 0.0, 0.0, 1.0, 0.0)


def hermite(s, p1, m1, p2, m2):
    """The cubic from ``p1`` to ``p2`` with the tangents ``m1`` and ``m2`` (per unit of ``s``), at ``s``."""
    s2, s3 = s * s, s * s * s
    return (2 * s3 - 3 * s2 + 1) * p1 + (s3 - 2 * s2 + s) * m1 + (3 * s2 - 2 * s3) * p2 + (s3 - s2) * m2


def quintic(s, p1, m1, p2, m2):
    """The quintic from ``p1`` to ``p2`` with the tangents ``m1`` and ``m2`` (per unit of ``s``)
    and no curvature at either end, at ``s``: joined to what is still or straight at its ends,
    it bends without a step in its second derivative."""
    s3, s4, s5 = s ** 3, s ** 4, s ** 5
    return ((1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5) * p1 + (s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5) * m1
            + (-4.0 * s3 + 7.0 * s4 - 3.0 * s5) * m2 + (10.0 * s3 - 15.0 * s4 + 6.0 * s5) * p2)


def last_index(mask: np.ndarray) -> np.ndarray:
    """For each frame, the index of the latest frame at or before it where ``mask`` holds (-1 if none)."""
    index = np.where(mask, np.arange(len(mask)).reshape((-1,) + (1,) * (mask.ndim - 1)), -1)
    return np.maximum.accumulate(index, axis=0)


def in_flights(time: np.ndarray, jumps) -> np.ndarray:
    """(F,) bool: the instants ``time`` strictly between a jump's take-off and its touchdown, for
    ``jumps`` (N, 2) of those instants (s)."""
    flying = np.zeros(len(time), dtype=bool)
    for takeoff, touchdown in jumps:
        flying |= (time > takeoff) & (time < touchdown)
    return flying


def next_index(mask: np.ndarray) -> np.ndarray:
    """For each frame, the index of the earliest frame at or after it where ``mask`` holds (the
    frame count if none)."""
    return len(mask) - 1 - last_index(mask[::-1])[::-1]


def before(mask: np.ndarray) -> np.ndarray:
    """The mask one frame earlier: ``before(m)[n] = m[n - 1]``, False at frame 0."""
    out = np.roll(mask, 1, axis=0)
    out[0] = False
    return out


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of each run of True in a 1-D mask."""
    edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def stances(contact: np.ndarray, time: np.ndarray, paws: np.ndarray) -> np.ndarray:
    """(N, 5) each run of ``contact`` (F, 4) frames, a paw standing: the paw (its place in
    ``PAW_ORDER``), the ``time`` of its first and last frames and where it stands (x, y of
    ``paws`` (F, 4, 3) at its first frame), in order of the first."""
    out = [(k, time[start], time[end - 1], *paws[start, k, :2])
           for k in range(contact.shape[1]) for start, end in runs(contact[:, k])]
    return np.array(sorted(out, key=lambda stance: stance[1]), dtype=float).reshape(-1, 5)


def laid_out(count):
    """Items laid out run after run, ``count`` (K,) of them to each run: each item's run and its
    place in that run, both (count.sum(),)."""
    run = np.repeat(np.arange(len(count)), count)
    return run, np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)


def hold_last(values):
    """``values`` (F, ...) with each NaN replaced by the latest value before it along the first
    axis (0 before any)."""
    known = last_index(~np.isnan(values))
    return np.where(known >= 0, np.take_along_axis(values, np.maximum(known, 0), axis=0), 0.0)


def stride_average(values, period, dt):
    """Centred moving average of ``values`` (F,) over one stride around each frame."""
    F = len(values)
    half = np.maximum(1, np.round(0.5 * period / dt)).astype(np.int64)
    lo = np.clip(np.arange(F) - half, 0, F)
    hi = np.clip(np.arange(F) + half + 1, 0, F)
    sums = np.r_[0.0, np.cumsum(values)]
    return (sums[hi] - sums[lo]) / (hi - lo)
