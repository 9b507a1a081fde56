"""Rig files: the Labrador's numbers, and a one-line error for every kind of bad rig."""

import re
from pathlib import Path

import numpy as np
import pytest

from dog_gait.core.names import PAW_ORDER
from dog_gait.core.rigspec import RigError, load_rig

LABRADOR = Path(__file__).resolve().parents[1] / "rigs" / "labrador.toml"


@pytest.fixture(scope="module")
def rig():
    return load_rig("labrador")


def test_labrador_has_the_required_bones(rig):
    names = set(rig.names)
    assert "pelvis" == rig.names[0] and rig.parent[0] == -1
    assert len([n for n in names if n.startswith("spine.")]) >= 3
    assert {"neck.001", "neck.002", "head"} <= names
    assert len([n for n in names if n.startswith("tail.")]) >= 3
    for side in ("L", "R"):
        assert {f"{b}.{side}" for b in ("scapula", "humerus", "radius", "metacarpus", "fore_digits")} <= names
        assert {f"{b}.{side}" for b in ("femur", "tibia", "metatarsus", "hind_digits")} <= names
    assert [rig.names[b] for b in rig.paw_bone] == ["fore_digits.L", "fore_digits.R", "hind_digits.L", "hind_digits.R"]


def test_parents_come_before_children(rig):
    assert all(p < j for j, p in enumerate(rig.parent) if p >= 0)


# Literature ranges in rigs/labrador.toml (LEN, BREED): metres.
LENGTH_RANGES = {
    "scapula.L": (0.16, 0.18), "humerus.L": (0.18, 0.20), "radius.L": (0.17, 0.19),
    "metacarpus.L": (0.065, 0.075), "femur.L": (0.20, 0.22), "tibia.L": (0.20, 0.22),
    "metatarsus.L": (0.08, 0.09), "head": (0.23, 0.25),
}


@pytest.mark.parametrize("bone", sorted(LENGTH_RANGES))
def test_bone_lengths_are_in_the_literature_range(rig, bone):
    low, high = LENGTH_RANGES[bone]
    assert low <= rig.length[rig.index(bone)] <= high


def test_spine_neck_and_tail_lengths(rig):
    def total(prefix):
        return sum(rig.length[i] for i, n in enumerate(rig.names) if n.startswith(prefix))
    assert 0.45 <= total("spine.") <= 0.50
    assert 0.18 <= total("neck.") <= 0.20 + 1e-9
    assert 0.30 <= total("tail.") <= 0.35


def test_withers_height_and_body_mass(rig):
    withers = rig.head[rig.index("scapula.L"), 2]
    assert 0.55 <= withers <= 0.62
    assert 28 <= rig.body_mass <= 32
    assert rig.mass.sum() == pytest.approx(1.0, abs=1e-6)


def test_rest_anatomical_angles_are_inside_their_limits(rig):
    for bone, (joint, rest, sign) in rig.anatomical.items():
        low, high = rig.limits[rig.index(bone), 0]
        assert low <= 0 <= high, bone
        angles = sorted(np.degrees([rest + sign * low, rest + sign * high]))
        assert angles[0] >= 30 and angles[1] <= 200, (bone, joint, angles)


# --- bad rig files -------------------------------------------------------------------------

def _write(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


def _bone_block(text, name):
    start = text.index(f'name = "{name}"')
    end = text.find("[[bone]]", start)
    return start, (end if end >= 0 else len(text))


def _edit_bone(text, name, pattern, replacement):
    start, end = _bone_block(text, name)
    block, count = re.subn(pattern, replacement, text[start:end], count=1, flags=re.M)
    assert count == 1, (name, pattern)
    return text[:start] + block + text[end:]


BAD_CASES = {
    "unknown parent": (lambda t: _edit_bone(t, "tibia.L", r'^parent = .*$', 'parent = "femr.L"'),
                       "bone 'tibia.L': field 'parent' names unknown bone 'femr.L'"),
    "cycle": (lambda t: _edit_bone(_edit_bone(t, "neck.001", r'^parent = .*$', 'parent = "neck.002"'),
                                   "neck.002", r'^parent = .*$', 'parent = "neck.001"'),
              "field 'parent' forms a cycle"),
    "self parent": (lambda t: _edit_bone(t, "head", r'^parent = .*$', 'parent = "head"'),
                    "bone 'head': field 'parent' is the bone itself"),
    "zero length": (lambda t: _edit_bone(t, "radius.L", r'^tail = .*$', "tail = [0.080, -0.1379, 0.2843]"),
                    "bone 'radius.L': fields 'head'/'tail': length must be positive"),
    "missing weight": (lambda t: _edit_bone(t, "femur.R", r'^weight = .*\n', ""),
                       "bone 'femur.R': missing field 'weight'"),
    "inverted limit": (lambda t: _edit_bone(t, "tibia.R", r'x = \[-16, 104\]', "x = [104, -16]"),
                       "bone 'tibia.R': field 'limits.x' is inverted: min 104.0 > max -16.0"),
    "limit out of range": (lambda t: _edit_bone(t, "tibia.R", r'x = \[-16, 104\]', "x = [-16, 200]"),
                           "bone 'tibia.R': field 'limits.x' must lie within [-180, 180]"),
    "negative radius": (lambda t: _edit_bone(t, "head", r'^radius = .*$', "radius = -0.1"),
                        "bone 'head': field 'radius' must be > 0"),
    "unknown field": (lambda t: _edit_bone(t, "head", r'^roll = .*$', "roll = 0.0\ncolour = 3"),
                      "bone 'head': unknown field 'colour'"),
    "wrong type": (lambda t: _edit_bone(t, "head", r'^mass = .*$', 'mass = "heavy"'),
                   "bone 'head': field 'mass' must be a number"),
    "mass sum": (lambda t: _edit_bone(t, "pelvis", r'^mass = .*$', "mass = 0.5"),
                 "field 'mass': bone mass fractions must sum to 1"),
    "duplicate": (lambda t: t.replace('name = "ear.R"', 'name = "ear.L"'), "bone 'ear.L': duplicate bone name"),
    "two roots": (lambda t: _edit_bone(t, "tail.001", r'^parent = .*$', 'parent = ""'),
                  "a rig has exactly one root bone, found 2"),
    "unknown paw bone": (lambda t: t.replace('LH = { bone = "hind_digits.L"', 'LH = { bone = "paw.L"'),
                         "paw 'LH': field 'bone' names unknown bone 'paw.L'"),
    "missing paw": (lambda t: re.sub(r"^RH = .*\n", "", t, flags=re.M), "paw 'RH': field 'bone' is missing"),
    "not toml": (lambda t: t + "\n[[bone]\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_rig_gives_one_clear_line(tmp_path, case):
    mutate, expected = BAD_CASES[case]
    path = _write(tmp_path, mutate(LABRADOR.read_text()))
    with pytest.raises(RigError) as caught:
        load_rig(path)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(str(path) + ": ")
    assert expected in message


def test_missing_file_is_a_rig_error(tmp_path):
    with pytest.raises(RigError, match="cannot read rig file"):
        load_rig(tmp_path / "nope.toml")


def test_paw_order_is_fixed():
    assert PAW_ORDER == ("LF", "RF", "LH", "RH")
