"""Forward kinematics of a rig, vectorised over frames.

Bone frames follow Blender exactly, so that a local rotation computed here is the pose bone's
``matrix_basis`` rotation in Blender: a bone's rest matrix has its Y axis along head->tail and its
X/Z axes from Blender's roll convention, and a posed bone's armature-space matrix is

    M[j] = M[parent] @ (Rest[parent]^-1 @ Rest[j]) @ R[j]

with the root's matrix given directly (the pelvis carries the dog through the world).
"""

from __future__ import annotations

from functools import cached_property, lru_cache

import numpy as np

from .rigspec import Rig


def bone_rest_matrix(head: np.ndarray, tail: np.ndarray, roll: float) -> np.ndarray:
    """The 4x4 armature-space rest matrix Blender gives a bone (``Bone.matrix_local``)."""
    rotation = _vec_roll_to_mat3(tail - head, roll)
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = head
    return out


def _vec_roll_to_mat3(vector: np.ndarray, roll: float) -> np.ndarray:
    # The same construction as Blender's vec_roll_to_mat3_normalized: the shortest-arc rotation
    # from +Y to the bone, with its special case near -Y, then the roll about the bone.
    x, y, z = vector / np.linalg.norm(vector)
    theta = 1.0 + y
    theta_alt = x * x + z * z
    if theta > 6.1e-3 or theta_alt > 2.5e-4**2:
        if theta <= 6.1e-3:
            theta = theta_alt * 0.5 + theta_alt * theta_alt * 0.125
        base = np.array([
            [1 - x * x / theta, x, -x * z / theta],
            [-x, y, -z],
            [-x * z / theta, z, 1 - z * z / theta],
        ])
    else:
        base = np.diag([-1.0, -1.0, 1.0])
    return axis_angle_matrix(np.array([x, y, z]), roll) @ base


