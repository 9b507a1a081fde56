"""Driving any quadruped armature (no bpy): the canonical joints of ``rigs/`` mapped onto its bones,
and a rig for the core built from that armature's own bones.

The core runs on a :class:`~.rigspec.Rig` whose bones are the armature's: each mapped bone keeps its
head, tail and place in the hierarchy, so the core's forward kinematics is the armature's and its
paws, placed by the core, are the armature's paws. Only the roll is the canonical bone's (its x axis
the flexion axis), so that the gait files' angles mean the same joint motion on any rig; the pose
of each armature bone is the core's rotation turned into the bone's own roll.

Where the armature's chain has more bones than the canonical one, the bones in between share the
rotation of the canonical segment they continue. Where it has fewer, the missing segment is a
short stub held straight, so the armature's bone that spans it turns with the segment above it. An
armature without digits gets a small paw 1 cm ahead of its last leg bone's tip.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from .names import DIGITS, FORE, LEG_BONES, PAW_ORDER, REQUIRED, STUBS, digits_bone, girdle, leg_bone_names
from .rigspec import Rig
from .skeleton import Skeleton, bone_rest_matrix

_STUB_LENGTH = 1e-3     # m
_PAW_LENGTH = 0.01      # m, the paw made for an armature without digits
_STANDING = 0.05        # m, how far the rest pose's lowest paw tip may be from z = 0


class MapError(ValueError):
    """A bone map that cannot drive its armature; the message is one line naming the joints."""


@dataclass(frozen=True)
class Armature:
    """An armature at rest, in armature space: bone names in the armature's order, each bone's
    parent (-1 for none), rest matrix (Blender's ``Bone.matrix_local``) and length. ``name`` is
    what messages call it (in Blender, the object the user sees); ``data``, where that is another
    name, the armature data whose rest pose it is, named where the rest pose is what is wrong."""

    name: str
    names: tuple[str, ...]
    parent: np.ndarray     # (B,)
    matrix: np.ndarray     # (B, 4, 4)
    length: np.ndarray     # (B,)
    data: str = ""

    @property
    def rest_owner(self) -> str:
        """What holds the rest pose, for messages about it."""
        return f"{self.name} (armature '{self.data}')" if self.data and self.data != self.name else self.name

    @property
    def head(self) -> np.ndarray:
        return self.matrix[:, :3, 3]

    @property
    def tail(self) -> np.ndarray:
        return self.head + self.matrix[:, :3, 1] * self.length[:, None]

    def index(self, name: str) -> int:
        return self.names.index(name)

    def forward(self, rotations: np.ndarray, locations: np.ndarray) -> np.ndarray:
        """World matrices (F, B, 4, 4) of pose-bone bases, as Blender poses them: a bone's matrix
        is its parent's @ (parent's rest^-1 @ its rest) @ its basis."""
        F, B = rotations.shape[:2]
        basis = np.zeros((F, B, 4, 4))
        basis[..., :3, :3], basis[..., :3, 3], basis[..., 3, 3] = rotations, locations, 1.0
        world = np.empty_like(basis)
        for b in range(B):    # parents come first in Blender's bone order
            p = self.parent[b]
            placed = self.matrix[b] if p < 0 else world[:, p] @ np.linalg.inv(self.matrix[p]) @ self.matrix[b]
            world[:, b] = placed @ basis[:, b]
        return world

    def ancestors(self, bone: int) -> list[int]:
        out = []
        while self.parent[bone] >= 0:
            bone = int(self.parent[bone])
            out.append(bone)
        return out


@dataclass(frozen=True, eq=False)
class Retarget:
    """The core's rig for an armature, and how its poses go onto the armature's bones."""

    rig: Rig
    driven: np.ndarray     # (B,) the rig bone that poses each armature bone, or -1
    reroll: np.ndarray     # (B, 3, 3) the armature bone's rest frame in its rig bone's

    @cached_property
    def driven_bones(self) -> np.ndarray:
        """The armature bones the rig poses."""
        return np.flatnonzero(self.driven >= 0)

    @cached_property
    def root_bone(self) -> int:
        """The armature bone that carries the dog: the one the rig's root poses."""
        return int(np.flatnonzero(self.driven == 0)[0])

    @cached_property
    def _unroll(self) -> np.ndarray:
        """(D, 3, 3) the inverses of :attr:`reroll` at the driven bones."""
        return np.linalg.inv(self.reroll[self.driven_bones])

    def pose(self, rotations: np.ndarray, root_basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pose-bone (rotation matrices (F, B, 3, 3), locations (F, B, 3)) of the driven bones
        (the others at rest) from the rig's local rotations (F, J, 3, 3) and its root's pose
        basis (F, 4, 4)."""
        driven = self.driven_bones
        source = self.driven[driven]
        local = rotations[:, source].copy()
        root = source == 0
        local[:, root] = root_basis[:, None, :3, :3]
        # The same motion seen from the armature bone's own rest frame: D^-1 @ R @ D.
        out = np.broadcast_to(np.eye(3), (len(rotations), len(self.driven), 3, 3)).copy()
        out[:, driven] = self._unroll[None] @ local @ self.reroll[driven][None]
        locations = np.zeros((len(rotations), len(self.driven), 3))
        locations[:, driven[root]] = np.einsum("bij,fj->fbi", self._unroll[root], root_basis[:, :3, 3])
        return out, locations


def missing(bone_map: dict[str, str]) -> list[str]:
    """The required joints ``bone_map`` leaves unmapped."""
    return [joint for joint in REQUIRED if not bone_map.get(joint)]


def retarget(base: Rig, armature: Armature, bone_map: dict[str, str]) -> Retarget:
    """The core's rig for ``armature`` driven through ``bone_map`` (canonical joint of ``base``
    -> armature bone name)."""
    bone_map = {joint: bone for joint, bone in bone_map.items() if bone}
    lacking = missing(bone_map)
    if lacking:
        raise MapError(f"{armature.name}: bone map: required joints not mapped: {', '.join(lacking)}")
    unknown = sorted(set(bone_map) - set(base.names))
    if unknown:
        raise MapError(f"{armature.name}: bone map: '{unknown[0]}' is not a joint of rig '{base.name}'")
    for joint, bone in bone_map.items():
        if bone not in armature.names:
            raise MapError(f"{armature.name}: bone map: joint '{joint}' names bone '{bone}', which it does not have")
    used = [bone for bone in bone_map.values()]
    twice = sorted({bone for bone in used if used.count(bone) > 1})
    if twice:
        raise MapError(f"{armature.name}: bone map: bone '{twice[0]}' is mapped to more than one joint")
    return _Builder(base, armature, bone_map).build()


class _Builder:
    """The rig's bones follow the armature's hierarchy: each mapped bone hangs from its nearest
    mapped ancestor, through the unmapped bones between them; stubs and made paws then go where
    the canonical chain needs them."""

    def __init__(self, base: Rig, armature: Armature, bone_map: dict[str, str]):
        self.base, self.armature, self.map = base, armature, bone_map
        self.base_rest = Skeleton(base).rest
        self.bone_of = {joint: armature.index(bone) for joint, bone in bone_map.items()}
        self.joint_of = {bone: joint for joint, bone in self.bone_of.items()}
        # The radii and the tibiae, and what hangs from them: the legs' lowest bones.
        legs = {self.bone_of[leg_bone_names(paw)[2 if girdle(paw) == FORE else 1]] for paw in PAW_ORDER}
        below = [b for b in range(len(armature.names)) if b in legs or legs & set(armature.ancestors(b))]
        lowest = float(armature.tail[below, 2].min())
        if abs(lowest) > _STANDING:
            raise MapError(f"{armature.rest_owner}: its rest pose must stand on z = 0 in armature space "
                           f"(its lowest paw is at {lowest:.3f} m)")
        if armature.head[self.bone_of["spine.003"], 1] >= armature.head[self.bone_of["pelvis"], 1]:
            raise MapError(f"{armature.rest_owner}: it must face -Y at rest (its withers are behind its pelvis)")
        self.nodes: dict[str, dict] = {}   # rig bone name -> its bone, parents linked by name
        self.held: set[str] = set()
        self.spans: dict[str, list[str]] = {}

    def node(self, name, parent, head, tail, like, mass=0.0, weight=None, limits=None, source=-1):
        canonical = self.base.index(like)
        self.nodes[name] = dict(
            like=like, parent=parent, head=np.array(head, dtype=float), tail=np.array(tail, dtype=float),
            roll=_roll_for_x(head, tail, self.base_rest[canonical, :3, 0]), mass=mass,
            weight=self.base.weight[canonical] if weight is None else weight, radius=self.base.radius[canonical],
            limits=self.base.limits[canonical] if limits is None else limits, source=source)

    def build(self) -> Retarget:
        base, armature = self.base, self.armature
        for bone in sorted(self.joint_of, key=lambda b: len(armature.ancestors(b))):   # parents first
            self._mapped(self.joint_of[bone], bone)
        self._followers()
        for joint in base.names:
            if joint in self.map:
                continue
            if joint in STUBS and (self._carries(joint) or joint.split(".")[0] in LEG_BONES["F"] + LEG_BONES["H"]):
                self._stub(joint)
            elif joint in DIGITS:
                self._paw(joint)
            self.held.add(joint)
        return self._finish()

    def _mapped_above(self, joint):
        """The nearest canonical ancestor of ``joint`` that is mapped, or None."""
        base = self.base
        j = base.parent[base.index(joint)]
        while j >= 0 and base.names[j] not in self.map:
            j = base.parent[j]
        return base.names[j] if j >= 0 else None

    def _mapped(self, joint, bone):
        armature = self.armature
        chain = armature.ancestors(bone)
        above = self._mapped_above(joint)
        if joint == "pelvis":
            mapped = [b for b in chain if b in self.joint_of]
            if mapped:
                raise MapError(f"{armature.name}: bone map: the pelvis '{armature.names[bone]}' hangs from "
                               f"'{armature.names[mapped[0]]}' (mapped to '{self.joint_of[mapped[0]]}'); it must "
                               "carry the others")
            self.node(joint, "", armature.head[bone], armature.tail[bone], joint, mass=self._mass(joint), source=bone)
            return
        if above is not None and self.bone_of[above] not in chain:
            raise MapError(f"{armature.name}: bone map: joint '{joint}' -> '{armature.names[bone]}' is not below "
                           f"'{above}' -> '{armature.names[self.bone_of[above]]}' in the armature")
        k = next(n for n, b in enumerate(chain) if b in self.joint_of)
        parent = self.joint_of[chain[k]]
        span = parent
        for link in chain[:k][::-1]:
            # An armature bone between two mapped ones continues the segment above it; it shares
            # that segment's rotation if it is a link of a chain (and not off the root).
            name = "~" + armature.names[link]
            if name not in self.nodes:
                self.node(name, parent, armature.head[link], armature.tail[link], span, source=link)
                if span != "pelvis" and np.count_nonzero(armature.parent == link) == 1:
                    self.spans.setdefault(span, []).append(name)
            parent = name
        self.node(joint, parent, armature.head[bone], armature.tail[bone], joint, mass=self._mass(joint), source=bone)

    def _toe(self, bone: dict) -> np.ndarray:
        """Where a paw meets the ground: below the foremost tip of its bone and of everything that
        hangs from it (a wolf's toes reach past its digits bone), so that rolling onto it lifts
        the rest of the paw."""
        tips = [bone["tail"]]
        if bone["source"] >= 0:
            armature = self.armature
            below = [b for b in range(len(armature.names)) if bone["source"] in armature.ancestors(b)]
            tips += list(armature.tail[below]) + list(armature.head[below])
        tip = min(tips, key=lambda point: point[1]).copy()
        tip[2] = 0.0
        return tip

    def _followers(self):
        """The unmapped bones hanging from the legs (a wolf's toes): carried along unposed, in the
        rig so that the core keeps them above the ground too."""
        armature = self.armature
        limbs = {f"{bone}.{side}" for side in "LR" for bones in LEG_BONES.values() for bone in bones}
        for bone in range(len(armature.names)):          # parents come first
            if bone in self.joint_of or "~" + armature.names[bone] in self.nodes:
                continue
            parent = armature.parent[bone]
            above = self.joint_of.get(parent) or ("~" + armature.names[parent] if parent >= 0 else None)
            in_a_leg = above in limbs or (above is not None and above.startswith("~")
                                          and above in self.nodes and self.nodes[above]["like"] in limbs)
            if above in self.nodes and in_a_leg:
                self.node("~" + armature.names[bone], above, armature.head[bone], armature.tail[bone],
                          self.nodes[above]["like"])

    def _mass(self, joint) -> float:
        return float(self.base.mass[self.base.index(joint)])

    def _carries(self, joint) -> bool:
        """Whether a mapped joint hangs below ``joint`` in the canonical chain."""
        base = self.base
        children = [base.names[c] for c in np.flatnonzero(base.parent == base.index(joint))]
        return any(child in self.map or (child in STUBS and self._carries(child)) for child in children)

    def _stub(self, joint):
        """A short straight piece held at rest, put in above the mapped joint below ``joint``
        (where it starts), or at the end of the bone above where nothing below is mapped."""
        base = self.base
        below = joint
        while below is not None and below not in self.map:
            below = next((base.names[c] for c in np.flatnonzero(base.parent == base.index(below))
                          if base.names[c] in self.map or base.names[c] in STUBS), None)
        if below is not None:
            child = self.nodes[below]
            head, direction = child["head"], child["tail"] - child["head"]
            parent, child["parent"] = child["parent"], joint
        else:
            parent = base.names[base.parent[base.index(joint)]]
            above = self.nodes[parent]
            head, direction = above["tail"], above["tail"] - above["head"]
        self.node(joint, parent, head, head + _STUB_LENGTH * direction / np.linalg.norm(direction), joint,
                  weight=0.0, limits=np.zeros((3, 2)))

    def _paw(self, joint):
        """A small paw lying flat, ahead of the leg's last bone."""
        parent = self.base.names[self.base.parent[self.base.index(joint)]]
        tip = self.nodes[parent]["tail"]
        self.node(joint, parent, tip, tip + [0.0, -_PAW_LENGTH, 0.0], joint, mass=self._mass(joint))

    def _widened(self, rig: Rig) -> np.ndarray:
        """The rig's limits, each mapped joint's flexion range (about x) widened by how much its
        rest pose is bent other than the canonical rig's: a leg that stands straighter may fold
        further from its rest, as far as the canonical leg folds from the same bend."""
        base = self.base
        limits = rig.limits.copy()
        ours, theirs = Skeleton(rig), Skeleton(base)
        for j, name in enumerate(rig.names):
            c = base.index(name) if name in self.map else -1
            # Only where the joint joins the same segment as in the canonical rig.
            if c < 0 or rig.parent[j] < 0 or rig.names[rig.parent[j]] != base.names[base.parent[c]]:
                continue
            bend = _rest_bend(ours, j) - _rest_bend(theirs, c)
            if ours.rest[rig.parent[j], :3, 1] @ theirs.rest[base.parent[c], :3, 1] < 0:
                bend += np.pi                       # the parent bones point opposite ways
            bend = (bend + np.pi) % (2 * np.pi) - np.pi
            low, high = base.limits[c, 0]
            limits[j, 0] = min(low, low - bend), max(high, high - bend)
        return limits

    def _order(self) -> list[str]:
        children: dict[str, list[str]] = {}
        for name, node in self.nodes.items():
            children.setdefault(node["parent"], []).append(name)
        order, todo = [], ["pelvis"]
        while todo:
            name = todo.pop(0)
            order.append(name)
            todo += children.get(name, [])
        return order

    def _finish(self) -> Retarget:
        base, armature = self.base, self.armature
        names = tuple(self._order())
        bones = [self.nodes[name] for name in names]
        mass = np.array([b["mass"] for b in bones])
        head = np.array([b["head"] for b in bones])
        tail = np.array([b["tail"] for b in bones])
        roll = np.array([b["roll"] for b in bones])
        paw_bone = np.array([names.index(digits_bone(paw)) for paw in PAW_ORDER])
        paw_offset = np.array([self._toe(bones[j]) for j in paw_bone]) - tail[paw_bone]
        scale = _leg_length(head, tail, names) / leg_length(base)
        # The rest pose stands on z = 0, so no bone's skin reaches below the ground there, nor
        # below the bone where it is (a bone ending on the ground has none): the canonical radii,
        # scaled, would sink a rig's low toes (a wolf's tips, 13 mm up, by 26 mm).
        radius = np.minimum(np.array([b["radius"] for b in bones]) * scale,
                            np.maximum(np.minimum(head[:, 2], tail[:, 2]), 0.0))
        digest = hashlib.sha256(repr((base.digest, names, head.round(7).tolist(), tail.round(7).tolist(),
                                      roll.round(7).tolist(), radius.round(7).tolist(),
                                      sorted(self.map.items()))).encode()).hexdigest()
        rig = Rig(name=_safe(armature.name), path=base.path, digest=digest, body_mass=base.body_mass * scale ** 3,
                  withers_height=float(head[names.index("spine.003"), 2]), names=names,
                  parent=np.array([names.index(b["parent"]) if b["parent"] else -1 for b in bones], dtype=np.int64),
                  head=head, tail=tail, roll=roll, mass=mass / mass.sum(),
                  weight=np.array([b["weight"] for b in bones]),
                  radius=radius,
                  limits=np.array([b["limits"] for b in bones]), paw_bone=paw_bone, paw_offset=paw_offset,
                  anatomical={k: v for k, v in base.anatomical.items() if k in self.map},
                  spans={k: tuple(v) for k, v in self.spans.items()}, held=frozenset(self.held))
        rig = replace(rig, limits=self._widened(rig))
        rest = Skeleton(rig).rest
        driven = np.full(len(armature.names), -1, dtype=np.int64)
        reroll = np.broadcast_to(np.eye(3), (len(armature.names), 3, 3)).copy()
        for j, b in enumerate(bones):
            if b["source"] >= 0:
                driven[b["source"]] = j
                reroll[b["source"]] = np.linalg.inv(rest[j, :3, :3]) @ armature.matrix[b["source"], :3, :3]
        return Retarget(rig=rig, driven=driven, reroll=reroll)


def _rest_bend(skeleton: Skeleton, bone: int) -> float:
    """How far a bone's rest direction is turned about its x axis from its parent's."""
    relative = skeleton.relative_rest[bone, :3, :3]
    return float(np.arctan2(relative[2, 1], relative[1, 1]))


def _roll_for_x(head, tail, x_axis) -> float:
    """The roll that turns a bone's x axis as near ``x_axis`` as its direction allows."""
    base = bone_rest_matrix(np.asarray(head, float), np.asarray(tail, float), 0.0)[:3, :3]
    # Rolling by r about the bone's y axis turns x into x0 cos r - z0 sin r.
    return float(np.arctan2(-x_axis @ base[:, 2], x_axis @ base[:, 0]))


def leg_length(rig: Rig) -> float:
    """m, a foreleg's and a hindleg's bones end to end: how big the dog is."""
    return _leg_length(rig.head, rig.tail, rig.names)


def _leg_length(head, tail, names) -> float:
    length = np.linalg.norm(tail - head, axis=1)
    return float(sum(length[names.index(f"{bone}.L")] for bones in LEG_BONES.values() for bone in bones))


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "armature"

