"""The body frame (no bpy): the dog's own frame, in which the body is posed before it is placed in
the world: the rest pose's centre of mass over its origin, the pelvis level (but for a jump's own
pitch, about the lateral axis through that centre of mass), facing -Y. The legs are posed once in
the frames of the body bones they hang from and carried from there; the trunk is posed above
them, its spine bent sideways into a turn."""

from __future__ import annotations

from functools import cached_property, partial

import numpy as np

from .joints import JointTrack
from .leg_ik import LegIK
from .names import SPINE_BONES
from .skeleton import Skeleton, affine_inverse, inverse_3x3, pitch_matrix

BODY_CHUNK = 1024    # frames per FK chunk, to bound memory
SPINE_MARGIN = 0.9   # of the spine joints' side-bend limits


class BodyFrame:
    """The body frame of one rig, its legs solved by ``ik``, its joint motion composed by ``track``."""

    def __init__(self, skeleton: Skeleton, track: JointTrack, ik: LegIK):
        self.skeleton, self.rig, self.track, self.ik = skeleton, skeleton.rig, track, ik
        self.compose = partial(track.compose, skeleton)
        self.compose_bones = partial(track.compose_bones, skeleton)
        # The rest pose's centre of mass above the frame's origin, the dog facing -Y.
        rest_com = skeleton.centre_of_mass(skeleton.rest_pose())[0]
        self.root = skeleton.rest_root()
        self.root[:3, 3] -= rest_com * np.array([1.0, 1.0, 0.0])
        self.pivot = rest_com * np.array([0.0, 0.0, 1.0])      # the body pitches about it

    def pitched(self, pitch: np.ndarray) -> np.ndarray:
        """(F, 4, 4) the body frame's rigid turns by ``pitch`` (F,) radians, nose-up, about the
        lateral axis through the rest pose's centre of mass."""
        turns = np.zeros((len(pitch), 4, 4))
        turns[:, :3, :3] = pitch_matrix(pitch)
        turns[:, :3, 3] = self.pivot - turns[:, :3, :3] @ self.pivot
        turns[:, 3, 3] = 1.0
        return turns

    def bend_spine(self, angles, curve):
        """Bend the spine sideways into the turn, so that hips and shoulders both sit on the
        path's arc, the whole bend the curvature times the hips-to-shoulders distance, shared
        equally by the spine joints, inside their limits."""
        rig = self.rig
        spine = np.array([rig.index(name) for name in SPINE_BONES])
        hips = rig.head[self.ik.roots[2:]].mean(axis=0)
        shoulders = rig.head[self.ik.roots[:2]].mean(axis=0)
        span = np.linalg.norm((shoulders - hips)[:2])
        # Which way a positive side bend about the first spine joint's z axis swings the shoulders:
        # towards the left (+X) is into a left turn.
        axis = self.skeleton.rest[spine[0], :3, 2]
        sign = np.sign(np.cross(axis, shoulders - rig.head[spine[0]])[0])
        bent = angles.copy()
        share = sign * curve * span / len(spine)
        low, high = rig.limits[spine, 2, 0], rig.limits[spine, 2, 1]
        bent[:, spine, 2] = np.clip(bent[:, spine, 2] + share[:, None], SPINE_MARGIN * low, SPINE_MARGIN * high)
        return bent

    def legs_in_anchors(self, angles, yaw):
        """The legs posed in the frames of the body bones they hang from, untwisted and twisted
        by ``yaw`` (F, 4): ``(pads, roots, moments)``, the paws' pads' centres (F, 4, 3) for each
        (points fixed to the paws, in the anchors' frames; the contact points below them are
        found in the body's), the legs' roots (F, 4, 3) and, twisted, each leg's mass-weighted
        sum of its segments' midpoints (F, 4, 3). A twist turns the leg below its bone about that
        bone's head, so the legs are posed once, untwisted."""
        F, J = len(angles), self.rig.bone_count
        legs, anchors = self.ik.leg_bones, self.ik.anchor_bones
        twisting = self.track.twist_bones
        pads, head = np.empty((F, 4, 3)), np.empty((F, 4, 3))
        pivot, frame = np.empty((F, 4, 3)), np.empty((F, 4, 3, 3))
        moments = np.empty((2, F, 4, 3))
        # Each leg's bones' masses, as (bones, legs) matrices: those the twist turns, and the rest.
        mass = np.zeros((2, len(legs), 4))
        for k, leg in enumerate(self.ik.legs):
            below = np.isin(leg.chain.bones, self.skeleton.descendants(twisting[k]))
            mass[0, np.searchsorted(legs, leg.chain.bones[below]), k] = self.rig.mass[leg.chain.bones[below]]
            mass[1, np.searchsorted(legs, leg.chain.bones[~below]), k] = self.rig.mass[leg.chain.bones[~below]]
        # A twist comes before its bone's own turn: about its rest frame below its parent.
        rest = self.skeleton.relative_rest[twisting, :3, :3]
        for start in range(0, F, BODY_CHUNK):
            frames = slice(start, min(F, start + BODY_CHUNK))
            world = np.zeros((frames.stop - start, J, 4, 4))
            world[:, anchors] = np.eye(4)
            world[:, legs, 3, 3] = 1.0
            self.skeleton.refresh(world, self.compose(angles[frames], np.zeros((frames.stop - start, 4)), legs), legs)
            pads[frames] = self.skeleton.pads(world[:, self.rig.paw_bone])
            head[frames] = world[:, self.ik.roots][..., :3, 3]
            pivot[frames] = world[:, twisting][..., :3, 3]
            frame[frames] = world[:, self.rig.parent[twisting]][..., :3, :3] @ rest
            mid = self.skeleton.midpoints(world, legs)
            moments[:, frames] = np.swapaxes(mass, -1, -2)[:, None] @ mid[None]
        # (Not quite orthonormal: Blender's rest frames of bones close to -Y are not.)
        twist = frame @ self.compose_bones(np.zeros((F, 4, 3)), yaw, twisting) @ inverse_3x3(frame)
        twisted = np.einsum("fkab,fkb->fka", twist, pads - pivot) + pivot
        turned = mass[0].sum(axis=0)[:, None] * pivot
        moment = np.einsum("fkab,fkb->fka", twist, moments[0] - turned) + turned + moments[1]
        return (pads, twisted), head, moment

    def pose(self, angles, yaw, legs, extras=True, pitch=None):
        """In the body frame, the paws (F, 4, 3) for each twist of ``legs``, the legs as
        :meth:`legs_in_anchors` posed them, placed below the body that ``angles`` and the legs'
        twists ``yaw`` pose, pitched by ``pitch`` (F,) (:meth:`pitched`; level without).
        With ``extras``, also the centre of mass, the legs' roots, how far the spine turns each
        leg's girdle and, relative to the root, the legs' anchors (F, A, 4, 4) and the
        mass-weighted sum of the trunk's segment midpoints (F, 3), everything but the legs (all
        with the last twist); without, only the bones between the root and the anchors are
        posed. ``legs`` None poses the trunk alone: no paws, and of the extras only what does not
        need the legs (not the centre of mass nor the legs' roots)."""
        F, J = len(angles), self.rig.bone_count
        leg_paws, leg_roots, leg_moments = legs if legs is not None else ((), None, None)
        paws = [np.empty((F, 4, 3)) for _ in leg_paws]
        anchors = self.ik.anchor_bones
        trunk_points = self.trunk_points_of
        out = dict(girdle_turn=np.empty((F, 4)), anchors=np.empty((F, len(anchors), 4, 4)), trunk=np.empty((F, 3)),
                   trunk_points=np.empty((F, len(trunk_points), 3))) if extras else {}
        if extras and legs is not None:
            out.update(com=np.empty((F, 3)), hips=np.empty((F, 4, 3)))
        parents = self.rig.parent[self.ik.roots]
        rest = self.skeleton.rest[parents, :3, :3]
        trunk = self.trunk_bones
        # Unpitched (frames between samples: their root carries the pitch), the root is the rest
        # frame's own, inverted once rather than at every frame.
        turns = None if pitch is None else self.pitched(pitch)
        unroot_level = np.linalg.inv(self.root)
        bones = trunk[1:] if extras else self.anchor_path
        for start in range(0, F, BODY_CHUNK):
            frames = slice(start, min(F, start + BODY_CHUNK))
            world = np.zeros((frames.stop - start, J, 4, 4))
            world[..., 3, 3] = 1.0
            world[:, 0] = self.root if turns is None else turns[frames] @ self.root
            if bones.size:
                self.skeleton.refresh(world, self.compose(angles[frames], yaw[frames], bones), bones)
            girdles = world[:, parents]                                                 # each leg's anchor
            turn, shift = girdles[..., :3, :3], girdles[..., :3, 3]
            for paw, leg_pads in zip(paws, leg_paws):
                # (The body frame's z is the world's.)
                paw[frames] = self.skeleton.below(np.einsum("fkab,fkb->fka", turn, leg_pads[frames]) + shift)
            if extras:
                girdle = turn @ np.swapaxes(rest, -1, -2)[None]
                out["girdle_turn"][frames] = np.arctan2(girdle[..., 1, 0], girdle[..., 0, 0])
                unroot = (np.broadcast_to(unroot_level, world[:, 0].shape) if turns is None
                          else affine_inverse(world[:, 0]))
                out["anchors"][frames] = unroot[:, None] @ world[:, anchors]
                points = self.skeleton.points(world, trunk_points)
                out["trunk_points"][frames] = (np.einsum("fab,fpb->fpa", unroot[:, :3, :3], points)
                                               + unroot[:, None, :3, 3])
                mid = self.skeleton.midpoints(world, trunk)
                moment = np.einsum("fja,j->fa", mid, self.rig.mass[trunk])
                out["trunk"][frames] = (np.einsum("fab,fb->fa", unroot[:, :3, :3], moment)
                                        + unroot[:, :3, 3] * self.rig.mass[trunk].sum())
                if legs is None:
                    continue
                out["hips"][frames] = np.einsum("fkab,fkb->fka", turn, leg_roots[frames]) + shift
                moment += np.einsum("fkab,fkb->fa", turn, leg_moments[frames])
                moment += np.einsum("k,fka->fa", self.leg_masses, shift)
                out["com"][frames] = moment / self.rig.mass.sum()
        return paws, out

    @cached_property
    def trunk_bones(self) -> np.ndarray:
        """Every bone but the legs', the root first."""
        return np.setdiff1d(np.arange(self.rig.bone_count), self.ik.leg_bones)

    @cached_property
    def trunk_points_of(self) -> np.ndarray:
        """Which of the skeleton's points (:attr:`Skeleton.point_names`) the trunk's bones make."""
        return np.setdiff1d(np.arange(len(self.skeleton.point_names)), self.leg_points_of)

    @cached_property
    def leg_points_of(self) -> np.ndarray:
        """Which of the skeleton's points the legs' bones make."""
        owner = np.r_[np.arange(self.rig.bone_count), self.skeleton.leaves]
        return np.flatnonzero(np.isin(owner, self.ik.leg_bones))

    @cached_property
    def leg_masses(self) -> np.ndarray:
        """(4,) each leg's mass."""
        return np.array([self.rig.mass[leg.chain.bones].sum() for leg in self.ik.legs])

    @cached_property
    def anchor_path(self) -> np.ndarray:
        """The bones between the root and the legs' anchors."""
        path = set()
        for bone in self.ik.anchor_bones:
            while bone > 0:
                path.add(int(bone))
                bone = self.rig.parent[bone]
        return np.array(sorted(path), dtype=np.int64)
