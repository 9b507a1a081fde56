"""Loading and validating rig files (``rigs/*.toml``).

A rig file is the single place where a dog's bones are named and measured; see
``rigs/labrador.toml`` for the conventions. Loading turns it into a :class:`Rig` of numpy arrays in
radians and metres, with the bones in topological order (every parent before its children).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .files import exists, read_toml
from .names import AXES, LEG_BONES, PAW_ORDER, SPINE_BONES, leg_bone_names

_EXTENT = 100.0     # m: no coordinate of a dog's rig is further from its origin
RIGS_DIR = Path(__file__).resolve().parents[2] / "rigs"

_BONE_FIELDS = {"name", "parent", "head", "tail", "roll", "mass", "weight", "radius", "limits", "anatomical"}
_REQUIRED_BONE_FIELDS = ("parent", "head", "tail", "roll", "mass", "weight", "radius", "limits")
_MASS_SUM_TOLERANCE = 1e-3
_MIN_LENGTH = 1e-4  # m; shorter bones have no usable direction


class RigError(ValueError):
    """A rig file that cannot be used; the message is one line naming file, bone and field."""


@dataclass(frozen=True, eq=False)
class Rig:
    """A validated rig. Per-bone arrays are indexed in ``names`` order (parents first)."""

    name: str
    path: Path
    digest: str                 # sha256 of the file's bytes, for caches keyed by rig data
    body_mass: float            # kg
    withers_height: float       # m
    names: tuple[str, ...]
    parent: np.ndarray          # (J,) int, -1 for the root
    head: np.ndarray            # (J, 3) rest, armature space
    tail: np.ndarray            # (J, 3)
    roll: np.ndarray            # (J,) radians
    mass: np.ndarray            # (J,) fractions of body mass
    weight: np.ndarray          # (J,) alpha weights W_n
    radius: np.ndarray          # (J,) skin half-thickness, m
    limits: np.ndarray          # (J, 3, 2) radians, [axis, (min, max)] about local x, y, z
    paw_bone: np.ndarray        # (4,) int, LF, RF, LH, RH
    paw_offset: np.ndarray      # (4, 3) contact point minus bone tail, rest armature axes
    anatomical: dict = field(default_factory=dict)  # bone -> (joint, rest angle rad, sign)
    # A rig made of another armature's bones (see retarget.py): the bones that share each
    # joint's rotation with it, and the joints whose gait channels it leaves at rest.
    spans: dict = field(default_factory=dict)       # joint -> (bone, ...)
    held: frozenset = frozenset()

    @property
    def length(self) -> np.ndarray:
        return np.linalg.norm(self.tail - self.head, axis=1)

    @property
    def bone_count(self) -> int:
        return len(self.names)

    def index(self, bone: str) -> int:
        try:
            return self.names.index(bone)
        except ValueError:
            raise KeyError(f"rig '{self.name}' has no bone '{bone}'") from None


def resolve_rig_path(rig: str | Path) -> Path:
    """A rig name under ``rigs/`` (``"labrador"``) or a path to a rig file."""
    candidate = Path(rig)
    if candidate.suffix == ".toml" or exists(candidate):
        return candidate
    return RIGS_DIR / f"{rig}.toml"


def load_rig(rig: str | Path) -> Rig:
    path = resolve_rig_path(rig)
    raw, data = read_toml(path, "rig file", RigError)
    return _parse(path, data, hashlib.sha256(raw).hexdigest())


def is_number(value) -> bool:
    """A finite real number, not a bool; an integer of any size."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    return isinstance(value, int) or math.isfinite(value)


def _number(path, where, fieldname, value, *, positive=False, nonnegative=False) -> float:
    if not is_number(value) or abs(value) > 1e300:
        raise RigError(f"{path}: {where}: field '{fieldname}' must be a number, got {str(value)[:40]}")
    if positive and value <= 0:
        raise RigError(f"{path}: {where}: field '{fieldname}' must be > 0, got {value}")
    if nonnegative and value < 0:
        raise RigError(f"{path}: {where}: field '{fieldname}' must be >= 0, got {value}")
    return float(value)


def _vector(path, where, fieldname, value) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 3:
        raise RigError(f"{path}: {where}: field '{fieldname}' must be a list of 3 numbers, got {str(value)[:60]}")
    vector = np.array([_number(path, where, fieldname, v) for v in value])
    if np.abs(vector).max() > _EXTENT:
        raise RigError(f"{path}: {where}: field '{fieldname}' must be within {_EXTENT:g} m of the origin, "
                       f"got {str(value)[:60]}")
    return vector


