"""The leg IK, last of the body's placement (no bpy): damped least squares on each leg's sagittal
joints, one abduction and the digits, inside the rig's joint limits. Each planted paw is pinned
exactly to where it touched down, a swinging paw is kept above the ground, each leg solved on
its own and vectorised over the frames where it has a target."""

from __future__ import annotations

import numpy as np

from .names import FORE, HIND, PAW_ORDER, girdle, side
from .skeleton import Skeleton

IK_ITERATIONS = 16
IK_TOLERANCE = 1e-7        # m
IK_DAMPING = 1e-3          # m
REACH = 0.88                # of a leg's straight length, as far as the IK is asked to reach
# (bone, axis, weight) per leg: the sagittal chain, one abduction, and the digits, which roll
# (heel-off) only when the rest of the leg cannot reach.
LEG_JOINTS = {
    FORE: (("scapula", 2, 1.0), ("scapula", 0, 1.0), ("humerus", 0, 1.0), ("radius", 0, 1.0),
          ("metacarpus", 0, 1.0), ("fore_digits", 0, 0.05)),
    HIND: (("femur", 2, 1.0), ("femur", 0, 1.0), ("tibia", 0, 1.0), ("metatarsus", 0, 1.0),
          ("hind_digits", 0, 0.05)),
}


def leg_roots(rig) -> np.ndarray:
    """(4,) the bone each leg's IK turns from, LF, RF, LH, RH."""
    return np.array([rig.index(f"{LEG_JOINTS[girdle(paw)][0][0]}.{side(paw)}") for paw in PAW_ORDER])


def leg_reach(skeleton: Skeleton, roots: np.ndarray) -> np.ndarray:
    """(4,) how far each leg reaches from its root (``roots``, :func:`leg_roots`): the bones from
    its paw up to it, and from the digits' tail to the pad's centre and down to its contact
    point; short of straight."""
    rig = skeleton.rig
    reach = np.empty(4)
    for k, bone in enumerate(rig.paw_bone):
        length = np.linalg.norm(rig.paw_offset[k, :2]) + skeleton.pad_height[k]
        while True:
            length += rig.length[bone]
            if bone == roots[k]:
                break
            bone = rig.parent[bone]
        reach[k] = REACH * length
    return reach


