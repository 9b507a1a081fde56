"""The legs solved onto the placement's targets (no bpy): the leg IK at every frame, from the
data's posture or from the frame before's, with swinging legs lifted clear of the ground; and what
the last solve left at each frame, so that the corrections (:mod:`.corrections`) can move the body
and solve again only where they must, and a run need not pose the legs again."""

from __future__ import annotations

import numpy as np

from .body_frame import BODY_CHUNK, BodyFrame
from .leg_ik import IK_TOLERANCE
from .placement import Placement

_LIFT_PASSES = 3
_LIFT_MARGIN = 2e-4     # m above the ground for a lifted leg
_WARM_PASSES = 4
_WARM_TOLERANCE = 1e-4  # m off target that makes the IK try again from the frame before


class LegSolve:
    """The legs at every frame of a placed course: ``angles`` (F, J, 3) start as the joint
    motion's and are solved in place; ``root`` (F, 4, 4) is the pelvis in the world; ``anchors``
    (F, A, 4, 4) the legs' anchor bones and ``trunk`` (F, 3) the trunk's mass-weighted midpoints,
    both relative to the root (the IK never moves the body above the legs)."""

    retry_from_before = True    # a frame the IK leaves off target is solved again from the one before

    def __init__(self, body: BodyFrame, placement: Placement, root: np.ndarray, angles: np.ndarray, yaw: np.ndarray,
                 anchors: np.ndarray, trunk: np.ndarray):
        self.body, self.ik, self.skeleton, self.rig = body, body.ik, body.skeleton, body.rig
        self.placement, self.root, self.angles, self.yaw = placement, root, angles, yaw
        self.anchors, self.trunk = anchors, trunk
        F = len(angles)
        # As last solved: how far each planted paw is left short of where it touched down, the
        # centre of mass, and how far the IK ended off its targets (inf: not yet solved); the
        # lowest of a swinging leg's skin and its paw, whether a leg had to be lifted, and the legs'
        # points and paws.
        self.short = np.zeros((F, 4, 3))
        self.com = np.empty((F, 3))
        self.error = np.full(F, np.inf)
        self.lowest = np.full(F, -np.inf)
        self.lifted = np.zeros(F, dtype=bool)
        self.leg_points = np.empty((F, len(body.leg_points_of), 3))
        self.paws = np.empty((F, 4, 3))

    def anchored(self, frames):
        """The world matrices of the legs' anchors at ``frames``: (F, A, 4, 4)."""
        return self.root[frames, None] @ self.anchors[frames]

    def centre_of_mass(self, frames, world):
        """(F, 3) the centre of mass at ``frames`` from the legs in ``world`` (as the IK left it)
        and the trunk, which moves with the root."""
        legs = self.ik.leg_bones
        mid = self.skeleton.midpoints(world, legs)
        root = self.root[frames]
        moment = (np.einsum("fja,j->fa", mid, self.rig.mass[legs])
                  + np.einsum("fab,fb->fa", root[:, :3, :3], self.trunk[frames])
                  + root[:, :3, 3] * (self.rig.mass.sum() - self.rig.mass[legs].sum()))
        return moment / self.rig.mass.sum()

    def solve_frames(self, frames):
        """:meth:`_solve` in chunks (numpy is fastest on arrays that stay in the cache): the
        legs' angles at ``frames`` solved again from where they are."""
        for start in range(0, len(frames), BODY_CHUNK):
            chunk = frames[start:start + BODY_CHUNK]
            self.angles[chunk] = self._solve(chunk, self.angles[chunk])

    def _solve(self, frames, angles):
        """Leg IK onto the placement's targets, planted digits kept from tipping back; then a
        swinging leg that the IK left with its paw or any bone's skin below the ground (by more
        than the IK's tolerance) is lifted by that much, its path given up. The angles; the
        centre of mass they give and the planted paws' shortfalls are kept. A swinging paw is also
        lifted to the placement's ``held_above``."""
        p, yaw, anchors = self.placement, self.yaw[frames], self.anchored(frames)
        angles, world = self.ik.solve(angles, yaw, anchors, p.targets[frames], p.pinned[frames], p.contact[frames])
        if self.retry_from_before:
            angles = self._warm_retry(frames, angles, world)
        else:
            self.error[frames] = self._ik_error(frames, world)
        swinging, held = ~p.contact[frames], p.held_above[frames]
        lifted = np.zeros(len(frames), dtype=bool)
        for _ in range(_LIFT_PASSES):
            paws = self.skeleton.paws(world)
            limbs = self.ik.limb_bones
            # Their skin: each bone's ends less its radius.
            heads = world[:, limbs, 2, 3] - self.rig.radius[limbs]
            tails = heads + world[:, limbs, 2, 1] * self.rig.length[limbs]
            lowest = np.minimum(paws[..., 2], np.minimum(heads, tails).reshape(len(paws), 4, -1).min(axis=2))
            # A swinging paw the IK holds on the ground (or at its held height) sits within its
            # tolerance either side of it: lifting that by the margin would follow the rounding (a
            # rig's other rolls).
            short = np.maximum(_LIFT_MARGIN - lowest, held - paws[..., 2])
            sunk = swinging & ((lowest < -IK_TOLERANCE) | (paws[..., 2] < held - IK_TOLERANCE))
            if not sunk.any():
                break
            rows = np.flatnonzero(sunk.any(axis=1))
            lifted[rows] = True
            lift = np.zeros((len(rows), 4, 3), dtype=bool)
            lift[..., 2] = sunk[rows]
            targets = paws[rows].copy()
            targets[..., 2] += np.where(sunk[rows], short[rows], 0.0)
            angles[rows], world[rows] = self.ik.solve(angles[rows], yaw[rows], anchors[rows], targets, lift)
        # The lifts move swinging legs only: the planted paws are where ``paws`` has them.
        planted = p.contact[frames][..., None] & p.pinned[frames]
        self.short[frames] = np.where(planted, p.targets[frames] - paws, 0.0)
        self.com[frames] = self.centre_of_mass(frames, world)
        self.lowest[frames], self.lifted[frames] = lowest.min(axis=1), lifted
        self.leg_points[frames] = self.skeleton.points(world, self.body.leg_points_of)
        self.paws[frames] = self.skeleton.paws(world)
        return angles

    def _warm_retry(self, frames, angles, world):
        """Where the IK, started from the data's posture, ends off target (far from the data a
        leg can fold the wrong way into its limits), solve that frame again from the legs of the
        frame before it, if that one is on target, and keep the better; repeated, so that a run
        of such frames is recovered one by one. The frame before may be among ``frames`` or
        solved already. ``world``, the pose of ``angles``, is kept up to date."""
        p = self.placement
        legs = tuple(np.array(indices) for indices in zip(*[pair for joints in self.ik.joints for pair in joints]))
        error = self._ik_error(frames, world)
        inside = np.r_[False, np.diff(frames) == 1]
        before = np.maximum(frames - 1, 0)
        for _ in range(_WARM_PASSES):
            # The frame before's error: from this call, or as solved before (inf before frame 0).
            previous = np.where(inside, np.r_[np.inf, error[:-1]], np.where(frames > 0, self.error[before], np.inf))
            retry = np.flatnonzero((error > _WARM_TOLERANCE) & (previous <= _WARM_TOLERANCE))
            if not retry.size:
                break
            start = angles[retry].copy()
            previous_angles = np.where(inside[retry, None, None], angles[retry - 1], self.angles[before[retry]])
            start[:, legs[0], legs[1]] = previous_angles[:, legs[0], legs[1]]
            rows = frames[retry]
            again, again_world = self.ik.solve(start, self.yaw[rows], self.anchored(rows), p.targets[rows],
                                               p.pinned[rows], p.contact[rows])
            again_error = self._ik_error(rows, again_world)
            better = again_error < error[retry]
            kept = retry[better]
            angles[kept], world[kept], error[kept] = again[better], again_world[better], again_error[better]
            if not better.any():
                break
        self.error[frames] = error
        return angles

    def _ik_error(self, frames, world):
        """(N,) the largest distance (m) of a pinned paw coordinate from its target."""
        off = np.abs(self.skeleton.paws(world) - self.placement.targets[frames])
        return np.where(self.placement.pinned[frames], off, 0.0).max(axis=(1, 2))

    def shift(self, moved, shift, solve=True):
        """Move the body at frames ``moved`` by ``shift`` and (with ``solve``) solve the legs
        again: planted paws stay pinned where they touched down; swinging paws move with the body
        and stay above the ground. The centre of mass at ``moved`` after it."""
        self.root[moved, :3, 3] += shift
        self.placement.translation[moved] += shift
        targets, pinned = self.placement.targets, self.placement.pinned
        swing = ~self.placement.contact[moved]
        # (What is on a footprint stays there: only the rest of a target moves with the body.)
        on_footprint = self.placement.on_footprint[moved]
        targets[moved] += np.where(swing[..., None], (1.0 - on_footprint) * shift[:, None, :], 0.0)
        held = self.placement.held_above[moved]
        below = swing & (targets[moved, :, 2] < held)
        targets[moved, :, 2] = np.where(below, held, targets[moved, :, 2])
        pinned[moved, :, :2] &= ~below[..., None] | (on_footprint[..., :2] > 0.0)
        pinned[moved, :, 2] |= below
        if solve:
            # A body in the air, its legs solved and clear of the ground before and after, moves
            # as a whole: the IK would give its legs again as they are.
            rigid = (swing.all(axis=1) & ~below.any(axis=1) & ~self.lifted[moved] & ~on_footprint.any(axis=(1, 2))
                     & (self.error[moved] < IK_TOLERANCE) & (self.lowest[moved] + shift[:, 2] >= 0.0))
            self.com[moved[rigid]] += shift[rigid]
            self.leg_points[moved[rigid]] += shift[rigid, None]
            self.paws[moved[rigid]] += shift[rigid, None]
            self.solve_frames(moved[~rigid])
            return self.com[moved]

    def state(self, moved, state=None):
        """The body's and legs' state at frames ``moved``; with ``state``, put it back."""
        p = self.placement
        arrays = (self.root, p.translation, p.targets, p.pinned, self.angles, self.com, self.short, self.error,
                  self.lowest, self.lifted, self.leg_points, self.paws)
        if state is None:
            return [array[moved] for array in arrays]      # (indexing by an array copies)
        for array, values in zip(arrays, state):
            array[moved] = values


class LegSolveEach(LegSolve):
    """:class:`LegSolve` for frames each solved on its own, whatever is solved with them: frames
    between the engine's samples, started from the legs the samples either side were solved to."""

    retry_from_before = False

    def move_body(self, moved, shift):
        """Move the body at frames ``moved`` by ``shift`` (M, 3), the paws' targets where the
        world has them (a frame's own, not a placement's to carry along), and solve the legs
        again. The centre of mass at ``moved`` after it."""
        self.root[moved, :3, 3] += shift
        self.placement.translation[moved] += shift
        self.solve_frames(moved)
        return self.com[moved]
