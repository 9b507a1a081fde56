"""A course's path (no bpy): the smooth curve through the points a course file gives.

The curve is a centripetal Catmull-Rom spline through the points (Barry and Goldman's recursive
form with knots spaced by the square root of the chord: no cusp and no loop within a segment, and
it stays close to the points where they are unevenly spaced), with a phantom point beyond each
end on the line of its end segment, so that the curve leaves its first point towards the second
and reaches its last from the one before (a path drawn as straight legs and corners keeps its
first and last legs straight at their ends). It is sampled every ``STEP`` m of its length.
Before its first point it is the straight line it leaves along, and past its last the straight
line it ends along: the dog runs on in its last direction.

Headings are the course's: 0 faces -Y, counter-clockwise positive; curvature is positive turning
left (counter-clockwise).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from scipy.spatial import cKDTree

STEP = 0.01             # m between the curve's samples (a path over 20 km: coarser, within the budget below)
PATH_GAP = 0.01         # m: points of a path closer than this to the one before repeat it
_FINE = 0.002           # m between the spline's parameter samples, about, before resampling by length
_DENSE_BUDGET = 2_000_000  # parameter samples a path at most, shared by its segments' lengths
MAX_LENGTH = 25_000.0   # m: no course runs further (a gallop's fastest for a course's longest)
_SEARCH_BACK = 0.5      # m behind the previous point's projection a point's projection is looked for
_SEARCH_AHEAD = 3.0     # m ahead of it: further than a body travels between two samples


def heading_of(direction: np.ndarray) -> np.ndarray:
    """The heading (radians, 0 faces -Y) of direction vectors (..., 2)."""
    return np.arctan2(direction[..., 0], -direction[..., 1])


def direction_of(heading) -> np.ndarray:
    """The unit direction vectors (..., 2) of headings (radians, 0 faces -Y)."""
    heading = np.asarray(heading, dtype=float)
    return np.stack([np.sin(heading), -np.cos(heading)], axis=-1)


def _segment(p0, p1, p2, p3, u):
    """Points of the centripetal Catmull-Rom segment from p1 to p2 at the parameters ``u`` in [0, 1]."""
    t0 = 0.0
    t1 = t0 + np.linalg.norm(p1 - p0) ** 0.5
    t2 = t1 + np.linalg.norm(p2 - p1) ** 0.5
    t3 = t2 + np.linalg.norm(p3 - p2) ** 0.5
    t = (t1 + u * (t2 - t1))[:, None]

    def lerp(a, b, ta, tb):
        return (tb - t) / (tb - ta) * a + (t - ta) / (tb - ta) * b

    a1, a2, a3 = lerp(p0, p1, t0, t1), lerp(p1, p2, t1, t2), lerp(p2, p3, t2, t3)
    b1, b2 = lerp(a1, a2, t0, t2), lerp(a2, a3, t1, t3)
    return lerp(b1, b2, t1, t2)


@dataclass(frozen=True)
class Path:
    """The curve through a course's points, sampled by length."""

    points: np.ndarray      # (K, 2) m, the points the course gives
    xy: np.ndarray          # (N, 2) m, the curve every STEP m
    s: np.ndarray           # (N,) m along it
    heading: np.ndarray     # (N,) radians, unwrapped
    curvature: np.ndarray   # (N,) 1/m
    knots: np.ndarray       # (K,) m along it at each of the points (none for a track of samples)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def at(self, s) -> tuple[np.ndarray, np.ndarray]:
        """The position (..., 2) and heading (...) at distances ``s`` along the path, on the
        straight lines it comes from and runs on along beyond its ends."""
        s = np.asarray(s, dtype=float)
        inside = np.clip(s, 0.0, self.length)
        xy = np.stack([np.interp(inside, self.s, self.xy[:, 0]), np.interp(inside, self.s, self.xy[:, 1])], axis=-1)
        heading = np.interp(inside, self.s, self.heading)
        return xy + (s - inside)[..., None] * direction_of(heading), heading

    def curvature_at(self, s) -> np.ndarray:
        """The curvature (1/m) at distances ``s`` along the path: 0 on its straight run-ons."""
        s = np.asarray(s, dtype=float)
        return np.where((s < 0.0) | (s > self.length), 0.0, np.interp(s, self.s, self.curvature))

    def with_chords(self, spans) -> Path:
        """This path with each span (s0, s1) along it, in order and apart, replaced by the
        straight line between its ends (a track made of samples: it has no knots of its own)."""
        xy, done = [], 0.0
        for s0, s1 in spans:
            s0 = max(s0, done)
            if s1 <= s0:
                continue
            xy.append(self.xy[(self.s >= done) & (self.s < s0)])
            ends, _ = self.at([s0, s1])              # (past the end, on its straight run-on)
            count = max(2, int(np.ceil(np.linalg.norm(ends[1] - ends[0]) / STEP)) + 1)
            xy.append(ends[0] + np.linspace(0.0, 1.0, count)[:, None] * (ends[1] - ends[0]))
            done = s1
        if done < self.length:
            xy.append(self.xy[self.s > done])
        else:                                        # a chord past the end: then the run-on again
            xy.append(self.at([done + STEP, done + 1.0])[0])
        return _sampled(self.points, np.vstack(xy))

    def project(self, points: np.ndarray, start: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """For points (M, 2) that travel along the path in order, each one's distance along it
        and its offset from it (m, positive to the left), found near the previous point's (the
        first near ``start``), so that a path that passes near itself is followed, not jumped:
        the nearest of the path's samples from ``_SEARCH_BACK`` behind the previous point's
        distance to ``_SEARCH_AHEAD`` ahead of it. (The nearest of all the samples is that one
        wherever it lies within those; only the points where it does not are searched again.)"""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        nearest = self._tree.query(points)[1] if len(points) else np.zeros(0, dtype=np.int64)
        along, offset = self._refined(points, nearest)
        previous = start
        for m in range(len(points)):
            lo = max(int(np.searchsorted(self.s, previous - _SEARCH_BACK)) - 1, 0)
            hi = min(int(np.searchsorted(self.s, previous + _SEARCH_AHEAD)) + 1, len(self.s))
            if not lo <= nearest[m] < hi:
                k = lo + int(np.argmin(np.sum((self.xy[lo:hi] - points[m]) ** 2, axis=1)))
                along[m], offset[m] = (value[0] for value in self._refined(points[m:m + 1], np.array([k])))
            previous = along[m]
        return along, offset

    def locate(self, point) -> tuple[float, float]:
        """A single point's distance along the path and offset from it (m, positive to the
        left), from the nearest of all its samples."""
        point = np.asarray(point, dtype=float).reshape(1, 2)
        along, offset = self._refined(point, self._tree.query(point)[1])
        return float(along[0]), float(offset[0])

    @cached_property
    def _tree(self) -> cKDTree:
        return cKDTree(self.xy)

    def _refined(self, points, k) -> tuple[np.ndarray, np.ndarray]:
        """The distances along and offsets of ``points`` (M, 2) from the lines through samples
        ``k`` (M,) along the path's heading there (beyond the ends, its straight run-ons)."""
        direction = direction_of(self.heading[k])
        d = points - self.xy[k]
        ahead = d[:, 0] * direction[:, 0] + d[:, 1] * direction[:, 1]
        left = d[:, 1] * direction[:, 0] - d[:, 0] * direction[:, 1]
        return self.s[k] + ahead, left


@lru_cache(maxsize=4)       # (a long path holds up to about 80 MB)
def _cached(points: tuple) -> Path:
    return _made(np.array(points, dtype=float))


def make_path(points) -> Path:
    """The path through ``points`` (K >= 2, (K, 2) m, no two in a row the same, at most
    ``MAX_LENGTH`` long by its chords): built once for the same points (its arrays are shared)."""
    return _cached(tuple(map(tuple, np.asarray(points, dtype=float).tolist())))


def _made(points: np.ndarray) -> Path:
    ends = np.vstack([2 * points[0] - points[1], points, 2 * points[-1] - points[-2]])
    pieces, knots = [], [0]
    total = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    for k in range(len(points) - 1):
        chord = np.linalg.norm(points[k + 1] - points[k])
        fine = min(np.ceil(chord / _FINE), np.ceil(_DENSE_BUDGET * chord / total))     # (a long path coarser)
        u = np.linspace(0.0, 1.0, max(16, int(fine)) + 1)
        pieces.append(_segment(*ends[k:k + 4], u[:-1]))
        knots.append(knots[-1] + len(u) - 1)
    dense = np.vstack(pieces + [points[-1:]])
    chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    # Headings from the spline's own tangents (each segment's ends share theirs: the curve is C1).
    tangent = np.gradient(dense, axis=0)
    dense_heading = np.unwrap(heading_of(tangent))
    s = np.linspace(0.0, chord[-1], max(2, int(min(np.ceil(chord[-1] / STEP), _DENSE_BUDGET))) + 1)
    xy = np.stack([np.interp(s, chord, dense[:, 0]), np.interp(s, chord, dense[:, 1])], axis=1)
    heading = np.interp(s, chord, dense_heading)
    return Path(points=points, xy=xy, s=s, heading=heading, curvature=np.gradient(heading, s),
                knots=chord[np.array(knots)])


def _sampled(points, xy) -> Path:
    """A path given by its samples ``xy`` (N, 2), about ``STEP`` apart, for the points it was
    made from (their knots unknown: none)."""
    xy = xy[np.r_[True, np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-9]]
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    heading = np.unwrap(heading_of(np.gradient(xy, axis=0)))
    return Path(points=points, xy=xy, s=s, heading=heading, curvature=np.gradient(heading, s), knots=np.zeros(0))
