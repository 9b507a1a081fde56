"""Skin weights of the polygon body, from a rig (no bpy).

The body is a blend of one capsule per bone, of the bone's skin radius. A vertex's weight for a
bone falls with a high power of its distance to that bone's segment: a vertex over a joint is
shared by the two bones that meet there, one over the middle of a bone follows that bone alone.
"""

from __future__ import annotations

import numpy as np

from .rigspec import Rig

_WEIGHT_POWER = 8.0     # w ~ d^-8: at twice the distance a bone has 1/256 of the weight
_INFLUENCES = 3         # the strongest bones kept per vertex
_MIN_WEIGHT = 0.01      # smaller weights are dropped, so that no bone tugs at distant skin


def segment_distances(points: np.ndarray, heads: np.ndarray, tails: np.ndarray) -> np.ndarray:
    """(V, J) distance from each point to each segment head->tail."""
    axis = tails - heads                                         # (J, 3)
    rel = points[:, None, :] - heads[None, :, :]                 # (V, J, 3)
    t = np.clip(np.einsum("vja,ja->vj", rel, axis) / np.einsum("ja,ja->j", axis, axis), 0.0, 1.0)
    closest = heads[None] + t[..., None] * axis[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=-1)


def bone_weights(points: np.ndarray, rig: Rig, influences: int = _INFLUENCES) -> np.ndarray:
    """(V, J) skin weights summing to 1 per vertex, at most ``influences`` non-zero per vertex."""
    distance = np.maximum(segment_distances(points, rig.head, rig.tail), 1e-6)
    # Work with log-weights so that a far vertex does not underflow to all zeros.
    log_w = -_WEIGHT_POWER * np.log(distance)
    keep = np.argsort(-log_w, axis=1)[:, :influences]
    kept = np.take_along_axis(log_w, keep, axis=1)
    w = np.exp(kept - kept[:, :1])
    w /= w.sum(axis=1, keepdims=True)
    w[w < _MIN_WEIGHT] = 0.0   # the first column is the largest weight, never dropped
    w /= w.sum(axis=1, keepdims=True)
    out = np.zeros_like(distance)
    np.put_along_axis(out, keep, w, axis=1)
    return out
