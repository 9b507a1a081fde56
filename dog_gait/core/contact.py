"""The body placed in the world from its joint angles (no bpy).

The joint angles give the body's shape; this module gives its place, the paper's way: a planted
paw stays where it touched down and the body is placed from it. Unlike the paper, any number of
paws may be planted at once and the period may change at any time:

- heading: each planted leg's untwist turns the body about the vertical (the mean over the
  planted legs); in flight the body keeps the turning rate it took off with;
- height: a weighted least-squares fit that puts the planted paws on the ground. A paw's weight
  eases in after touchdown and out before lift-off, so the fit has no jumps when the set of
  planted paws changes. The trunk stays level: its pitch and roll are the spine's joint angles;
- ground track: the body moves so that the planted paws, on average, do not move (exact no-slip
  increments, summed);
- flight (no paw planted): the centre of mass falls freely from its take-off position and
  velocity, and the body turns about it at its take-off rate; the first touchdown ends it, and the
  difference from the supported fit is absorbed over the first part of the landing;
- leg IK, last: each planted paw is pinned exactly to where it touched down, a swinging paw is
  kept above the ground, and the correction a leg carried at lift-off fades out early in its swing.

Everything is vectorised over frames; the only loops run over flights and free spans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gait import G
from .skeleton import Skeleton, euler_xyz_matrix

WEIGHT_RAMP = 0.2          # fraction of a stance over which a paw's weight eases in and out
LANDING_TIME = 0.03        # s, time constant of the critically damped landing absorption
LIFTOFF_FADE = 0.3         # fraction of a swing over which the stance correction fades out
HEIGHT_PRIOR = 1e-2        # weight pulling the fit towards the course's running height
IK_ITERATIONS = 6
IK_TOLERANCE = 1e-7        # m
IK_DAMPING = 1e-3          # m
# (bone, axis, weight) per leg: the sagittal chain, one abduction, and the digits, which roll
# (heel-off) only when the rest of the leg cannot reach.
LEG_JOINTS = {
    "F": (("scapula", 2, 1.0), ("scapula", 0, 1.0), ("humerus", 0, 1.0), ("radius", 0, 1.0),
          ("metacarpus", 0, 1.0), ("fore_digits", 0, 0.05)),
    "H": (("femur", 2, 1.0), ("femur", 0, 1.0), ("tibia", 0, 1.0), ("metatarsus", 0, 1.0),
          ("hind_digits", 0, 0.05)),
}


@dataclass
class Placement:
    """Where the body frame is at each frame, and what the leg IK must reach."""

    heading: np.ndarray        # (F,) radians, 0 faces -Y
    translation: np.ndarray    # (F, 3) the body frame's origin in the world
    contact: np.ndarray        # (F, 4) bool
    flight: np.ndarray         # (F,) bool, no paw planted
    targets: np.ndarray        # (F, 4, 3) world targets for the paws
    pinned: np.ndarray         # (F, 4) bool, the IK must move this paw to its target

    def matrix(self) -> np.ndarray:
        m = np.zeros((len(self.heading), 4, 4))
        m[:, :3, :3] = rotation(self.heading)
        m[:, :3, 3] = self.translation
        m[:, 3, 3] = 1.0
        return m


def rotation(heading: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations about the world's vertical."""
    c, s = np.cos(heading), np.sin(heading)
    zero, one = np.zeros_like(heading), np.ones_like(heading)
    return np.stack([
        np.stack([c, -s, zero], -1),
        np.stack([s, c, zero], -1),
        np.stack([zero, zero, one], -1),
    ], -2)


def smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def last_index(mask: np.ndarray) -> np.ndarray:
    """For each frame, the index of the latest frame at or before it where ``mask`` holds (-1 if none)."""
    index = np.where(mask, np.arange(len(mask)).reshape((-1,) + (1,) * (mask.ndim - 1)), -1)
    return np.maximum.accumulate(index, axis=0)


def before(mask: np.ndarray) -> np.ndarray:
    """The mask one frame earlier: ``before(m)[n] = m[n - 1]``, False at frame 0."""
    out = np.roll(mask, 1, axis=0)
    out[0] = False
    return out