def axis_angle_matrix(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about a unit axis (3,) or axes (..., 3) by angle(s), right-handed."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    x, y, z = np.moveaxis(np.broadcast_to(axis, np.broadcast_shapes(axis.shape, angle.shape + (3,))), -1, 0)
    c, s = np.cos(angle), np.sin(angle)
    t = 1.0 - c
    # Written element by element into one array: stacking rows is several times slower here.
    out = np.empty(x.shape + (3, 3))
    out[..., 0, 0] = t * x * x + c
    out[..., 0, 1] = t * x * y - s * z
    out[..., 0, 2] = t * x * z + s * y
    out[..., 1, 0] = t * x * y + s * z
    out[..., 1, 1] = t * y * y + c
    out[..., 1, 2] = t * y * z - s * x
    out[..., 2, 0] = t * x * z - s * y
    out[..., 2, 1] = t * y * z + s * x
    out[..., 2, 2] = t * z * z + c
    return out


def pitch_matrix(pitch: np.ndarray | float) -> np.ndarray:
    """(..., 3, 3) turns nose-up by ``pitch`` radians about the lateral axis: the dog faces -Y, so
    its head rises turning about -X."""
    return axis_angle_matrix(np.array([-1.0, 0.0, 0.0]), pitch)


def line_pitch(line: np.ndarray) -> np.ndarray:
    """(...,) how far ``line`` (..., 3) rises above the horizontal, radians."""
    return np.arctan2(line[..., 2], np.hypot(line[..., 0], line[..., 1]))


def euler_xyz_matrix(angles: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from Blender 'XYZ' Euler angles (..., 3): Rz @ Ry @ Rx."""
    angles = np.asarray(angles, dtype=float)
    cx, cy, cz = np.moveaxis(np.cos(angles), -1, 0)
    sx, sy, sz = np.moveaxis(np.sin(angles), -1, 0)
    sx_sy, cx_sy = sx * sy, cx * sy
    out = np.empty(angles.shape[:-1] + (3, 3))
    out[..., 0, 0] = cy * cz
    out[..., 0, 1] = sx_sy * cz - cx * sz
    out[..., 0, 2] = cx_sy * cz + sx * sz
    out[..., 1, 0] = cy * sz
    out[..., 1, 1] = sx_sy * sz + cx * cz
    out[..., 1, 2] = cx_sy * sz - sx * cz
    out[..., 2, 0] = -sy
    out[..., 2, 1] = sx * cy
    out[..., 2, 2] = cx * cy
    return out


def euler_xyz_quaternion(angles: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) as (w, x, y, z) of :func:`euler_xyz_matrix` (qz qy qx), sign
    not canonical."""
    half = 0.5 * np.asarray(angles, dtype=float)
    cx, cy, cz = np.moveaxis(np.cos(half), -1, 0)
    sx, sy, sz = np.moveaxis(np.sin(half), -1, 0)
    cz_cy, sz_sy, cz_sy, sz_cy = cz * cy, sz * sy, cz * sy, sz * cy
    out = np.empty(half.shape[:-1] + (4,))
    out[..., 0] = cz_cy * cx + sz_sy * sx
    out[..., 1] = cz_cy * sx - sz_sy * cx
    out[..., 2] = cz_sy * cx + sz_cy * sx
    out[..., 3] = sz_cy * cx - cz_sy * sx
    return out


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a b of quaternions (..., 4) as (w, x, y, z): the rotation b, then a."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) as (w, x, y, z)."""
    w, x, y, z = (q[..., n] for n in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quaternion(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) as (w, x, y, z), w >= 0, from rotation matrices (..., 3, 3)."""
    m = np.asarray(m, dtype=float)
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    xx, yy, zz = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    xy, xz, yx, yz, zx, zy = m[..., 0, 1], m[..., 0, 2], m[..., 1, 0], m[..., 1, 2], m[..., 2, 0], m[..., 2, 1]
    candidates = np.stack([
        np.stack([1 + trace, zy - yz, xz - zx, yx - xy], -1),
        np.stack([zy - yz, 1 + xx - yy - zz, xy + yx, xz + zx], -1),
        np.stack([xz - zx, xy + yx, 1 - xx + yy - zz, yz + zy], -1),
        np.stack([yx - xy, xz + zx, yz + zy, 1 - xx - yy + zz], -1),
    ], -2)
    # Each row is 4|q| * q scaled by a different component; take the best-conditioned row.
    diag = np.stack([trace, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def inverse_3x3(m: np.ndarray) -> np.ndarray:
    """The inverses of 3x3 matrices (..., 3, 3), in closed form (the adjugate over the
    determinant): numpy's batched inverse solves each small matrix on its own, about 10 us
    apiece, which made it the largest cost of a run."""
    c0, c1, c2 = m[..., :, 0], m[..., :, 1], m[..., :, 2]
    rows = np.stack([np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1)], axis=-2)
    det = np.sum(c0 * rows[..., 0, :], axis=-1)
    return rows / det[..., None, None]


def affine_inverse(m: np.ndarray) -> np.ndarray:
    """The inverses of affine 4x4 transforms (..., 4, 4) (their last row 0, 0, 0, 1)."""
    out = np.zeros(m.shape, dtype=np.result_type(m, float))
    turn = inverse_3x3(m[..., :3, :3])
    out[..., :3, :3] = turn
    out[..., :3, 3] = -np.einsum("...ab,...b->...a", turn, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _local(relative, rotations):
    """Bones' transforms relative to their parents (F, n, 3, 4), ``[R_rel @ R | t_rel]``, from
    their local rotations (F, n, 3, 3) and parent-relative rest transforms ``relative`` (n, 3, 4)."""
    local = np.empty(rotations.shape[:2] + (3, 4))
    np.matmul(relative[None, :, :, :3], rotations, out=local[..., :3])
    local[..., 3] = relative[:, :, 3]
    return local


def _place(world, local, levels):
    """Bones of ``world`` posed in place from their transforms relative to their parents
    ``local`` (F, n, 3, 4). ``levels``, parents first: groups of the bones' entries in ``world``,
    their entries in ``local`` and their parents' in ``world``."""
    # M[j] = M[parent] @ local[j]: one 3x3 @ 3x4 product per bone.
    for entries, rows, parents in levels:
        if len(entries) == 1:       # one bone (a leg's chain): views, written in place
            entry, parent = int(entries[0]), int(parents[0])
            placed = world[:, entry, :3]
            np.matmul(world[:, parent, :3, :3], local[:, int(rows[0])], out=placed)
            placed[..., 3] += world[:, parent, :3, 3]
            continue
        parent = world[:, parents]
        placed = parent[..., :3, :3] @ local[:, rows]
        placed[..., 3] += parent[..., :3, 3]
        world[:, entries, :3] = placed
    return world


@lru_cache(maxsize=8)
def skeleton_of(rig: Rig) -> Skeleton:
    """The rig's :class:`Skeleton`, made once for the runs of a course and its plans (a rig is
    hashed by identity; the few last rigs' are kept). The arrays it makes on construction are
    read-only, as they are shared (what it works out later, it keeps and never changes)."""
    skeleton = Skeleton(rig)
    for value in vars(skeleton).values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    return skeleton


class Skeleton:
    """Rest frames and FK for one rig."""

    def __init__(self, rig: Rig):
        self.rig = rig
        J = rig.bone_count
        self.rest = np.stack([bone_rest_matrix(rig.head[j], rig.tail[j], rig.roll[j]) for j in range(J)])
        self.rest_inverse = np.linalg.inv(self.rest)
        # Parent-relative rest transform of every bone (identity placement for the root).
        self.relative_rest = np.stack([
            self.rest_inverse[p] @ self.rest[j] if p >= 0 else np.eye(4) for j, p in enumerate(rig.parent)
        ])
        self.connected = np.array([
            p >= 0 and np.allclose(rig.head[j], rig.tail[p], atol=1e-6) for j, p in enumerate(rig.parent)
        ])
        depth = np.zeros(J, dtype=np.int64)
        for j, p in enumerate(rig.parent):  # parents come first in a Rig
            depth[j] = depth[p] + 1 if p >= 0 else 0
        self.depth = depth
        # Each paw's pad: the centre of its rounded tip, in its bone's local frame, as high above
        # the rest contact point as that is below the bone's tail, and that height. The contact
        # point is the pad's lowest point, straight below its centre however the digits turn: a
        # paw rolling onto its toes rolls on the pad, where a point fixed to the bone would press
        # the pad's skin into the ground (4.8 mm at a jump's push).
        self.pad_height = np.maximum(-rig.paw_offset[:, 2], 0.0)
        self.pad_local = np.stack([
            self.rest_inverse[b] @ np.append(rig.tail[b] + rig.paw_offset[k] + (0.0, 0.0, self.pad_height[k]), 1.0)
            for k, b in enumerate(rig.paw_bone)
        ])[:, :3]

    @cached_property
    def leaves(self) -> np.ndarray:
        has_child = np.zeros(self.rig.bone_count, dtype=bool)
        has_child[self.rig.parent[self.rig.parent >= 0]] = True
        return np.flatnonzero(~has_child)

    @cached_property
    def point_names(self) -> tuple[str, ...]:
        """Every bone head, then the tail of each leaf bone as ``"<bone>.tail"``."""
        names = self.rig.names
        return tuple(names) + tuple(f"{names[j]}.tail" for j in self.leaves)

    @cached_property
    def point_radii(self) -> np.ndarray:
        return np.concatenate([self.rig.radius, self.rig.radius[self.leaves]])

    def rest_root(self) -> np.ndarray:
        """The root bone's world matrix in the rest pose."""
        return self.rest[0].copy()

    def forward(self, rotations: np.ndarray, root: np.ndarray) -> np.ndarray:
        """World matrices (F, J, 4, 4) from local rotations (F, J, 3, 3) and root matrices (F, 4, 4).

        ``rotations[:, 0]`` is ignored: the root's full matrix is ``root``.
        """
        rotations = np.asarray(rotations, dtype=float)
        F, J = rotations.shape[:2]
        world = np.zeros((F, J, 4, 4))
        world[..., 3, 3] = 1.0
        world[:, 0] = root
        return self.refresh(world, rotations[:, 1:], np.arange(1, J))

    def refresh(self, world: np.ndarray, rotations: np.ndarray, bones: np.ndarray) -> np.ndarray:
        """``world`` with the matrices of ``bones`` recomputed in place from their local
        rotations (F, len(bones), 3, 3), each bone's parent either among ``bones`` or already
        right in ``world``: the IK re-poses the legs this way without the rest of the body."""
        return self.place(world, self.local(rotations, bones), bones)

    def local(self, rotations: np.ndarray, bones: np.ndarray) -> np.ndarray:
        """(F, len(bones), 3, 4) the transforms of ``bones`` relative to their parents, from
        their local rotations (F, len(bones), 3, 3)."""
        return _local(self.relative_rest[bones, :3, :], rotations)

    def place(self, world: np.ndarray, local: np.ndarray, bones: np.ndarray) -> np.ndarray:
        """:meth:`refresh` from the transforms of :meth:`local`."""
        return _place(world, local, self._levels_of(tuple(int(b) for b in bones)))

    def _levels_of(self, bones: tuple[int, ...]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``bones`` grouped by depth, parents first: each group's bone indices, their positions
        in ``bones`` and their parents."""
        cache = self.__dict__.setdefault("_levels_cache", {})
        if bones not in cache:
            order = np.array(bones)
            depth = self.depth[order]
            cache[bones] = [(order[depth == d], np.flatnonzero(depth == d), self.rig.parent[order[depth == d]])
                            for d in np.unique(depth)]
        return cache[bones]

    def descendants(self, bone: int) -> np.ndarray:
        """``bone`` and every bone below it."""
        below = np.zeros(self.rig.bone_count, dtype=bool)
        below[bone] = True
        for j in range(bone + 1, self.rig.bone_count):    # parents come first
            below[j] = below[self.rig.parent[j]]
        return np.flatnonzero(below)

    def chain(self, bones) -> "Chain":
        """``bones`` (each one's parent among them but one, their anchor) to pose on their own."""
        return Chain(self, bones)

    def heads(self, world: np.ndarray) -> np.ndarray:
        return world[..., :3, 3]

    def tails(self, world: np.ndarray) -> np.ndarray:
        length = self.rig.length
        return world[..., :3, 3] + world[..., :3, 1] * length[:, None]

    def points(self, world: np.ndarray, which=None) -> np.ndarray:
        """(F, P, 3) world positions named by :attr:`point_names`; with ``which``, only those."""
        if which is None:
            return np.concatenate([self.heads(world), self.tails(world)[:, self.leaves]], axis=1)
        J = self.rig.bone_count
        bones = np.where(which < J, which, self.leaves[np.maximum(which - J, 0)])
        reach = np.where(which < J, 0.0, self.rig.length[bones])
        posed = world[:, bones]
        return posed[..., :3, 3] + posed[..., :3, 1] * reach[:, None]

    def midpoints(self, world: np.ndarray, bones: np.ndarray) -> np.ndarray:
        """(F, len(bones), 3) the midpoints of ``bones``' segments, where their masses sit."""
        posed = world[:, bones]
        return posed[..., :3, 3] + posed[..., :3, 1] * (0.5 * self.rig.length[bones, None])

    def centre_of_mass(self, world: np.ndarray) -> np.ndarray:
        """(F, 3) whole-body centre of mass, each segment's mass at its midpoint."""
        mid = self.midpoints(world, np.arange(self.rig.bone_count))
        return np.einsum("fja,j->fa", mid, self.rig.mass) / self.rig.mass.sum()

    def paws(self, world: np.ndarray) -> np.ndarray:
        """(F, 4, 3) world contact points, LF, RF, LH, RH."""
        return self.contacts(world[:, self.rig.paw_bone])

    def contacts(self, paw_bones: np.ndarray) -> np.ndarray:
        """(..., 4, 3) the contact points of the paws' bones' world matrices (..., 4, 4, 4): each
        pad's centre, less its height (``world`` z up: the ground's)."""
        return self.below(self.pads(paw_bones))

    def below(self, pads: np.ndarray) -> np.ndarray:
        """(..., 4, 3) the contact points below the pads' centres ``pads`` (..., 4, 3), given in a
        frame whose z is the world's."""
        return pads - np.c_[np.zeros((4, 2)), self.pad_height]

    def pads(self, paw_bones: np.ndarray) -> np.ndarray:
        """(..., 4, 3) the pads' centres of the paws' bones' matrices (..., 4, 4, 4), in any frame:
        points fixed to their bones, unlike the contact points below them."""
        return np.einsum("...kab,kb->...ka", paw_bones[..., :3, :3], self.pad_local) + paw_bones[..., :3, 3]

    def rest_pose(self, frames: int = 1) -> np.ndarray:
        """World matrices of the rest pose, repeated over ``frames``."""
        rotations = np.broadcast_to(np.eye(3), (frames, self.rig.bone_count, 3, 3))
        return self.forward(rotations, np.broadcast_to(self.rest_root(), (frames, 4, 4)))


class Chain:
    """Some bones of a skeleton hanging from one anchor bone, posed in a compact world array of
    their own (F, 1 + n, 4, 4): the anchor's matrix in entry 0, then the bones in the order
    given (parents first). The leg IK works on each leg this way."""

    def __init__(self, skeleton: Skeleton, bones):
        rig = skeleton.rig
        self.bones = np.asarray(bones)
        anchors = set(rig.parent[self.bones]) - set(self.bones.tolist())
        if len(anchors) != 1:
            raise ValueError(f"a chain hangs from one bone, not {sorted(anchors)}")
        self.columns = np.r_[anchors.pop(), self.bones]
        self.entry = {int(bone): n for n, bone in enumerate(self.columns)}
        depth = skeleton.depth[self.bones]
        parents = np.array([self.entry[int(rig.parent[bone])] for bone in self.bones])
        self.levels = [(rows + 1, rows, parents[rows])
                       for rows in (np.flatnonzero(depth == d) for d in np.unique(depth))]

    def pose(self, world: np.ndarray, local: np.ndarray) -> np.ndarray:
        """``world`` (F, 1 + n, 4, 4) with the bones re-posed in place below the anchor it holds,
        from their transforms relative to their parents (F, n, 3, 4)."""
        return _place(world, local, self.levels)