class LegIK:
    """Damped least-squares IK on each leg's sagittal joints and one abduction, inside the rig's
    joint limits: each leg on its own, vectorised over the frames where it has a target."""

    def __init__(self, skeleton: Skeleton, compose):
        self.skeleton = skeleton
        self.compose = compose       # (bones' angles, yaw, bones) -> their local rotations
        rig = skeleton.rig
        self.joints, weights = [], []
        for paw in PAW_ORDER:
            self.joints.append([(rig.index(f"{bone}.{side(paw)}"), axis) for bone, axis, _ in LEG_JOINTS[girdle(paw)]])
            weights.append(np.array([weight for _, _, weight in LEG_JOINTS[girdle(paw)]]))
        self.roots = leg_roots(rig)
        # Every bone of each leg: its root and whatever hangs from it (a wolf's toes), padded to
        # one length per leg: (4 * n,). These must stay above the ground.
        limbs = [skeleton.descendants(root).tolist() for root in self.roots]
        longest = max(len(limb) for limb in limbs)
        self.limb_bones = np.array([limb + [limb[0]] * (longest - len(limb)) for limb in limbs]).ravel()
        self.leg_bones = np.array(sorted(set().union(*limbs)))
        self.legs = [_Leg(skeleton, k, self.joints[k], weights[k], limb, self.leg_bones)
                     for k, limb in enumerate(limbs)]
        # The body bones the legs hang from: the IK poses the legs from these alone.
        self.anchor_bones = np.array(sorted(set(rig.parent[self.leg_bones]) - set(self.leg_bones)))
        self.reach = leg_reach(skeleton, self.roots)

    def solve(self, angles, yaw, anchors, targets, pinned, flat=None):
        """Angles (F, J, 3) with each pinned paw coordinate moved onto its target, and their
        world matrices (F, J, 4, 4), of the legs and the anchors only (the rest is NaN: the IK
        never moves it). ``anchors`` (F, A, 4, 4) are the world matrices of
        :attr:`anchor_bones`. Where ``flat`` (F, 4) holds, the leg's digits may roll onto their
        toes (heel-off) but not tip back past lying flat, which would put the joint behind them
        below the ground."""
        angles = angles.copy()
        flat = np.zeros(pinned.shape[:2], dtype=bool) if flat is None else flat
        legs = self.leg_bones
        posed = np.full(angles.shape[:2] + (4, 4), np.nan)
        posed[:, self.anchor_bones] = anchors
        posed[:, legs, 3] = (0.0, 0.0, 0.0, 1.0)
        local = self.skeleton.local(self.compose(angles[:, legs], yaw, legs), legs)
        self.skeleton.place(posed, local, legs)
        # The legs hang from a body that the IK does not move: each one is solved on its own,
        # on the frames where anything is pinned, as if all four were solved at once.
        anywhere = pinned.any(axis=(1, 2))
        for k, leg in enumerate(self.legs):
            rows = np.flatnonzero(pinned[:, k].any(axis=1) | (flat[:, k] & anywhere))
            if rows.size:
                self._solve_leg(leg, angles, local, posed, rows, targets[:, k], pinned[:, k], flat[:, k])
        return angles, posed

    def _solve_leg(self, leg, angles, local, posed, rows, targets, pinned, flat):
        """One leg's IK at frames ``rows``, from the legs' transforms ``local`` (F, L, 3, 4) at
        ``angles``: ``angles`` and ``posed`` updated in place."""
        world = posed[rows[:, None], leg.chain.columns]                          # (F, 1 + n, 4, 4)
        own = turns = None       # the legs' angles and fixed turns, from the first iteration on
        for iteration in range(IK_ITERATIONS + 1):
            if not rows.size:
                break
            if iteration:
                leg.chain.pose(world, leg.local(turns, own))
            if iteration == IK_ITERATIONS:
                posed[rows[:, None], leg.chain.bones] = world[:, 1:]
                angles[rows[:, None], leg.joint_bones, leg.joint_axes] = own[:, leg.joint_positions, leg.joint_axes]
                break
            paw = world[:, leg.paw]
            pads = paw[:, :3, :3] @ leg.pad_local + paw[:, :3, 3]
            paws = pads - (0.0, 0.0, leg.pad_height)
            digits = paw[:, :3, 1]
            tipped = np.where(flat[rows], np.maximum(digits[:, 2] - leg.digits_rest_z, 0.0), 0.0)
            error = np.concatenate([np.where(pinned[rows], targets[rows] - paws, 0.0),
                                    (-tipped * leg.digits_length)[:, None]], axis=1)      # (F, 4)
            live = np.abs(error).max(axis=1) >= IK_TOLERANCE
            # Rows already on target drop out, so the hard ones can take more iterations cheaply.
            if not iteration:
                rows, world, pads, digits, error = rows[live], world[live], pads[live], digits[live], error[live]
                own = angles[rows[:, None], leg.chain.bones]                      # (F, n, 3)
                turns = leg.turns(local[rows[:, None], leg.among_legs], own)
            elif not live.all():
                done = rows[~live]
                posed[done[:, None], leg.chain.bones] = world[~live, 1:]
                solved = own[~live]
                angles[done[:, None], leg.joint_bones, leg.joint_axes] = solved[:, leg.joint_positions, leg.joint_axes]
                rows, own, world = rows[live], own[live], world[live]
                pads, digits, error = pads[live], digits[live], error[live]
                turns = [turns[0][live], turns[1][:, live], turns[2][live], turns[3][live]]
            # The root's Euler z axis sits outside its x and y turns: world @ R^T @ e_z, R's last row.
            x, y = own[:, 0, 0], own[:, 0, 1]
            last_row = np.stack([-np.sin(y), np.sin(x) * np.cos(y), np.cos(x) * np.cos(y)], axis=-1)
            direction = world[..., :3, 0][:, leg.joint_entries]                      # (F, n, 3)
            direction[:, 0] = np.einsum("fab,fb->fa", world[:, leg.joint_entries[0], :3, :3], last_row)
            # The contact point moves as its pad's centre does, a fixed height above it.
            moved = _cross(direction, pads[:, None] - world[..., :3, 3][:, leg.joint_entries])
            turned = _cross(direction, np.broadcast_to(digits[:, None], direction.shape))[..., 2]
            jac = np.concatenate([np.swapaxes(moved, -1, -2), (turned * leg.digits_length)[:, None]], axis=1)
            current = own[:, leg.joint_positions, leg.joint_axes]                    # (F, n)
            weights = np.broadcast_to(leg.weights, current.shape).copy()
            for _ in range(2):
                # A joint held at its limit that the step would push further sits this step out.
                delta = self._step(jac, weights, error)
                stuck = ((current >= leg.high - 1e-12) & (delta > 0)) | ((current <= leg.low + 1e-12) & (delta < 0))
                if not stuck.any():
                    break
                weights[stuck] = 0.0
            own[:, leg.joint_positions, leg.joint_axes] = np.clip(current + delta, leg.low, leg.high)

    @staticmethod
    def _step(jac, weights, error):
        """Damped least-squares joint steps (..., n) for errors (..., m), joints weighted."""
        weighted = jac * weights[..., None, :]
        jj = weighted @ np.swapaxes(jac, -1, -2) + IK_DAMPING ** 2 * np.eye(jac.shape[-2])
        return np.einsum("...an,...a->...n", weighted, np.linalg.solve(jj, error[..., None])[..., 0])