def _limits(path, where, value) -> np.ndarray:
    if not isinstance(value, dict):
        raise RigError(f"{path}: {where}: field 'limits' must be a table of x, y, z ranges, got {value!r}")
    unknown = set(value) - set(AXES)
    if unknown:
        raise RigError(f"{path}: {where}: field 'limits' has unknown axis '{sorted(unknown)[0]}' (allowed: x, y, z)")
    out = np.zeros((3, 2))
    for i, axis in enumerate(AXES):
        pair = value.get(axis, [0.0, 0.0])
        name = f"limits.{axis}"
        if not isinstance(pair, list) or len(pair) != 2:
            raise RigError(f"{path}: {where}: field '{name}' must be [min, max] in degrees, got {pair!r}")
        lo, hi = (_number(path, where, name, v) for v in pair)
        if lo > hi:
            raise RigError(f"{path}: {where}: field '{name}' is inverted: min {lo} > max {hi}")
        if lo < -180 or hi > 180:
            raise RigError(f"{path}: {where}: field '{name}' must lie within [-180, 180] degrees, got [{lo}, {hi}]")
        out[i] = np.radians([lo, hi])
    return out


def _parse(path: Path, data: dict, digest: str) -> Rig:
    header = data.get("rig", {})
    if not isinstance(header, dict):
        raise RigError(f"{path}: [rig] must be a table")
    rig_name = header.get("name", path.stem)
    if not isinstance(rig_name, str) or not 1 <= len(rig_name) <= 64 or not rig_name.isprintable():
        raise RigError(f"{path}: [rig]: field 'name' must be 1 to 64 printable characters, got {str(rig_name)[:40]!r}")
    body_mass = _number(path, "[rig]", "mass", header.get("mass", 30.0), positive=True)
    withers = _number(path, "[rig]", "withers_height", header.get("withers_height", 0.58), positive=True)

    bones = data.get("bone")
    if not isinstance(bones, list) or not bones:
        raise RigError(f"{path}: no [[bone]] entries")

    entries: dict[str, dict] = {}
    for k, bone in enumerate(bones):
        if not isinstance(bone, dict):
            raise RigError(f"{path}: bone #{k + 1}: must be a [[bone]] table, got {str(bone)[:40]}")
        name = bone.get("name")
        if not isinstance(name, str) or not name:
            raise RigError(f"{path}: bone #{k + 1}: field 'name' is missing or empty")
        where = f"bone '{name}'"
        if name in entries:
            raise RigError(f"{path}: {where}: duplicate bone name")
        unknown = set(bone) - _BONE_FIELDS
        if unknown:
            raise RigError(f"{path}: {where}: unknown field '{sorted(unknown)[0]}'")
        for fieldname in _REQUIRED_BONE_FIELDS:
            if fieldname not in bone:
                raise RigError(f"{path}: {where}: missing field '{fieldname}'")
        entries[name] = bone

    for name, bone in entries.items():
        parent = bone["parent"]
        if not isinstance(parent, str):
            raise RigError(f"{path}: bone '{name}': field 'parent' must be a bone name or \"\" for the root")
        if parent and parent not in entries:
            raise RigError(f"{path}: bone '{name}': field 'parent' names unknown bone '{parent}'")
        if parent == name:
            raise RigError(f"{path}: bone '{name}': field 'parent' is the bone itself (a cycle)")

    order = _topological_order(path, entries)
    index = {name: i for i, name in enumerate(order)}
    J = len(order)
    parent_idx = np.full(J, -1, dtype=np.int64)
    head = np.zeros((J, 3))
    tail = np.zeros((J, 3))
    roll = np.zeros(J)
    mass = np.zeros(J)
    weight = np.zeros(J)
    radius = np.zeros(J)
    limits = np.zeros((J, 3, 2))
    anatomical = {}
    for i, name in enumerate(order):
        bone = entries[name]
        where = f"bone '{name}'"
        parent_idx[i] = index[bone["parent"]] if bone["parent"] else -1
        head[i] = _vector(path, where, "head", bone["head"])
        tail[i] = _vector(path, where, "tail", bone["tail"])
        length = float(np.linalg.norm(tail[i] - head[i]))
        if length < _MIN_LENGTH:
            raise RigError(f"{path}: {where}: fields 'head'/'tail': length must be positive, got {length:.6f} m")
        roll[i] = math.radians(_number(path, where, "roll", bone["roll"]))
        mass[i] = _number(path, where, "mass", bone["mass"], nonnegative=True)
        weight[i] = _number(path, where, "weight", bone["weight"], nonnegative=True)
        radius[i] = _number(path, where, "radius", bone["radius"], positive=True)
        limits[i] = _limits(path, where, bone["limits"])
        if "anatomical" in bone:
            anatomical[name] = _anatomical(path, where, bone["anatomical"])

    total = mass.sum()
    if abs(total - 1.0) > _MASS_SUM_TOLERANCE:
        raise RigError(f"{path}: field 'mass': bone mass fractions must sum to 1 (+/- {_MASS_SUM_TOLERANCE}), "
                       f"got {total:.4f}")

    paws = data.get("paws")
    if not isinstance(paws, dict):
        raise RigError(f"{path}: [paws] must give the contact bones {', '.join(PAW_ORDER)}")
    paw_bone = np.zeros(4, dtype=np.int64)
    paw_offset = np.zeros((4, 3))
    for k, paw in enumerate(PAW_ORDER):
        spec = paws.get(paw)
        if not isinstance(spec, dict) or "bone" not in spec:
            raise RigError(f"{path}: paw '{paw}': field 'bone' is missing (allowed paws: {', '.join(PAW_ORDER)})")
        if not isinstance(spec["bone"], str) or spec["bone"] not in index:
            raise RigError(f"{path}: paw '{paw}': field 'bone' names unknown bone '{str(spec['bone'])[:60]}'")
        paw_bone[k] = index[spec["bone"]]
        paw_offset[k] = _vector(path, f"paw '{paw}'", "offset", spec.get("offset", [0.0, 0.0, 0.0]))
    unknown_paws = set(paws) - set(PAW_ORDER)
    if unknown_paws:
        raise RigError(f"{path}: [paws]: unknown paw '{sorted(unknown_paws)[0]}' (allowed: {', '.join(PAW_ORDER)})")

    return Rig(
        name=rig_name, path=path, digest=digest, body_mass=body_mass, withers_height=withers,
        names=tuple(order), parent=parent_idx, head=head, tail=tail, roll=roll, mass=mass,
        weight=weight, radius=radius, limits=limits, paw_bone=paw_bone, paw_offset=paw_offset,
        anatomical=anatomical,
    )