def ballistic(position: np.ndarray, velocity: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(M, 3) free-fall positions ``tau`` (M,) seconds after leaving ``position`` at ``velocity``."""
    tau = np.asarray(tau)[:, None]
    return position + velocity * tau - 0.5 * np.array([0.0, 0.0, G]) * tau * tau


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of each run of True in a 1-D mask."""
    edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def support_weights(stance: np.ndarray, progress: np.ndarray) -> np.ndarray:
    """(F, 4) each planted paw's weight in the body fit, scaled so the heaviest is 1."""
    ramp = smoothstep(np.minimum(progress, 1.0 - progress) / WEIGHT_RAMP)
    weight = np.where(stance, ramp, 0.0)
    top = weight.max(axis=1, keepdims=True)
    return np.divide(weight, top, out=np.where(stance, 1.0, 0.0), where=top > 1e-9)


def place_body(paws: np.ndarray, com: np.ndarray, stance: np.ndarray, progress: np.ndarray,
               yaw: np.ndarray, period: np.ndarray, fps: float, start_xy, start_heading: float) -> Placement:
    """Place the body frame at every frame.

    ``paws`` (F, 4, 3) and ``com`` (F, 3) are in the body frame (the pose's own shape, body level
    and facing -Y); ``stance``/``progress`` the paws' schedule; ``yaw`` (F, 4) the legs' twists.
    """
    F = len(paws)
    dt = 1.0 / fps
    weights = support_weights(stance, progress)
    flight = ~stance.any(axis=1)

    heading = _heading(stance, yaw, start_heading)
    height = _height(paws, com, weights, stance, flight, period, dt)
    R = rotation(heading)
    translation = np.zeros((F, 3))
    translation[:, 2] = height
    translation[:, :2] = _ground_track(R, paws, com, stance, weights, dt, start_xy)

    world = np.einsum("fab,fkb->fka", R, paws) + translation[:, None, :]
    targets, pinned = _paw_targets(world, stance, progress)
    return Placement(heading=heading, translation=translation, contact=stance.copy(),
                     flight=flight, targets=targets, pinned=pinned)


def _heading(stance, yaw, start_heading):
    """A planted leg twisting by d relative to the body turns the body by -d over the paw."""
    planted = stance & before(stance)
    dyaw = np.diff(yaw, axis=0, prepend=yaw[:1])
    count = planted.sum(axis=1)
    rate = np.where(count > 0, -(planted * dyaw).sum(axis=1) / np.maximum(count, 1), np.nan)
    # Unsupported frames keep the rate the body had when it left the ground.
    known = last_index(~np.isnan(rate))
    step = np.where(known >= 0, rate[np.maximum(known, 0)], 0.0)
    step[0] = 0.0
    return start_heading + np.cumsum(step)


def _running_height(paws, stance, period, dt):
    """The planted paws' mean depth below the body, averaged over a stride around each frame."""
    count = stance.sum(axis=1)
    raw = -(np.where(stance, paws[..., 2], 0.0)).sum(axis=1)
    F = len(raw)
    half = np.maximum(1, np.round(0.5 * period / dt)).astype(np.int64)
    lo = np.clip(np.arange(F) - half, 0, F)
    hi = np.clip(np.arange(F) + half + 1, 0, F)
    sums = np.r_[0.0, np.cumsum(raw)]
    counts = np.r_[0, np.cumsum(count)]
    total = counts[hi] - counts[lo]
    return np.where(total > 0, (sums[hi] - sums[lo]) / np.maximum(total, 1), -paws[..., 2].min(axis=1))


def _height(paws, com, weights, stance, flight, period, dt):
    """Height of the body origin: the weighted fit that puts the planted paws on the ground, and
    free fall of the centre of mass while none is planted."""
    reference = _running_height(paws, stance, period, dt)
    height = ((weights * -paws[..., 2]).sum(axis=1) + HEIGHT_PRIOR * reference) / (weights.sum(axis=1) + HEIGHT_PRIOR)
    F = len(height)
    com_z = com[:, 2]
    for start, end in runs(flight):
        takeoff = start - 1
        if takeoff < 1:
            continue  # a course cannot start in the air
        lift = height[takeoff] + com_z[takeoff]
        climb = (lift - height[takeoff - 1] - com_z[takeoff - 1]) / dt
        stop = min(end + 1, F)            # the touchdown frame too, to measure the landing's offset
        tau = (np.arange(start, stop) - takeoff) * dt
        air = lift + climb * tau - 0.5 * G * tau * tau - com_z[start:stop]
        height[start:end] = air[:end - start]
        if end < F - 1:
            step = air[-1] - (air[-2] if len(air) > 1 else height[takeoff])
            _absorb_landing(height, air[-1], step, end, dt)
    return height


def _absorb_landing(curve, air_value, air_step, touchdown, dt):
    """Carry the flight's value and rate at touchdown into the supported ``curve`` and let the
    difference die away, critically damped, so neither position nor velocity jumps."""
    offset = air_value - curve[touchdown]
    rate = (air_step - (curve[touchdown + 1] - curve[touchdown])) / dt
    count = min(len(curve) - touchdown, int(np.ceil(10 * LANDING_TIME / dt)) + 1)
    tau = np.arange(count) * dt
    curve[touchdown:touchdown + count] += (offset + (rate + offset / LANDING_TIME) * tau) * np.exp(-tau / LANDING_TIME)


def _ground_track(R, paws, com, stance, weights, dt, start_xy):
    """Horizontal position of the body origin: no-slip steps while paws are planted, the take-off
    velocity of the centre of mass while none is."""
    planted = stance & before(stance)
    w = np.where(planted, np.maximum(weights, 1e-3), 0.0)
    world_paws = np.einsum("fab,fkb->fka", R, paws)[..., :2]
    paw_step = np.diff(world_paws, axis=0, prepend=world_paws[:1])
    total = w.sum(axis=1)
    step = -(w[..., None] * paw_step).sum(axis=1) / np.maximum(total, 1e-12)[:, None]
    world_com = np.einsum("fab,fb->fa", R, com)[:, :2]
    com_step = np.diff(world_com, axis=0, prepend=world_com[:1])
    free = total <= 0.0
    free[0] = False
    for start, end in runs(free):
        velocity = step[start - 1] + com_step[start - 1]     # the centre of mass's step at take-off
        step[start:end] = velocity - com_step[start:end]
    step[0] = 0.0
    return np.asarray(start_xy, dtype=float) + np.cumsum(step, axis=0)


def _paw_targets(world, stance, progress):
    """Targets for the leg IK: planted paws where they touched down, on the ground; swinging paws
    where the body puts them, above the ground, with the lift-off correction fading out."""
    touchdown = stance & ~before(stance)
    since = last_index(touchdown)                                  # (F, 4)
    anchors = world[np.maximum(since, 0), np.arange(4)[None, :]]
    anchors[..., 2] = 0.0
    targets = np.where(stance[..., None], anchors, world)
    pinned = stance.copy()

    liftoff = ~stance & before(stance)
    left = last_index(liftoff)
    has = (~stance) & (left >= 0)
    last_stance = np.maximum(left - 1, 0)
    carried = targets[last_stance, np.arange(4)[None, :]] - world[last_stance, np.arange(4)[None, :]]
    fade = np.where(has, 1.0 - smoothstep(progress / LIFTOFF_FADE), 0.0)
    swing = ~stance
    targets = np.where(swing[..., None], world + fade[..., None] * carried, targets)
    below = swing & (targets[..., 2] < 0.0)
    targets[..., 2] = np.where(below, 0.0, targets[..., 2])
    pinned |= swing & ((fade > 0.0) | below)
    return targets, pinned


class LegIK:
    """Damped least-squares IK on each leg's sagittal joints and one abduction, vectorised over
    frames, inside the rig's joint limits."""

    def __init__(self, skeleton: Skeleton, compose):
        self.skeleton = skeleton
        self.compose = compose       # (angles, yaw) -> local rotations
        rig = skeleton.rig
        self.joints, self.weights = [], []
        for k, paw in enumerate(("LF", "RF", "LH", "RH")):
            side = "L" if paw[0] == "L" else "R"
            self.joints.append([(rig.index(f"{bone}.{side}"), axis) for bone, axis, _ in LEG_JOINTS[paw[1]]])
            self.weights.append(np.array([weight for _, _, weight in LEG_JOINTS[paw[1]]]))
        self.low = rig.limits[..., 0]
        self.high = rig.limits[..., 1]

    def solve(self, angles, yaw, root, targets, pinned):
        """Angles (F, J, 3) with each pinned paw moved onto its target."""
        angles = angles.copy()
        rows = np.flatnonzero(pinned.any(axis=1))
        if rows.size == 0:
            return angles
        sub_angles, sub_yaw, sub_root = angles[rows], yaw[rows], root[rows]
        sub_targets, sub_pinned = targets[rows], pinned[rows]
        for _ in range(IK_ITERATIONS):
            local = self.compose(sub_angles, sub_yaw)
            world = self.skeleton.forward(local, sub_root)
            paws = self.skeleton.paws(world)
            error = np.where(sub_pinned[..., None], sub_targets - paws, 0.0)
            if np.abs(error).max() < IK_TOLERANCE:
                break
            for k, joints in enumerate(self.joints):
                active = np.abs(error[:, k]).max(axis=1) >= IK_TOLERANCE
                if not active.any():
                    continue
                columns = []
                for bone, axis in joints:
                    if axis == 0:
                        direction = world[:, bone, :3, 0]
                    else:   # the Euler z axis sits outside any twist: parent @ rest @ twist @ e_z
                        frame = world[:, bone, :3, :3] @ np.swapaxes(local[:, bone], -1, -2)
                        twist_z = local[:, bone] @ np.swapaxes(euler_xyz_matrix(sub_angles[:, bone]), -1, -2)
                        direction = np.einsum("fab,fb->fa", frame, twist_z[:, :, 2])
                    columns.append(np.cross(direction, paws[:, k] - world[:, bone, :3, 3]))
                jac = np.stack(columns, axis=-1)                             # (F, 3, n)
                weighted = jac * self.weights[k]
                jj = weighted @ np.swapaxes(jac, -1, -2) + IK_DAMPING ** 2 * np.eye(3)
                delta = np.einsum("fan,fa->fn", weighted, np.linalg.solve(jj, error[:, k][..., None])[..., 0])
                delta[~active] = 0.0
                for n, (bone, axis) in enumerate(joints):
                    sub_angles[:, bone, axis] = np.clip(sub_angles[:, bone, axis] + delta[:, n],
                                                        self.low[bone, axis], self.high[bone, axis])
        angles[rows] = sub_angles
        return angles
