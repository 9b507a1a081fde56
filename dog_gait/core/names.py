"""The names the dog's joints, legs and paws go by, in one place (no bpy): every other module takes
them from here, as Rigify's ``utils/naming.py`` serves its rigs.

A paw is named by its side and its girdle: ``"LF"`` is the left fore paw, ``"RH"`` the right hind;
``PAW_ORDER`` is the order of every per-paw array. A leg's bones are named ``"<bone>.<side>"``
(``"humerus.L"``), from the girdle down to the digits.
"""

from __future__ import annotations

PAW_ORDER = ("LF", "RF", "LH", "RH")
SIDES = ("L", "R")
FORE, HIND = "F", "H"
AXES = ("x", "y", "z")

# Each girdle's leg, from its root down to the digits that carry the paw.
LEG_BONES = {FORE: ("scapula", "humerus", "radius", "metacarpus", "fore_digits"),
             HIND: ("femur", "tibia", "metatarsus", "hind_digits")}
SPINE_BONES = ("spine.001", "spine.002", "spine.003")       # the spine that bends into a turn
TRUNK = ("pelvis", "spine.001", "spine.002", "spine.003", "neck.001", "neck.002", "head", "jaw",
         "ear.L", "ear.R", "tail.001", "tail.002", "tail.003")
CANONICAL = TRUNK + tuple(f"{bone}.{side}" for side in SIDES for bones in LEG_BONES.values() for bone in bones)
# Without these an armature cannot be driven; missing, these become stubs held straight.
REQUIRED = ("pelvis", "spine.003") + tuple(f"{bone}.{side}" for side in SIDES
                                          for bone in ("humerus", "radius", "femur", "tibia"))
STUBS = ("spine.001", "spine.002", "neck.001", "neck.002") + tuple(
    f"{bone}.{side}" for side in SIDES for bone in ("scapula", "metacarpus", "metatarsus"))
DIGITS = tuple(f"{bone}.{side}" for side in SIDES for bone in (LEG_BONES[FORE][-1], LEG_BONES[HIND][-1]))


def side(paw: str) -> str:
    """``"L"`` or ``"R"``."""
    return paw[0]


def girdle(paw: str) -> str:
    """:data:`FORE` or :data:`HIND`."""
    return paw[1]


def paws_of(which: str) -> tuple[int, ...]:
    """The places in :data:`PAW_ORDER` of the paws of a girdle (:data:`FORE`, :data:`HIND`)."""
    return tuple(k for k, paw in enumerate(PAW_ORDER) if girdle(paw) == which)


def leg_bone_names(paw: str) -> tuple[str, ...]:
    """The bones of a paw's leg, from its root down."""
    return tuple(f"{bone}.{side(paw)}" for bone in LEG_BONES[girdle(paw)])


def digits_bone(paw: str) -> str:
    """The bone that carries a paw."""
    return leg_bone_names(paw)[-1]


# The trunk's pitch is its line's, from the pelvis to the base of the neck: the head of the first
# neck bone, which is the tail of the last spine bone (a rig without a neck has that).
TRUNK_LINE = ("pelvis", "neck.001")

# The bone of each leg that its turning twist turns: LF, RF, LH, RH.
TWIST_BONES = tuple(leg_bone_names(paw)[1 if girdle(paw) == FORE else 0] for paw in PAW_ORDER)
