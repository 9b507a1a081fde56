"""Finding the canonical joints among an armature's bones (no bpy).

In order: a rig of this add-on's own (the canonical names), Rigify's wolf metarig (a table), then
names (the usual side and limb conventions), then the armature's shape for whatever names did
not find: the four paws are the lowest bones at the body's corners, the girdles are where each pair
of legs joins, and the spine runs between them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass


from .names import CANONICAL, FORE, LEG_BONES, PAW_ORDER, REQUIRED, girdle, side
from .retarget import Armature

# Rigify's wolf metarig (Add > Armature > Wolf); spine.007 continues spine.002 and shares it.
RIGIFY_WOLF = {
    "pelvis": "spine.004", "spine.001": "spine.005", "spine.002": "spine.006", "spine.003": "spine.008",
    "neck.001": "spine.009", "neck.002": "spine.010", "head": "spine.011", "jaw": "jaw",
    "ear.L": "ear.L", "ear.R": "ear.R", "tail.001": "spine.003", "tail.002": "spine.002", "tail.003": "spine.001",
    **{f"{canonical}.{side}": f"{wolf}.{side}" for side in "LR" for canonical, wolf in (
        ("scapula", "shoulder"), ("humerus", "front_thigh"), ("radius", "front_shin"), ("metacarpus", "front_foot"),
        ("fore_digits", "front_toe"), ("femur", "thigh"), ("tibia", "shin"), ("metatarsus", "foot"),
        ("hind_digits", "toe"))},
}

_SIDE_PATTERNS = (
    re.compile(r"^(?P<rest>.+?)[._\- ](?P<side>[LRlr])$"),
    re.compile(r"^(?P<side>[LRlr])[._\- ](?P<rest>.+)$"),
    re.compile(r"^(?P<rest>.*?)[._\- ]?(?P<side>left|right|Left|Right|LEFT|RIGHT)(?P<more>.*)$"),
)
_FRONT = re.compile(r"\b(front|fore|f)_")
_BACK = re.compile(r"\b(back|rear|hind|r|b)_")
# Keywords per limb segment, most specific first; "front_"/"back_" prefixes pick the pair.
_FORE = (("scapula", r"scapula|shoulder|clavicle"),
         ("radius", r"radius|fore_?arm|lower_?arm|arm_?lower|shin|elbow|leg"),
         ("humerus", r"humerus|upper_?arm|arm_?upper|thigh|up_?leg|arm$"),
         ("metacarpus", r"metacarp|hand|wrist|carpus|foot|pastern"), ("fore_digits", r"digit|finger|toe|paw"))
_HIND = (("femur", r"femur|thigh|upper_?leg|up_?leg"), ("tibia", r"tibia|shin|calf|lower_?leg|knee|leg"),
         ("metatarsus", r"metatars|foot|hock|ankle|tarsus"), ("hind_digits", r"digit|toe|paw"))
_TRUNK = (("pelvis", r"pelvis|hips?|root_?body"), ("head", r"head|skull"), ("jaw", r"jaw|mandible"))
_GROUND = 0.15    # of the withers' height: the paws' tips are below this


@dataclass(frozen=True)
class AutoMap:
    """What :func:`auto_map` found: joint -> bone, how each was found, and what is missing."""

    mapping: dict
    how: dict           # joint -> "canonical names" | "Rigify wolf" | "names" | "shape"
    missing: tuple      # required joints not found

    def summary(self) -> str:
        found = f"mapped {len(self.mapping)} of {len(CANONICAL)} joints"
        ways = sorted(set(self.how.values()))
        text = f"{found} (by {', '.join(ways)})" if ways else found
        return text + (f"; missing: {', '.join(self.missing)}" if self.missing else "")


def auto_map(armature: Armature) -> AutoMap:
    names = set(armature.names)
    for table, how in (({joint: joint for joint in CANONICAL}, "canonical names"), (RIGIFY_WOLF, "Rigify wolf")):
        if all(table[joint] in names for joint in REQUIRED):
            mapping = {joint: bone for joint, bone in table.items() if bone in names}
            return _result(mapping, dict.fromkeys(mapping, how))
    mapping = _by_names(armature)
    how = dict.fromkeys(mapping, "names")
    for joint, bone in _by_shape(armature, mapping).items():
        if joint not in mapping and bone not in mapping.values():
            mapping[joint], how[joint] = bone, "shape"
    return _result(mapping, how)


def _result(mapping, how) -> AutoMap:
    return AutoMap(mapping=mapping, how=how, missing=tuple(joint for joint in REQUIRED if joint not in mapping))


def split_side(name: str) -> tuple[str, str]:
    """(side "L", "R" or "", the name without it, lower case with '_' separators)."""
    for pattern in _SIDE_PATTERNS:
        match = pattern.match(name)
        if match:
            rest = match.group("rest") + (match.groupdict().get("more") or "")
            return match.group("side")[0].upper(), _normal(rest)
    return "", _normal(name)


def _normal(name: str) -> str:
    name = re.sub(r"([a-z])([A-Z])", r"\1_\2", name)          # CamelCase -> camel_case
    return re.sub(r"[^a-z]+", "_", name.lower()).strip("_")


def _by_names(armature: Armature) -> dict:
    mapping = {}
    for bone in armature.names:
        side, rest = split_side(bone)
        joint = _limb_joint(rest) if side else _trunk_joint(rest)
        if joint is not None:
            joint = f"{joint}.{side}" if side else joint
            mapping.setdefault(joint, bone)
        elif side and re.fullmatch(r"ear(_?\d+)?", rest):
            mapping.setdefault(f"ear.{side}", bone)
    spine = _chain(armature, "spine|back|lumbar")
    chest = _chain(armature, "chest|thorax|withers")
    if chest:
        spine.append(chest[0])
    if len(spine) >= 3:
        mapping.update({"spine.001": spine[0], "spine.002": spine[1], "spine.003": spine[-1]})
    for word, joints in (("neck", ("neck.001", "neck.002")), ("tail", ("tail.001", "tail.002", "tail.003"))):
        for joint, bone in zip(joints, _chain(armature, word)):
            mapping.setdefault(joint, bone)
    return mapping


def _chain(armature: Armature, words: str) -> list[str]:
    """The bones named ``words`` (optionally numbered), from the body outwards."""
    found = [b for b, name in enumerate(armature.names) if re.fullmatch(rf"({words})(_?\d+)?", _normal(name))]
    return [armature.names[b] for b in sorted(found, key=lambda b: len(armature.ancestors(b)))]


def _limb_joint(rest: str):
    front, back = bool(_FRONT.search(rest + "_")), bool(_BACK.search(rest + "_"))
    plain = _BACK.sub("", _FRONT.sub("", rest + "_")).strip("_")
    fore_words = re.search(r"arm|hand|finger|scapula|shoulder|humerus|radius|carp|clavicle|wrist", plain)
    if front or (fore_words and not back):
        table = _FORE
    elif back or re.search(r"thigh|shin|foot|toe|leg|femur|tibia|tars|hock|knee|ankle|calf", plain):
        table = _HIND
    else:
        return None
    return next((joint for joint, words in table if re.search(rf"(^|_)({words})", plain)), None)


def _trunk_joint(rest: str):
    return next((joint for joint, words in _TRUNK if re.fullmatch(rf"({words})(_?\d+)?", rest)), None)


def _by_shape(armature: Armature, known: dict) -> dict:
    """Joints from the armature's shape: paws, girdles, spine and legs."""
    head, tail = armature.head, armature.tail
    height = float(head[:, 2].max())
    low = [b for b in range(len(armature.names)) if tail[b, 2] < _GROUND * height]
    if len(low) < 4:
        return {}
    middle = 0.5 * (tail[low, 1].min() + tail[low, 1].max())
    paws = {}
    for paw in PAW_ORDER:
        left, front = side(paw) == "L", girdle(paw) == FORE
        corner = [b for b in low if (tail[b, 0] > 0) == left and (tail[b, 1] < middle) == front]
        if not corner:
            return {}
        paws[paw] = min(corner, key=lambda b: (round(tail[b, 2], 3), len(armature.ancestors(b))))
    front_girdle = _common(armature, paws["LF"], paws["RF"])
    hind_girdle = _common(armature, paws["LH"], paws["RH"])
    if front_girdle is None or hind_girdle is None:
        return {}
    pelvis = hind_girdle
    while armature.parent[pelvis] >= 0 and head[armature.parent[pelvis], 2] > 0.3 * height:
        pelvis = int(armature.parent[pelvis])
    if "pelvis" in known:
        pelvis = armature.index(known["pelvis"])
    if pelvis not in armature.ancestors(front_girdle):
        return {}
    spine = armature.ancestors(front_girdle)[::-1]
    spine = spine[spine.index(pelvis) + 1:] + [front_girdle]
    found = {"pelvis": pelvis, "spine.003": spine[-1]}
    if len(spine) >= 3:
        found.update({"spine.001": spine[0], "spine.002": spine[1]})
    elif len(spine) == 2:
        found["spine.001"] = spine[0]
    trunk = set(spine) | {pelvis}
    for paw, bone in paws.items():
        chain = [bone] + armature.ancestors(bone)
        chain = chain[:next(n for n, b in enumerate(chain) if b in trunk)][::-1]
        segments = _segments(girdle(paw), len(chain))
        for joint, link in zip(segments, chain[len(chain) - len(segments):]):
            found[f"{joint}.{side(paw)}"] = link
    return {joint: armature.names[bone] for joint, bone in found.items()}


def _segments(which: str, count: int) -> tuple:
    """The canonical segments of a leg chain's last ``count`` bones, top to bottom, for a leg of
    the girdle ``which``: a short foreleg has no scapula, and a leg shorter still no digits (its
    paw is made)."""
    bones = LEG_BONES[which]
    if count >= len(bones):
        return bones
    start = 1 if which == FORE else 0
    return bones[start:start + count]


def _common(armature: Armature, a: int, b: int):
    above = [a] + armature.ancestors(a)
    return next((bone for bone in [b] + armature.ancestors(b) if bone in above), None)