class _Leg:
    """One leg as the IK solves it: its bones as a chain below the body bone it hangs from, its
    IK joints (the root's z axis, then x axes) and its paw."""

    def __init__(self, skeleton: Skeleton, k: int, joints, weights, bones, legs):
        rig = skeleton.rig
        if joints[0][1] != 2 or any(axis != 0 for _, axis in joints[1:]):
            raise ValueError("a leg's IK joints must be its root's z axis, then x axes")
        self.chain = skeleton.chain(bones)
        self.among_legs = np.searchsorted(legs, self.chain.bones)     # the chain's bones among all the legs'
        self.root = joints[0][0]
        if self.chain.bones[0] != self.root:
            raise ValueError("a leg's root must come first among its bones")
        self.joint_bones = np.array([bone for bone, _ in joints])
        self.joint_axes = np.array([axis for _, axis in joints])
        self.joint_entries = np.array([self.chain.entry[bone] for bone, _ in joints])
        self.joint_positions = self.joint_entries - 1                    # among the chain's bones
        # Below the root, the bones that the IK bends about their x axes (a slice when they
        # follow one another, as in a chain, for views rather than copies).
        bending = np.unique(self.joint_positions[self.joint_positions > 0])
        contiguous = bending.size and np.array_equal(bending, np.arange(bending[0], bending[-1] + 1))
        self.bending = slice(int(bending[0]), int(bending[-1]) + 1) if contiguous else bending
        self.weights = weights
        self.low = rig.limits[self.joint_bones, self.joint_axes, 0]
        self.high = rig.limits[self.joint_bones, self.joint_axes, 1]
        self.paw = self.chain.entry[int(rig.paw_bone[k])]
        self.pad_local, self.pad_height = skeleton.pad_local[k], skeleton.pad_height[k]
        self.digits_length = rig.length[rig.paw_bone[k]]
        self.digits_rest_z = skeleton.rest[rig.paw_bone[k], 2, 1]

    def turns(self, local, angles):
        """What of the chain's transforms relative to their parents, ``local`` (F, n, 3, 4) at
        its bones' ``angles`` (F, n, 3), the IK leaves alone: a bone's rotation is its rest
        turn, its twist and Rz Ry Rx, and the IK turns the root about z and x and the bones
        below about x. ``[the root's rest turn and twist (F, 3, 3), its cos y and sin y (2, F),
        the bending bones' rest turns, twists and Rz Ry (F, m, 3, 3), local]``: the columns
        mixed back by those turns."""
        cx, sx = np.cos(angles[..., 0, None]), np.sin(angles[..., 0, None])
        # L = A Rx(x), so A = L Rx(x)^T: columns 1 and 2 mixed back.
        unbent = local[..., :3].copy()
        unbent[..., 1] = cx * local[..., 1] - sx * local[..., 2]
        unbent[..., 2] = sx * local[..., 1] + cx * local[..., 2]
        # And the root's M = B Rz Ry, back through Ry, then Rz.
        cy, sy = np.cos(angles[:, 0, 1, None]), np.sin(angles[:, 0, 1, None])
        cz, sz = np.cos(angles[:, 0, 2, None]), np.sin(angles[:, 0, 2, None])
        m = unbent[:, 0]
        m0, m2 = cy * m[..., 0] + sy * m[..., 2], cy * m[..., 2] - sy * m[..., 0]
        root = np.empty_like(m)
        root[..., 0], root[..., 1], root[..., 2] = cz * m0 - sz * m[..., 1], sz * m0 + cz * m[..., 1], m2
        return [root, np.stack([cy[:, 0], sy[:, 0]]), unbent[:, self.bending], local]

    def local(self, turns, angles):
        """The chain's transforms relative to their parents (F, n, 3, 4) at ``angles``, from
        :meth:`turns`: only the IK's own turns are made, each a mix of two columns."""
        root, (cy, sy), bending, local = turns
        x, z = angles[:, 0, 0, None], angles[:, 0, 2, None]
        cx, sx, cz, sz = np.cos(x), np.sin(x), np.cos(z), np.sin(z)
        b0, b1 = root[..., 0], root[..., 1]
        m0, m1, m2 = cz * b0 + sz * b1, cz * b1 - sz * b0, root[..., 2]                 # @ Rz
        n0, n2 = cy[:, None] * m0 - sy[:, None] * m2, sy[:, None] * m0 + cy[:, None] * m2   # @ Ry
        out = local[:, 0]
        out[..., 0], out[..., 1], out[..., 2] = n0, cx * m1 + sx * n2, cx * n2 - sx * m1    # @ Rx
        x = angles[:, self.bending, 0, None]
        c, s = np.cos(x), np.sin(x)
        # (Column 0 is A's own: Rx leaves it.) Written through the columns-first view, so that
        # the column and an array of bending bones index side by side and keep their place.
        columns = np.moveaxis(local, -1, 1)
        columns[:, 1, self.bending] = c * bending[..., 1] + s * bending[..., 2]
        columns[:, 2, self.bending] = c * bending[..., 2] - s * bending[..., 1]
        return local


def _cross(a, b):
    """Cross products of (..., 3) rows: np.cross's axis handling costs more than the product here."""
    out = np.empty_like(a)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out
