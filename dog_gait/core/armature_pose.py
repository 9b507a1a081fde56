"""The simulation's motion as an armature's pose bones (no bpy): each driven bone's rotation from
its rest (a quaternion) and the root's location, at some frames, in the armature's bone order,
through a bone map's retarget or for a rig of this add-on's own. The Blender layer writes these
into pose bones (live) or keyframes (bake)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .retarget import Retarget
from .simulation import Simulation
from .skeleton import matrix_to_quaternion


def _root_basis(simulation: Simulation, frames: np.ndarray) -> np.ndarray:
    """(N, 4, 4) the root's pose basis at ``frames``: its placement relative to its rest, in
    armature space."""
    return np.linalg.inv(simulation.skeleton.rest[0]) @ simulation.roots(frames)


@dataclass
class PoseArrays:
    """The dog's pose bones at some frames, in the armature's bone order."""

    rotations: np.ndarray   # (F, B, 4) quaternions, each bone's rotation from its rest
    locations: np.ndarray   # (F, B, 3)
    driven: np.ndarray      # (B,) bool: the bones the dog's motion poses (the others are left alone)
    root: int               # the bone that carries the dog, the one with a location


def pose_arrays(mapped: Retarget | None, simulation: Simulation, frames: np.ndarray) -> PoseArrays:
    """The dog's pose bones at simulation ``frames``, through the armature's ``mapped`` bones
    (None: a rig of this add-on, its bones the rig's own)."""
    frames = np.clip(frames, 0, simulation.frame_count - 1)
    basis = _root_basis(simulation, frames)
    if mapped is not None:
        local = simulation.local_rotations(frames)
        matrices, locations = mapped.pose(local, basis)
        driven = mapped.driven_bones
        # Only the driven bones' rotations are made: the others are left as they are.
        rotations = np.zeros(matrices.shape[:2] + (4,))
        rotations[..., 0] = 1.0
        rotations[:, driven] = matrix_to_quaternion(matrices[:, driven])
        return PoseArrays(rotations, locations, driven_mask(mapped, len(mapped.driven)), mapped.root_bone)
    rotations = np.empty((len(frames), simulation.rig.bone_count, 4))
    for n, frame in enumerate(frames):
        rotations[n] = simulation.pose(int(frame)).rotations
    rotations[:, 0] = matrix_to_quaternion(basis[:, :3, :3])
    locations = np.zeros((len(frames), simulation.rig.bone_count, 3))
    locations[:, 0] = basis[:, :3, 3]
    return PoseArrays(rotations, locations, np.ones(simulation.rig.bone_count, dtype=bool), 0)


def driven_mask(mapped: Retarget | None, count: int) -> np.ndarray:
    """(count,) bool: the pose bones the dog's motion poses, all of them without a map."""
    return mapped.driven >= 0 if mapped is not None else np.ones(count, dtype=bool)