def _below(parent: np.ndarray, bone: int, root: int) -> bool:
    """Whether ``bone`` is ``root`` or hangs below it."""
    while bone >= 0 and bone != root:
        bone = parent[bone]
    return bone == root


def check_drivable(rig: Rig) -> None:
    """Refuse a rig the engine cannot drive as a dog (a rig file may hold any skeleton; a course
    needs these): the bones it drives by name, each leg's hanging from its root, each paw in
    its own leg."""
    names, parent = rig.names, rig.parent
    for name in SPINE_BONES + tuple(bone for paw in PAW_ORDER for bone in leg_bone_names(paw)):
        if name not in names:
            raise RigError(f"{rig.path}: bone '{name}' is missing: a dog's rig has the legs' bones "
                           f"({', '.join(LEG_BONES['F'] + LEG_BONES['H'])}, each .L and .R) and "
                           f"{', '.join(SPINE_BONES)}")
    for k, paw in enumerate(PAW_ORDER):
        root, *rest = (names.index(bone) for bone in leg_bone_names(paw))
        for bone in rest:
            if not _below(parent, bone, root):
                raise RigError(f"{rig.path}: bone '{names[bone]}': field 'parent' must lead to '{names[root]}', the "
                               "root of its leg")
        if not _below(parent, rig.paw_bone[k], root):
            raise RigError(f"{rig.path}: paw '{paw}': field 'bone' names '{names[rig.paw_bone[k]]}', which is not in "
                           f"the leg below '{names[root]}'")


def _anatomical(path, where, value) -> tuple[str, float, float]:
    if not isinstance(value, dict) or not isinstance(value.get("joint"), str):
        raise RigError(f"{path}: {where}: field 'anatomical' must be {{ joint = name, rest = deg, sign = 1 or -1 }}")
    rest = _number(path, where, "anatomical.rest", value.get("rest"))
    sign = value.get("sign")
    if sign not in (1, -1):
        raise RigError(f"{path}: {where}: field 'anatomical.sign' must be 1 or -1, got {sign!r}")
    return value["joint"], math.radians(rest), float(sign)


def _topological_order(path: Path, entries: dict[str, dict]) -> list[str]:
    roots = [name for name, bone in entries.items() if not bone["parent"]]
    children: dict[str, list[str]] = {name: [] for name in entries}
    for name, bone in entries.items():
        if bone["parent"]:
            children[bone["parent"]].append(name)
    order: list[str] = []
    stack = list(reversed(roots))
    while stack:
        name = stack.pop()
        order.append(name)
        stack.extend(reversed(children[name]))
    reached = set(order)
    unreached = [name for name in entries if name not in reached]
    if unreached:
        raise RigError(f"{path}: bone '{unreached[0]}': field 'parent' forms a cycle (the bone never reaches a root)")
    if len(roots) != 1:
        raise RigError(f"{path}: bone '{roots[1]}': field 'parent': a rig has exactly one root bone, found "
                       f"{len(roots)}: {', '.join(roots)}")
    return order
